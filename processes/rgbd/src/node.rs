//! The camera's loop: on each clock tick a frame is due, render it from the tick's ground-truth pose.
//! The message carries the camera's mount, not its pose: consumers use their own estimate.

use std::time::Instant;
use vantage_geometry::Pose2;
use vantage_msg::services::{DEPTH, GROUND_TRUTH};
use vantage_msg::{MAX_INSTANCES, MAX_PIXELS, NO_CLASS};
use vantage_rgbd::{Rgbd, RgbdConfig};
use vantage_runtime::{Histogram, Stage, StageArgs};
use vantage_world::{Environment, World};

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut config: RgbdConfig = args.load_config()?;
    config.seed = args.stream_seed(3);
    config.apply_robot(&args.robot()?);
    config.validate().map_err(|e| anyhow::anyhow!("{}", e.within(&args.stage_name)))?;
    anyhow::ensure!(
        config.width * config.height <= MAX_PIXELS,
        "robot.camera.width x height = {}x{}: must be at most the message's {MAX_PIXELS} pixels",
        config.width,
        config.height
    );
    let env = Environment::resolve(&args.env)?;
    anyhow::ensure!(
        env.objects.len() < MAX_INSTANCES,
        "{} objects exceed the frame's {MAX_INSTANCES} instance ids",
        env.objects.len()
    );
    // Instance id i + 1 is object i: its class is what the colour image would show.
    let mut instance_class = [NO_CLASS; MAX_INSTANCES];
    for (i, object) in env.objects.iter().enumerate() {
        instance_class[i + 1] = object.class_id;
    }
    let world = World::build(&env);
    let mut rgbd = Rgbd::new(&config);
    let mut frame = rgbd.render(&world, &Pose2::default());
    let mut render_time = Histogram::new();

    let mut stage = Stage::new(args)?;
    let mut ground_truth = stage.input(&GROUND_TRUTH)?;
    let mut out = stage.output(&DEPTH)?;
    stage.ready()?;
    stage.run_loop(|stage, tick| {
        // A reading per due clock tick: an input's wake-up (real time) leaves the pose for it.
        if !tick.by_clock {
            return Ok(());
        }
        let gt = ground_truth.latest(tick)?;
        if let Some(gt) = gt.filter(|_| tick.is_due(config.rate_hz)) {
            let gt = gt.payload();
            let started = Instant::now();
            rgbd.set_tilt_down(gt.head_tilt_down_rad);
            rgbd.render_into(&world, &Pose2::new(gt.pose.x_m, gt.pose.y_m, gt.pose.yaw_rad), &mut frame);
            render_time.record_ns(started.elapsed().as_nanos() as u64);
            let n = frame.depth_m.len();
            out.publish_stamped(tick, gt.header.stamp_ns, gt.header.publish_ns, |m| {
                m.width = frame.width as u32;
                m.height = frame.height as u32;
                m.fx = frame.fx as f32;
                m.fy = frame.fy as f32;
                m.cx = frame.cx as f32;
                m.cy = frame.cy as f32;
                m.range_min_m = frame.range_min_m as f32;
                m.range_max_m = frame.range_max_m as f32;
                m.mount_x_m = frame.mount_x_m as f32;
                m.mount_z_m = frame.mount_z_m as f32;
                m.tilt_down_rad = frame.tilt_down_rad as f32;
                m.depth_m[..n].copy_from_slice(&frame.depth_m);
                m.instance[..n].copy_from_slice(&frame.instance);
                m.instance_class = instance_class;
            })?;
        }
        if tick.shutdown {
            let s = render_time.summary();
            stage.report_extra("raycast_per_frame_p50_us", s.p50_ns as f64 * 1e-3);
            stage.report_extra("raycast_per_frame_p99_us", s.p99_ns as f64 * 1e-3);
            stage.report_extra("pixels_per_frame", (config.width * config.height) as f64);
        }
        Ok(())
    })
}
