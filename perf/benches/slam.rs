//! SLAM's cost per scan (match + map update) on a 400 x 400 grid, by beam count, and the cost
//! of integrating one depth image into the voxel map, by image size. Environment A's corridor,
//! scans rendered beforehand so that only SLAM is timed.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vantage_geometry::Pose2;
use vantage_lrf::{Lrf, LrfConfig, Scan};
use vantage_rgbd::{Rgbd, RgbdConfig};
use vantage_slam::{DepthView, ScanView, Slam, SlamConfig};
use vantage_world::{Environment, World};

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

/// A 20 m x 20 m grid (400 x 400 cells at 0.05 m) that never grows, updated on every scan.
fn config() -> SlamConfig {
    SlamConfig {
        initial_size_m: 20.0,
        max_size_m: 20.0,
        min_update_distance_m: 0.0,
        min_update_angle_rad: 0.0,
        ..SlamConfig::default()
    }
}

fn slam_scan_update(c: &mut Criterion) {
    let env = Environment::builtin("A").expect("environment A is built in");
    let world = World::build(&env);
    // East along the corridor, 4 cm per scan (0.4 m/s at 10 Hz), turning slowly.
    let path: Vec<Pose2> = (0..300).map(|i| Pose2::new(2.0 + 0.04 * i as f64, 9.25, 0.002 * i as f64)).collect();
    let mut group = c.benchmark_group("slam_scan_update");
    for n_beams in [360usize, 720, 1440] {
        let mut lrf = Lrf::new(&LrfConfig { n_beams, seed: 7, ..LrfConfig::default() });
        let scans: Vec<Scan> = path.iter().map(|p| lrf.scan(&world, p)).collect();
        let mut slam = Slam::new(&config()).expect("config");
        // The map of the first 200 scans; the timed steps go on from there, back and forth.
        for (i, (scan, pose)) in scans.iter().zip(&path).take(200).enumerate() {
            slam.step(&view(scan), *pose, i as u64);
        }
        let g = slam.geometry();
        assert_eq!((g.width, g.height), (400, 400));
        let order: Vec<usize> = (200..300).chain((200..300).rev()).collect();
        let mut k = 0usize;
        group.bench_with_input(BenchmarkId::from_parameter(n_beams), &n_beams, |b, _| {
            b.iter(|| {
                let i = order[k % order.len()];
                k += 1;
                black_box(slam.step(&view(&scans[i]), path[i], k as u64))
            })
        });
    }
    group.finish();
}

fn slam_depth_integration(c: &mut Criterion) {
    let env = Environment::builtin("A").expect("environment A is built in");
    let world = World::build(&env);
    let pose = Pose2::new(3.5, 6.0, -1.2);
    let mut group = c.benchmark_group("slam_depth_integration");
    for (w, h) in [(80usize, 60usize), (160, 120), (320, 240)] {
        let rgbd_config = RgbdConfig { width: w, height: h, ..RgbdConfig::default() };
        let frame = Rgbd::new(&rgbd_config).render(&world, &pose);
        let depth = DepthView { pinhole: frame.pinhole(), depth_m: &frame.depth_m };
        let camera = rgbd_config.camera_pose(&pose);
        let mut slam = Slam::new(&config()).expect("config");
        group.bench_with_input(BenchmarkId::from_parameter(format!("{w}x{h}")), &(w, h), |b, _| {
            b.iter(|| black_box(slam.integrate_depth(&depth, &camera)))
        });
    }
    group.finish();
}

criterion_group!(benches, slam_scan_update, slam_depth_integration);
criterion_main!(benches);
