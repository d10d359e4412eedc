//! The laser's loop: on each clock tick a scan is due, cast it from the tick's ground-truth pose.

use std::time::Instant;
use vantage_geometry::Pose2;
use vantage_lrf::{Lrf, LrfConfig, Scan};
use vantage_msg::MAX_BEAMS;
use vantage_msg::services::{GROUND_TRUTH, SCAN};
use vantage_runtime::{Histogram, Stage, StageArgs};
use vantage_world::{Environment, World};

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut config: LrfConfig = args.load_config()?;
    config.seed = args.stream_seed(2);
    config.apply_robot(&args.robot()?);
    config.validate().map_err(|e| anyhow::anyhow!("{}", e.within("robot.lrf")))?;
    anyhow::ensure!(
        config.n_beams <= MAX_BEAMS,
        "robot.lrf.n_beams = {}: must be at most the message's capacity {MAX_BEAMS}",
        config.n_beams
    );
    let world = World::build(&Environment::resolve(&args.env)?);
    let mut lrf = Lrf::new(&config);
    let mut scan = Scan::default();
    let mut cast_time = Histogram::new();

    let mut stage = Stage::new(args)?;
    let mut ground_truth = stage.input(&GROUND_TRUTH)?;
    let mut out = stage.output(&SCAN)?;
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
            lrf.scan_into(&world, &Pose2::new(gt.pose.x_m, gt.pose.y_m, gt.pose.yaw_rad), &mut scan);
            cast_time.record_ns(started.elapsed().as_nanos() as u64);
            out.publish_stamped(tick, gt.header.stamp_ns, gt.header.publish_ns, |m| {
                m.angle_min_rad = scan.angle_min_rad;
                m.angle_increment_rad = scan.angle_increment_rad;
                m.range_min_m = scan.range_min_m;
                m.range_max_m = scan.range_max_m;
                m.mount_x_m = scan.mount_x_m;
                m.mount_z_m = scan.mount_z_m;
                m.n_beams = scan.ranges_m.len() as u32;
                m.ranges_m[..scan.ranges_m.len()].copy_from_slice(&scan.ranges_m);
            })?;
        }
        if tick.shutdown {
            let s = cast_time.summary();
            stage.report_extra("raycast_per_scan_p50_us", s.p50_ns as f64 * 1e-3);
            stage.report_extra("raycast_per_scan_p99_us", s.p99_ns as f64 * 1e-3);
            stage.report_extra("beams_per_scan", config.n_beams as f64);
        }
        Ok(())
    })
}
