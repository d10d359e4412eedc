//! Ray-casting cost of the simulated sensors (each by its binned and its per-ray path), and one
//! simulator step, on environment A.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vantage_lrf::{Lrf, LrfConfig, Scan};
use vantage_rgbd::{Rgbd, RgbdConfig};
use vantage_sim::{Sim, SimConfig, VelocityCmd};
use vantage_world::{CastPath, Environment, World};

fn env_a() -> Environment {
    Environment::builtin("A").expect("environment A is built in")
}

fn lrf_scan(c: &mut Criterion) {
    let env = env_a();
    let world = World::build(&env);
    let pose = env.robot_start;
    let mut group = c.benchmark_group("lrf_scan");
    for n_beams in [360usize, 720, 1440] {
        let mut lrf = Lrf::new(&LrfConfig { n_beams, ..LrfConfig::default() });
        let mut scan = Scan::default();
        group.bench_with_input(BenchmarkId::from_parameter(n_beams), &n_beams, |b, _| {
            b.iter(|| {
                lrf.scan_into(&world, &pose, &mut scan);
                black_box(&scan);
            })
        });
    }
    group.finish();
}

fn rgbd_frame(c: &mut Criterion) {
    let env = env_a();
    let world = World::build(&env);
    let pose = env.robot_start;
    let mut group = c.benchmark_group("rgbd_frame");
    group.sample_size(30);
    for (w, h) in [(80usize, 60usize), (160, 120), (320, 240)] {
        let mut rgbd = Rgbd::new(&RgbdConfig { width: w, height: h, ..RgbdConfig::default() });
        let mut frame = rgbd.render(&world, &pose);
        group.bench_with_input(BenchmarkId::from_parameter(format!("{w}x{h}")), &(w, h), |b, _| {
            b.iter(|| {
                rgbd.render_into(&world, &pose, &mut frame);
                black_box(&frame);
            })
        });
    }
    group.finish();
}

/// Route poses of environment A: the start, then the start of each leg facing along it.
fn route_poses(env: &Environment) -> Vec<vantage_geometry::Pose2> {
    let mut poses = vec![env.robot_start];
    poses.extend(
        env.route
            .windows(2)
            .map(|w| vantage_geometry::Pose2::new(w[0][0], w[0][1], (w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0]))),
    );
    poses
}

/// One default 720-beam scan at each route pose of environment A, by each cast path.
fn lrf_cast_path(c: &mut Criterion) {
    let env = env_a();
    let world = World::build(&env);
    let poses = route_poses(&env);
    let mut group = c.benchmark_group("lrf_cast_path");
    for (name, path) in [("binned", CastPath::Binned), ("per_ray", CastPath::PerRay)] {
        let mut lrf = Lrf::new(&LrfConfig::default());
        let mut scan = Scan::default();
        group.bench_with_input(BenchmarkId::new(name, poses.len()), &path, |b, &path| {
            b.iter(|| {
                for pose in &poses {
                    lrf.scan_with(&world, pose, &mut scan, path);
                    black_box(&scan);
                }
            })
        });
    }
    group.finish();
}

/// One default 160 x 120 frame on one thread in environment A, at the start and along the route,
/// by each cast path: the binned path is the one the camera runs, the per-ray path the
/// reference it reproduces bit for bit.
fn rgbd_cast_path(c: &mut Criterion) {
    let env = env_a();
    let world = World::build(&env);
    let mut poses = vec![env.robot_start];
    poses.extend(
        env.route
            .windows(2)
            .map(|w| vantage_geometry::Pose2::new(w[0][0], w[0][1], (w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0]))),
    );
    let mut group = c.benchmark_group("rgbd_cast_path");
    group.sample_size(30);
    for (name, path) in [("binned", CastPath::Binned), ("per_ray", CastPath::PerRay)] {
        let mut rgbd = Rgbd::new(&RgbdConfig { render_threads: 1, ..RgbdConfig::default() });
        let mut frame = rgbd.render(&world, &env.robot_start);
        group.bench_with_input(BenchmarkId::new(name, poses.len()), &path, |b, &path| {
            b.iter(|| {
                for pose in &poses {
                    rgbd.render_with(&world, pose, &mut frame, path);
                    black_box(&frame);
                }
            })
        });
    }
    group.finish();
}

fn sim_step(c: &mut Criterion) {
    let env = env_a();
    let mut sim = Sim::new(&env, &SimConfig::default());
    c.bench_function("sim_step", |b| {
        b.iter(|| black_box(sim.step(VelocityCmd { linear_mps: 0.2, angular_radps: 0.3, head_tilt_down_rad: None })))
    });
}

criterion_group!(benches, lrf_scan, lrf_cast_path, rgbd_frame, rgbd_cast_path, sim_step);
criterion_main!(benches);
