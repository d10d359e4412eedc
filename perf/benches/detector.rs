//! Detection plus fusion per depth frame, on a frame of environment A rendered once per size.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vantage_detector::{Camera, Detector, DetectorConfig, FrameView, NO_CLASS, SemanticMap};
use vantage_geometry::Pose2;
use vantage_rgbd::{Rgbd, RgbdConfig};
use vantage_world::{Environment, World};

fn detect_and_fuse(c: &mut Criterion) {
    let env = Environment::builtin("A").expect("environment A is built in");
    let world = World::build(&env);
    let classes: Vec<u16> = std::iter::once(NO_CLASS).chain(env.objects.iter().map(|o| o.class_id)).collect();
    // In the south-west office, facing the chair and the laptop on the desk.
    let robot = Pose2::new(3.0, 5.0, -2.3);
    let mut group = c.benchmark_group("detector_frame");
    for (w, h) in [(80usize, 60usize), (160, 120), (320, 240)] {
        let frame = Rgbd::new(&RgbdConfig { width: w, height: h, ..RgbdConfig::default() }).render(&world, &robot);
        let view = FrameView {
            camera: Camera { pinhole: frame.pinhole(), pose: frame.camera_pose },
            depth_m: &frame.depth_m,
            instance: &frame.instance,
            instance_class: &classes,
        };
        let config = DetectorConfig { seed: 1, ..DetectorConfig::default() };
        let mut detector = Detector::new(&config).expect("the default configuration is valid");
        let mut map = SemanticMap::new(&config);
        let n = detector.detect(&view).expect("a rendered frame is well formed").len();
        assert!(n >= 2, "the benchmark frame should show objects, got {n} detections");
        let mut time_ns = 0u64;
        group.bench_with_input(BenchmarkId::from_parameter(format!("{w}x{h}")), &(w, h), |b, _| {
            b.iter(|| {
                time_ns += 200_000_000;
                let detections = detector.detect(black_box(&view)).expect("well formed");
                black_box(map.update(&detections, time_ns));
                black_box(map.record_misses(&view, detector.classes(), time_ns).expect("well formed"));
            })
        });
    }
    group.finish();
}

criterion_group!(benches, detect_and_fuse);
criterion_main!(benches);
