//! Ray-casting cost of the simulated sensors, and one simulator step, on environment A.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vantage_lrf::{Lrf, LrfConfig, Scan};
use vantage_rgbd::{Rgbd, RgbdConfig};
use vantage_sim::{Sim, SimConfig, VelocityCmd};
use vantage_world::{Environment, World};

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

fn sim_step(c: &mut Criterion) {
    let env = env_a();
    let mut sim = Sim::new(&env, &SimConfig::default());
    c.bench_function("sim_step", |b| {
        b.iter(|| black_box(sim.step(VelocityCmd { linear_mps: 0.2, angular_radps: 0.3 })))
    });
}

criterion_group!(benches, lrf_scan, rgbd_frame, sim_step);
criterion_main!(benches);
