//! The scale budgets of a large floor (issue 18): one viewpoint-set update p99 ≤ 200 ms and
//! one tour solve ≤ 50 ms, on an imported office floor of at least 60 m x 40 m's area.
//!
//! The floor is KTH floor 50052752 (`../shared/data/rosmaps`), imported with `--scale S`
//! (default 2.2: 86.5 m x 28.2 m, 2,437 m², the area of 60 m x 40 m) and furnished with seed 1.
//! Three measurements, each printed as p50 / p99 / max over its samples:
//! - **update**: the generator's step on a map growing along the environment's route, as SLAM
//!   would publish it (720 beams of 8 m from each pose, free up to the first occupied cell),
//!   with every object of the floor reported as low confidence; whatever the paper's triggers
//!   fire (th_f's growth regenerates V_c and V_v) is in the time;
//! - **regenerate**: V_c and V_v regenerated on the whole known map from poses along the route
//!   (the largest update a mission can see);
//! - **matrix** and **tour**: the planner's re-solve over the robot and every viewpoint of the
//!   known map: the cost model of the grid once, then per sample the path-distance matrix (one
//!   Dijkstra per node on the coarse grid) and the open tour on it, timed apart.
//!
//! `cargo run --release -p vantage-perf --bin scale [-- --scale 2.2 --data ../shared/data]`.

use anyhow::Context;
use clap::Parser;
use std::path::PathBuf;
use std::time::Instant;
use vantage_geometry::Pose2;
use vantage_grid::occupancy::UNKNOWN;
use vantage_grid::{Grid, GridGeometry};
use vantage_perf::{along, scan_into};
use vantage_planner::{CostModel, GridCost, PathCostConfig, solve_open};
use vantage_viewpoints::{Generator, GeneratorInput, ObjectReport, ViewpointConfig, occupancy_from_reachable};
use vantage_world::GroundTruthGrid;
use vantage_world::import::{FurnishConfig, ImportConfig, Limits, import_rosmap_file};

#[derive(Debug, Parser)]
struct Args {
    /// The reference data folder.
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
    /// The plan's scale.
    #[arg(long, default_value_t = 2.2)]
    scale: f64,
    /// Poses along the route (updates of the growing map).
    #[arg(long, default_value_t = 60)]
    poses: usize,
    /// Samples of the regeneration and of the tour.
    #[arg(long, default_value_t = 20)]
    samples: usize,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let yaml = args.data.join("rosmaps/kth-50052752.yaml");
    let cfg = ImportConfig {
        name: format!("kth-52 at scale {}", args.scale),
        scale: args.scale,
        furnish: Some(FurnishConfig { seed: 1, ..FurnishConfig::default() }),
        limits: Limits {
            max_side_m: vantage_slam::SlamConfig::default().max_size_m,
            max_side_source: "slam.max_size_m".into(),
            ..Limits::default()
        },
        ..ImportConfig::default()
    };
    let imported = import_rosmap_file(&yaml, &cfg).with_context(|| format!("importing {}", yaml.display()))?;
    let env = imported.env;
    let truth = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    let geometry = GridGeometry::new(truth.resolution_m, truth.origin, truth.width, truth.height);
    let known = occupancy_from_reachable(geometry, &truth.reachable);
    println!(
        "floor: {} ({:.1} m x {:.1} m, {} x {} cells, {:.0} m² reachable, {} objects, {} pieces of furniture)",
        env.name,
        env.width_m,
        env.height_m,
        truth.width,
        truth.height,
        truth.free_area_m2(),
        env.objects.len(),
        env.furniture.len()
    );

    let objects: Vec<ObjectReport> = env
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| ObjectReport {
            id: i as u32,
            position: o.center,
            height_m: o.base_z_m + 0.5 * o.size[2],
            low_confidence: true,
            verified: false,
            verify_distance_m: Some(4.0),
            seen_from_rad: None,
        })
        .collect();
    let poses = along(&env.route, args.poses.max(2));

    // Updates on the growing map.
    let vcfg = ViewpointConfig::default();
    let mut generator = Generator::new(&vcfg)?;
    let mut map = Grid::new(geometry, UNKNOWN);
    let mut update_ms = Vec::new();
    let mut largest = 0;
    for (k, p) in poses.iter().enumerate() {
        scan_into(&mut map, &known, *p);
        let input = GeneratorInput {
            time_s: k as f64,
            grid: Some(map.clone()),
            objects: (k == 0).then(|| objects.clone()),
            robot: Some(Pose2::new(p[0], p[1], 0.0)),
            ..GeneratorInput::default()
        };
        let t = Instant::now();
        let out = generator.step(&input)?;
        update_ms.push(t.elapsed().as_secs_f64() * 1e3);
        largest = largest.max(out.sets.map_or(0, |s| s.viewpoints.len()));
    }
    report("update (growing map)", &update_ms, &format!("largest set {largest} viewpoints"));

    // Regenerations on the known map.
    let mut generator = Generator::new(&vcfg)?;
    let input = GeneratorInput {
        grid: Some(known.clone()),
        objects: Some(objects.clone()),
        robot: Some(Pose2::new(poses[0][0], poses[0][1], 0.0)),
        ..GeneratorInput::default()
    };
    generator.step(&input)?;
    let mut regen_ms = Vec::new();
    let mut points = Vec::new();
    for k in 0..args.samples.max(1) {
        let p = poses[k * (poses.len() - 1) / args.samples.max(2)];
        let t = Instant::now();
        let out = generator.regenerate(p)?;
        regen_ms.push(t.elapsed().as_secs_f64() * 1e3);
        if let Some(sets) = out.sets {
            points = std::iter::once(p).chain(sets.viewpoints.iter().map(|v| v.pos)).collect();
        }
    }
    report("regenerate (known map)", &regen_ms, &format!("{} viewpoints", points.len().saturating_sub(1)));

    // The tour over every viewpoint of the known map.
    let t = Instant::now();
    let cost = GridCost::from_occupancy(&known, &PathCostConfig::default());
    let model_ms = t.elapsed().as_secs_f64() * 1e3;
    let (mut matrix_ms, mut tour_ms) = (Vec::new(), Vec::new());
    let mut length = 0.0;
    for _ in 0..args.samples.max(1) {
        let t = Instant::now();
        let m = cost.distance_matrix(&points);
        matrix_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        length = solve_open(&m).length;
        tour_ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let nodes = format!("{} nodes", points.len());
    report("path-distance matrix", &matrix_ms, &format!("{nodes}; the cost model once: {model_ms:.1} ms"));
    report("tour solve", &tour_ms, &format!("{nodes}, {length:.1} m"));
    println!("peak memory of this process: {}", peak_rss().unwrap_or_else(|| "unknown".into()));
    Ok(())
}

/// Prints p50 / p99 / max of `ms`.
fn report(what: &str, ms: &[f64], extra: &str) {
    let mut sorted = ms.to_vec();
    sorted.sort_by(f64::total_cmp);
    let at = |q: f64| sorted[((q * (sorted.len() - 1) as f64).ceil() as usize).min(sorted.len() - 1)];
    println!(
        "{what}: {} samples, p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms; {extra}",
        sorted.len(),
        at(0.5),
        at(0.99),
        sorted[sorted.len() - 1]
    );
}

/// The process's peak resident memory (`VmHWM` of /proc/self/status).
fn peak_rss() -> Option<String> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status.lines().find(|l| l.starts_with("VmHWM:")).map(|l| l["VmHWM:".len()..].trim().to_string())
}
