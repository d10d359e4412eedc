//! Viewpoint generation on 400 x 400 grids (20 m x 20 m at 0.05 m) of the built-in environments:
//! frontier extraction and clustering on partly explored maps (simulated laser scans), the whole coverage generation
//! (targets, skeleton, candidates, visibility, set cover) on fully known maps, and verification
//! viewpoints for 1 to 10 objects. The per-update shared work (classifying the grid, the
//! distance field from the robot) is measured on its own.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vantage_grid::occupancy::UNKNOWN;
use vantage_grid::{Grid, GridGeometry};
use vantage_perf::{along, scan_into};
use vantage_viewpoints::{
    CoverageState, CoverageTargets, LowConfidenceObject, MapView, ViewpointConfig, coverage_viewpoints, frontiers,
    occupancy_from_reachable, verification_viewpoints,
};
use vantage_world::{Environment, GroundTruthGrid};

/// The fully known map of an environment and the robot's start.
fn known(name: &str) -> (Grid<i8>, [f64; 2], Environment) {
    let env = Environment::builtin(name).expect("built in");
    let gt = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    let geometry = GridGeometry::new(gt.resolution_m, gt.origin, gt.width, gt.height);
    (occupancy_from_reachable(geometry, &gt.reachable), [env.robot_start.x, env.robot_start.y], env)
}

/// A partly explored map as a laser would leave it: a scan ([`scan_into`]) from each of
/// `n_poses` poses spread along the environment's route; everything else unknown.
fn scanned(name: &str, n_poses: usize) -> Grid<i8> {
    let (full, _, env) = known(name);
    let mut grid = Grid::new(full.geometry, UNKNOWN);
    // Evenly along the route, its end left out.
    for p in along(&env.route, n_poses.max(2) + 1).into_iter().take(n_poses) {
        scan_into(&mut grid, &full, p);
    }
    grid
}

fn frontier_clusters(c: &mut Criterion) {
    let cfg = ViewpointConfig::default();
    let mut group = c.benchmark_group("viewpoints_frontiers_400x400");
    for n_poses in [1usize, 4, 16] {
        let grid = scanned("A", n_poses);
        let clusters = frontiers(&grid, &cfg);
        let n_cells: usize = clusters.iter().map(|c| c.cells.len()).sum();
        eprintln!("{n_poses} scans: {} frontier clusters, {n_cells} cells", clusters.len());
        group.bench_with_input(BenchmarkId::from_parameter(format!("{n_poses}_scans")), &grid, |b, grid| {
            b.iter(|| black_box(frontiers(grid, &cfg)))
        });
    }
    group.finish();
}

fn shared_per_update(c: &mut Criterion) {
    let cfg = ViewpointConfig::default();
    let (grid, start, _) = known("A");
    let mut group = c.benchmark_group("viewpoints_per_update_400x400");
    group.bench_function("map_view", |b| b.iter(|| black_box(MapView::new(&grid, &cfg).expect("view"))));
    let view = MapView::new(&grid, &cfg).expect("view");
    group.bench_function("distance_field", |b| b.iter(|| black_box(view.distance_field(start))));
    group.finish();
}

fn coverage(c: &mut Criterion) {
    let cfg = ViewpointConfig::default();
    let mut group = c.benchmark_group("viewpoints_coverage_400x400");
    group.sample_size(20);
    for name in ["A", "B", "C", "D"] {
        let (grid, start, _) = known(name);
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field(start);
        let state = CoverageState::new(view.geometry);
        group.bench_with_input(BenchmarkId::from_parameter(name), &name, |b, _| {
            b.iter(|| {
                let targets = CoverageTargets::extract(&view);
                black_box(coverage_viewpoints(&view, &field, &targets, &state, &cfg).expect("same grid"))
            })
        });
    }
    group.finish();
}

fn verification(c: &mut Criterion) {
    let cfg = ViewpointConfig::default();
    let (grid, start, env) = known("A");
    let view = MapView::new(&grid, &cfg).expect("view");
    let field = view.distance_field(start);
    let all: Vec<LowConfidenceObject> = env
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| LowConfidenceObject {
            id: i as u32,
            position: o.center,
            height_m: o.base_z_m + 0.5 * o.size[2],
            verify_distance_m: 4.0,
            seen_from_rad: None,
            avoid: None,
        })
        .collect();
    let mut group = c.benchmark_group("viewpoints_verification_400x400");
    for n in [1usize, 5, 10] {
        let objects = &all[..n.min(all.len())];
        group.bench_with_input(BenchmarkId::from_parameter(n), &objects, |b, objects| {
            b.iter(|| black_box(verification_viewpoints(&view, &field, objects, &cfg).expect("same grid")))
        });
    }
    group.finish();
}

criterion_group!(benches, frontier_clusters, shared_per_update, coverage, verification);
criterion_main!(benches);
