//! Tests of the whole library without IPC: synthetic scans from the simulated laser, a drive
//! through environment A with the simulator's noisy odometry, and the Intel Research Lab log.

use super::*;
use vantage_driver::{DriverConfig, RouteFollower};
use vantage_grid::occupancy::{CellState, classify};
use vantage_lrf::{Lrf, LrfConfig, Scan};
use vantage_sim::{Sim, SimConfig, VelocityCmd};
use vantage_world::{DEFAULT_WALL_HEIGHT_M, Environment, Furniture, FurnitureKind, GroundTruthGrid, Wall, World};

use crate::eval::{LogRunConfig, TrajectoryMetrics, run_log};

fn view(scan: &Scan) -> ScanView<'_> {
    ScanView {
        angle_min_rad: f64::from(scan.angle_min_rad),
        angle_increment_rad: f64::from(scan.angle_increment_rad),
        range_min_m: f64::from(scan.range_min_m),
        range_max_m: f64::from(scan.range_max_m),
        ranges_m: &scan.ranges_m,
        mount_x_m: f64::from(scan.mount_x_m),
    }
}

/// An 8 m x 6 m room with an inner wall stub and two pieces of furniture, so that no pose
/// looks like another.
fn room() -> Environment {
    let wall = |points: Vec<[f64; 2]>| Wall { points, thickness_m: 0.1, height_m: DEFAULT_WALL_HEIGHT_M };
    let box_at = |center: [f64; 2], size: [f64; 2], yaw_rad: f64| Furniture {
        kind: FurnitureKind::Cabinet,
        center,
        size,
        height_m: 1.0,
        yaw_rad,
    };
    Environment {
        name: "room".into(),
        width_m: 8.0,
        height_m: 6.0,
        robot_start: Pose2::new(2.0, 2.0, 0.0),
        walls: vec![
            wall(vec![[0.0, 0.0], [8.0, 0.0], [8.0, 6.0], [0.0, 6.0], [0.0, 0.0]]),
            wall(vec![[5.0, 0.0], [5.0, 2.5]]),
        ],
        furniture: vec![box_at([1.0, 5.0], [1.2, 0.6], 0.0), box_at([6.5, 4.0], [0.8, 0.8], 0.5)],
        objects: vec![],
        route: vec![],
    }
}

fn pose_error(a: &Pose2, b: &Pose2) -> (f64, f64) {
    (a.translation_distance(b), normalize_angle(a.yaw - b.yaw).abs())
}

/// The matcher must undo a wrong prediction of 0.2 m and 5 degrees, for the simulated 720-beam
/// 360 degree laser and for a 180-beam 180 degree scanner like the Intel log's. (Without the
/// odometry prior: odometry that claims no motion at all would rightly hold the pose.)
#[test]
fn matcher_recovers_a_known_offset_on_a_synthetic_map() {
    let env = room();
    let world = World::build(&env);
    let full = LrfConfig { sigma_m: 0.0, ..LrfConfig::default() };
    let fan = LrfConfig {
        n_beams: 180,
        fov_rad: std::f64::consts::PI * 179.0 / 180.0,
        start_angle_rad: -std::f64::consts::FRAC_PI_2,
        sigma_m: 0.0,
        ..LrfConfig::default()
    };
    for (name, lrf_config) in [("720 beams, 360 deg", full), ("180 beams, 180 deg", fan)] {
        let mut lrf = Lrf::new(&lrf_config);
        let mut slam = Slam::new(&SlamConfig { odometry_prior: false, ..SlamConfig::default() }).expect("config");
        let start = Pose2::new(2.0, 2.0, 0.3);
        // The map from a few poses around the start, then a scan from an offset pose that
        // odometry claims is the start.
        for (i, d) in [Pose2::IDENTITY, Pose2::new(0.3, 0.0, 0.0), Pose2::new(0.3, 0.2, 0.4)].iter().enumerate() {
            let p = start.compose(d);
            let scan = lrf.scan(&world, &p);
            slam.step(&view(&scan), p, i as u64);
            assert!(pose_error(&slam.pose(), &p).0 < 0.01, "{name}: building the map at {p:?}: {:?}", slam.pose());
        }
        let last = start.compose(&Pose2::new(0.3, 0.2, 0.4));
        let truth = last.compose(&Pose2::new(0.2 * 0.6, -0.2 * 0.8, 5f64.to_radians()));
        let scan = lrf.scan(&world, &truth);
        let step = slam.step(&view(&scan), last, 10);
        let (dt, dr) = pose_error(&step.pose, &truth);
        assert!(step.matched, "{name}: {step:?}");
        assert!(
            dt < 0.01 && dr < 0.3f64.to_radians(),
            "{name}: {:?} vs {truth:?}: {dt} m, {} deg",
            step.pose,
            dr.to_degrees()
        );
        assert!(step.score > 0.5, "{name}: {step:?}");
    }
}

#[test]
fn a_scan_with_nothing_but_no_returns_leaves_the_map_unknown() {
    let mut slam = Slam::new(&SlamConfig::default()).expect("config");
    let ranges = vec![f32::INFINITY; 360];
    let scan = ScanView {
        angle_min_rad: -std::f64::consts::PI,
        angle_increment_rad: std::f64::consts::TAU / 360.0,
        range_min_m: 0.05,
        range_max_m: 20.0,
        ranges_m: &ranges,
        mount_x_m: 0.0,
    };
    let step = slam.step(&scan, Pose2::new(1.0, 2.0, 0.5), 0);
    assert_eq!(step.pose, Pose2::new(1.0, 2.0, 0.5));
    assert!(!step.map_changed && slam.version() == 0);
    assert!(slam.occupancy().cells.is_empty());
    // With clearing, the same scan makes a disc known, and free after a few looks.
    let config = SlamConfig { no_return_clear_m: 3.0, min_update_distance_m: 0.0, ..SlamConfig::default() };
    let mut clearing = Slam::new(&config).expect("config");
    let disc = std::f64::consts::PI * 9.0;
    for i in 0..3 {
        assert!(clearing.step(&scan, Pose2::new(1.0, 2.0, 0.5), i).map_changed);
        let grid = clearing.occupancy();
        let known = grid.cells.iter().filter(|v| **v >= 0).count() as f64 * 0.05 * 0.05;
        assert!(known > 0.9 * disc && known < 1.1 * disc, "{known}");
        assert!(grid.cells.iter().all(|v| *v < 50));
    }
    let area = clearing.free_area_m2();
    assert!(area > 0.9 * disc && area < 1.1 * disc, "{area}");
    let e = SlamConfig { resolution_m: 0.0, ..SlamConfig::default() }.validate().expect_err("zero resolution");
    assert_eq!(e.field, "resolution_m");
    // Found by the fuzz tests (`tests/tests/fuzz.rs`): a tiny resolution was blamed on
    // max_size_m alone, so `--set slam.resolution_m=1e-320` named a key the user had not set.
    let e = SlamConfig { resolution_m: 1e-320, ..SlamConfig::default() }.validate().expect_err("tiny resolution");
    assert!(e.to_string().starts_with("slam.max_size_m: 100 m at resolution_m 1e-320 m is more than"), "{e}");
    // The default fits the grid message exactly; a finer resolution over the same size does not.
    let e = SlamConfig { resolution_m: 0.025, ..SlamConfig::default() }.validate().expect_err("4000 cells a side");
    assert!(e.to_string().contains("more than 2000 cells per axis (the grid message's capacity)"), "{e}");
}

/// The ground truth's free space against the map's, over the cells the map knows.
fn free_iou(grid: &Grid<i8>, truth: &GroundTruthGrid) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (i, v) in grid.cells.iter().enumerate() {
        let state = classify(*v, 25, 65);
        if state == CellState::Unknown {
            continue;
        }
        let p = grid.geometry.index_center(i);
        let (map_free, true_free) = (state == CellState::Free, truth.is_reachable_at(p));
        inter += usize::from(map_free && true_free);
        union += usize::from(map_free || true_free);
    }
    inter as f64 / union.max(1) as f64
}

/// What a simulated drive produced.
struct Drive {
    truth: Vec<Pose2>,
    odometry: Vec<Pose2>,
    estimate: Vec<Pose2>,
    slam: Slam,
    env: Environment,
}

/// Drives an environment's default route for `seconds` at 20 Hz with the default (seeded)
/// odometry noise, feeding a 720-beam scan every second tick (10 Hz) to SLAM.
fn drive(env_name: &str, seed: u64, seconds: f64, config: &SlamConfig) -> Drive {
    drive_through(Environment::builtin(env_name).expect("a built-in environment"), seed, seconds, config)
}

/// [`drive`] through any environment.
fn drive_through(env: Environment, seed: u64, seconds: f64, config: &SlamConfig) -> Drive {
    let world = World::build(&env);
    let mut sim = Sim::new(&env, &SimConfig { seed, ..SimConfig::default() });
    let mut lrf = Lrf::new(&LrfConfig { seed, ..LrfConfig::default() });
    let mut follower = RouteFollower::new(&DriverConfig::default(), env.route.clone());
    let mut slam = Slam::new(config).expect("config");
    let mut state = sim.state();
    let mut scan = Scan::default();
    let (mut truth, mut odometry, mut estimate) = (Vec::new(), Vec::new(), Vec::new());
    let n_ticks = (seconds * sim.config().tick_hz).round() as u64;
    for tick in 0..n_ticks {
        if tick % 2 == 0 {
            lrf.scan_into(&world, &state.ground_truth, &mut scan);
            let step = slam.step(&view(&scan), state.odometry, (state.time_s * 1e9) as u64);
            truth.push(state.ground_truth);
            odometry.push(state.odometry);
            estimate.push(step.pose);
        }
        let cmd = follower.step(&state.ground_truth);
        state = sim.step(VelocityCmd {
            linear_mps: cmd.linear_mps,
            angular_radps: cmd.angular_radps,
            head_tilt_down_rad: None,
        });
    }
    Drive { truth, odometry, estimate, slam, env }
}

/// The issue's simulated bar: on environment A's default route over 120 s with the default
/// odometry noise, ATE <= 0.05 m and at most a fifth of odometry's, free-space IoU >= 0.9.
#[test]
fn slam_beats_odometry_on_a_simulated_drive_through_environment_a() {
    let seeds: &[u64] = if cfg!(debug_assertions) { &[1] } else { &[1, 2, 3, 4, 5] };
    let seconds = 120.0;
    for &seed in seeds {
        let d = drive("A", seed, seconds, &SlamConfig::default());
        let slam = TrajectoryMetrics::of(&d.truth, &d.estimate);
        let odo = TrajectoryMetrics::of(&d.truth, &d.odometry);
        let truth = GroundTruthGrid::rasterize(&d.env, 0.05, 0.3);
        let iou = free_iou(&d.slam.occupancy(), &truth);
        eprintln!(
            "seed {seed}, {seconds} s: SLAM ATE {:.4} m (unaligned {:.4}, max {:.3}), odometry ATE {:.4} m (unaligned {:.4}), \
             IoU {iou:.3}, free {:.1} m2, matched {}/{}",
            slam.absolute.rmse_m,
            slam.absolute.unaligned_rmse_m,
            slam.absolute.max_m,
            odo.absolute.rmse_m,
            odo.absolute.unaligned_rmse_m,
            d.slam.free_area_m2(),
            d.slam.n_matched(),
            d.slam.n_scans()
        );
        assert!(slam.absolute.unaligned_rmse_m <= 0.05, "seed {seed}: {slam:?}");
        assert!(slam.absolute.rmse_m <= 0.05, "seed {seed}: {slam:?}");
        assert!(
            slam.absolute.unaligned_rmse_m <= odo.absolute.unaligned_rmse_m / 5.0,
            "seed {seed}: {slam:?} vs {odo:?}"
        );
        assert!(iou >= 0.9, "seed {seed}: IoU {iou}");
    }
}

/// A 96 m x 4 m corridor with cabinets along both walls every 3-4 m (so that no stretch looks
/// like the next), driven end to end.
fn long_corridor() -> Environment {
    let wall = |points: Vec<[f64; 2]>| Wall { points, thickness_m: 0.1, height_m: DEFAULT_WALL_HEIGHT_M };
    let furniture = (0..27)
        .map(|k| Furniture {
            kind: FurnitureKind::Cabinet,
            center: [4.0 + 3.4 * k as f64, if k % 2 == 0 { 0.45 } else { 3.55 }],
            size: [0.6 + 0.1 * (k % 4) as f64, 0.6],
            height_m: 1.0,
            yaw_rad: 0.0,
        })
        .collect();
    Environment {
        name: "long corridor".into(),
        width_m: 96.0,
        height_m: 4.0,
        robot_start: Pose2::new(1.5, 2.0, 0.0),
        walls: vec![wall(vec![[0.0, 0.0], [96.0, 0.0], [96.0, 4.0], [0.0, 4.0], [0.0, 0.0]])],
        furniture,
        objects: vec![],
        route: vec![[1.5, 2.0], [94.5, 2.0]],
    }
}

/// SLAM's map reaches 100 m a side (the grid message's capacity): a drive down a 96 m corridor
/// maps both ends, and the grid fits the message. With the former 60 m limit the map stops at
/// 60 m.
#[test]
fn the_map_grows_to_a_building_of_96_m_and_fits_the_grid_message() {
    let seconds = if cfg!(debug_assertions) { 60.0 } else { 230.0 };
    let d = drive_through(long_corridor(), 1, seconds, &SlamConfig::default());
    let g = d.slam.geometry();
    let end = d.truth.last().expect("poses");
    eprintln!("{} x {} cells, robot at {:.1} m, SLAM {:?}", g.width, g.height, end.x, d.slam.pose());
    assert!(g.n_cells() <= vantage_msg::MAX_GRID_CELLS && g.width <= vantage_msg::MAX_GRID_SIDE_CELLS);
    if cfg!(debug_assertions) {
        return;
    }
    assert!(end.x > 93.0, "the drive ended at {end:?}");
    let grid = d.slam.occupancy();
    let known_free_at = |x: f64| {
        let (c, r) = g.world_to_cell([x, 2.0]).expect("inside the map");
        classify(grid.cells[g.index(c, r)], 25, 65) == CellState::Free
    };
    assert!(known_free_at(1.0) && known_free_at(95.0), "both ends mapped");
    assert!(d.slam.pose().translation_distance(end) < 0.3, "{:?} against {end:?}", d.slam.pose());
    let capped = drive_through(long_corridor(), 1, seconds, &SlamConfig { max_size_m: 60.0, ..SlamConfig::default() });
    assert!(capped.slam.geometry().width as f64 * 0.05 <= 60.0 + 1e-9, "the 60 m limit holds");
}

/// The other built-in environments, with the same bars, in release builds (each drive takes
/// a few seconds there, half a minute unoptimised).
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn slam_beats_odometry_in_environments_b_c_and_d() {
    for name in ["B", "C", "D"] {
        let d = drive(name, 11, 120.0, &SlamConfig::default());
        let slam = TrajectoryMetrics::of(&d.truth, &d.estimate);
        let odo = TrajectoryMetrics::of(&d.truth, &d.odometry);
        let iou = free_iou(&d.slam.occupancy(), &GroundTruthGrid::rasterize(&d.env, 0.05, 0.3));
        eprintln!(
            "{name}: SLAM ATE {:.4} m (unaligned {:.4}), odometry {:.4} m (unaligned {:.4}), IoU {iou:.3}",
            slam.absolute.rmse_m, slam.absolute.unaligned_rmse_m, odo.absolute.rmse_m, odo.absolute.unaligned_rmse_m
        );
        assert!(slam.absolute.unaligned_rmse_m <= 0.05, "{name}: {slam:?}");
        assert!(slam.absolute.unaligned_rmse_m <= odo.absolute.unaligned_rmse_m / 5.0, "{name}: {slam:?} vs {odo:?}");
        assert!(iou >= 0.9, "{name}: IoU {iou}");
    }
}

/// The issue's real-data bar on the Intel Research Lab log with 5 % odometry noise.
#[test]
fn slam_on_the_intel_log_meets_the_bars() {
    let Some(path) = vantage_tests::reference_data("carmen/intel-corrected.log.gz") else { return };
    let log = carmen::read_carmen_file(&path).expect("the Intel log parses");
    assert_eq!(log.scans.len(), 910);
    assert!(log.scans.iter().all(|s| s.ranges_m.len() == 180));
    let run = run_log(&log, &LogRunConfig::default()).expect("config");
    let e = &run.eval;
    eprintln!("{}", serde_json::to_string_pretty(e).expect("json"));
    let (s, o) = (&e.slam, &e.odometry);
    assert!(s.relative.trans_mean_m <= 0.05, "{s:?}");
    assert!(s.relative.rot_mean_deg <= 1.0, "{s:?}");
    assert!(s.absolute.rmse_m <= 0.3, "{s:?}");
    assert!(s.relative.trans_mean_m < o.relative.trans_mean_m && s.relative.rot_mean_deg < o.relative.rot_mean_deg);
    assert!(s.absolute.rmse_m < o.absolute.rmse_m);
}

/// The voxel map back-projects depth exactly as the simulated camera defines it: every valid
/// pixel's point (`Frame::point_at`) lies in a voxel that counted it.
#[test]
fn depth_integration_agrees_with_the_camera_model() {
    use vantage_rgbd::{Rgbd, RgbdConfig};
    let env = Environment::builtin("A").expect("environment A");
    let world = World::build(&env);
    let config = RgbdConfig { width: 80, height: 60, ..RgbdConfig::default() };
    let pose = Pose2::new(3.5, 6.0, -1.2);
    let frame = Rgbd::new(&config).render(&world, &pose);
    let depth = DepthView { pinhole: frame.pinhole(), depth_m: &frame.depth_m };
    let mut slam = Slam::new(&SlamConfig::default()).expect("config");
    let n = slam.integrate_depth(&depth, &config.camera_pose(&pose));
    let valid = frame.depth_m.iter().filter(|d| **d > 0.0).count();
    assert!(valid > frame.depth_m.len() / 2, "the camera sees something: {valid}");
    assert_eq!(n, valid);
    for v in 0..frame.height {
        for u in 0..frame.width {
            if let Some(p) = frame.point_at(u, v) {
                assert!(slam.voxels().count_at(p) >= 1, "pixel ({u}, {v}) at {p:?}");
            }
        }
    }
    // The floor and the walls: nothing below the floor's noise or above the walls.
    let centres = slam.voxels().centres(1);
    assert!(
        centres.iter().all(|c| c[2] > -0.1 && c[2] < 2.6),
        "{:?}",
        centres.iter().map(|c| c[2]).fold(f32::NAN, f32::min)
    );
}

/// The occupancy grid SLAM publishes survives the trip through PGM and YAML as its ROS
/// classification.
#[test]
fn the_slam_map_round_trips_through_pgm_and_yaml() {
    let env = room();
    let world = World::build(&env);
    let mut lrf = Lrf::new(&LrfConfig::default());
    let mut slam = Slam::new(&SlamConfig::default()).expect("config");
    for i in 0..5 {
        let p = Pose2::new(2.0 + 0.2 * i as f64, 2.0, 0.1 * i as f64);
        slam.step(&view(&lrf.scan(&world, &p)), p, i);
    }
    let grid = slam.occupancy();
    let dir = std::env::temp_dir().join(format!("vantage_slam_roundtrip_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let files = write_map_yaml_pgm(&grid, &dir.join("map"), &MapThresholds::default()).expect("write");
    let back = read_map_yaml(&files.yaml).expect("read");
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(back.geometry.width, grid.geometry.width);
    assert!((back.geometry.origin[0] - grid.geometry.origin[0]).abs() < 1e-9);
    let expected: Vec<CellState> = grid.cells.iter().map(|v| classify(*v, 25, 65)).collect();
    let got: Vec<CellState> = back.cells.iter().map(|v| classify(*v, 25, 65)).collect();
    assert_eq!(expected, got);
    assert!(got.iter().filter(|s| **s == CellState::Occupied).count() > 100);
    assert!(got.iter().filter(|s| **s == CellState::Free).count() > 1000);
}

#[test]
fn non_finite_inputs_do_not_poison_the_estimate() {
    let env = room();
    let world = World::build(&env);
    let mut lrf = Lrf::new(&LrfConfig::default());
    let mut slam = Slam::new(&SlamConfig::default()).expect("config");
    let p = Pose2::new(2.0, 2.0, 0.0);
    let scan = lrf.scan(&world, &p);
    slam.step(&view(&scan), p, 0);
    let step = slam.step(&view(&scan), Pose2 { x: f64::NAN, y: 0.0, yaw: 0.0 }, 1);
    assert!(pose_error(&step.pose, &p).0 < 0.01, "{step:?}");
    let mut bad = view(&scan);
    bad.angle_increment_rad = f64::NAN;
    let step = slam.step(&bad, p, 2);
    assert!(step.pose.x.is_finite() && !step.matched);
    let mut nan_ranges = scan.clone();
    nan_ranges.ranges_m.iter_mut().step_by(2).for_each(|r| *r = f32::NAN);
    let step = slam.step(&view(&nan_ranges), p, 3);
    assert!(step.matched && pose_error(&step.pose, &p).0 < 0.01, "{step:?}");
    let mut cells = vec![0i8; 10];
    assert_eq!(slam.occupancy_into(&mut cells), None);
    let mut cells = vec![0i8; slam.geometry().n_cells()];
    assert_eq!(slam.occupancy_into(&mut cells), Some(slam.geometry()));
    assert_eq!(cells, slam.occupancy().cells);
}

#[test]
fn configuration_reads_partial_tables_and_rejects_unknown_keys() {
    let c: SlamConfig =
        serde_json::from_str(r#"{"max_range_m": 30.0, "matcher": {"n_levels": 2}, "voxels": {"size_m": 0.1}}"#)
            .expect("partial config");
    assert_eq!((c.max_range_m, c.matcher.n_levels, c.voxels.size_m), (30.0, 2, 0.1));
    assert_eq!(c.resolution_m, SlamConfig::default().resolution_m);
    assert!(serde_json::from_str::<SlamConfig>(r#"{"resolution": 0.1}"#).is_err());
    assert!(serde_json::from_str::<SlamConfig>(r#"{"matcher": {"levels": 2}}"#).is_err());
    let e = SlamConfig { matcher: MatcherConfig { n_levels: 7, ..MatcherConfig::default() }, ..SlamConfig::default() }
        .validate()
        .expect_err("seven levels");
    assert_eq!(e.field, "matcher.n_levels");
    let e = Slam::new(&SlamConfig { log_odds_miss: 0.4, ..SlamConfig::default() }).expect_err("a positive miss");
    assert_eq!(e.field, "log_odds_miss");
}

/// The oracle's start: a known map (the ground truth's reachable floor free, its walls and
/// furniture occupied, the rest unknown) is the grid before any scan, and the very first scan is
/// matched against it: a prediction 0.15 m and 4 degrees off is undone at once (without the
/// odometry prior, which at a first scan claims no motion and would rightly hold the pose).
#[test]
fn a_known_map_is_the_grid_from_the_start_and_the_first_scan_matches_it() {
    let env = room();
    let truth = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    let cells = truth
        .occupied
        .iter()
        .zip(&truth.reachable)
        .map(|(&occupied, &reachable)| {
            if occupied {
                100
            } else if reachable {
                0
            } else {
                -1
            }
        })
        .collect();
    let geometry = vantage_grid::GridGeometry::new(truth.resolution_m, truth.origin, truth.width, truth.height);
    let prior = Grid { geometry, cells };
    let config = SlamConfig { odometry_prior: false, ..SlamConfig::default() };
    let mut slam = Slam::with_prior(&config, &prior, 25, 65).expect("a known map");
    assert_eq!(slam.version(), 1);
    let grid = slam.occupancy();
    let state = |p: [f64; 2]| grid.at_world(p).map(|v| classify(*v, 25, 65));
    assert_eq!(state([2.0, 2.0]), Some(CellState::Free));
    assert_eq!(state([5.0, 1.0]), Some(CellState::Occupied), "the inner wall");
    assert_eq!(state([1.0, 5.0]), Some(CellState::Occupied), "the cabinet");
    // Outside the outer wall nothing is known.
    assert!(state([-0.3, 3.0]).is_none_or(|s| s == CellState::Unknown));
    let free = slam.free_area_m2();
    assert!((free - truth.free_area_m2()).abs() < 0.05 * truth.free_area_m2(), "{free} vs {}", truth.free_area_m2());

    let world = World::build(&env);
    let mut lrf = Lrf::new(&LrfConfig { sigma_m: 0.0, ..LrfConfig::default() });
    let at = Pose2::new(2.0, 2.0, 0.3);
    let claimed = at.compose(&Pose2::new(0.15, -0.05, 4f64.to_radians()));
    let scan = lrf.scan(&world, &at);
    let step = slam.step(&view(&scan), claimed, 0);
    let (dt, dr) = pose_error(&step.pose, &at);
    assert!(step.matched && dt < 0.01 && dr < 0.3f64.to_radians(), "{step:?}: {dt} m, {} deg", dr.to_degrees());
    // Without the known map the first scan has nothing to match.
    let mut blank = Slam::new(&config).expect("config");
    assert!(!blank.step(&view(&scan), claimed, 0).matched);

    let empty = Grid { geometry: vantage_grid::GridGeometry::new(0.05, [0.0, 0.0], 0, 0), cells: Vec::new() };
    let e = Slam::with_prior(&SlamConfig::default(), &empty, 25, 65).expect_err("no cells");
    assert_eq!(e.to_string(), "slam.prior_map: the known map has no cells");
}
