//! SLAM's loop: each scan is matched at its stamp's odometry and the pose estimate published;
//! the grid is published when it changed, at most every [`GRID_MIN_PERIOD_NS`]; each depth frame
//! is queued for the voxel map (a [`DepthWorker`]) at the estimated pose of its stamp; at each
//! checkpoint (on the worker, off the tick) and at the end `cloud.ply` is written to the run's
//! output folder.

use std::collections::BTreeMap;
use vantage_geometry::Pose2;
use vantage_msg::services::{DEPTH, GRID, GROUND_TRUTH, ODOMETRY, POSE_ESTIMATE, SCAN};
use vantage_runtime::convert::{camera_pose, pinhole_from_msg, pose_from_msg, pose_to_msg};
use vantage_runtime::{PoseTracker, Stage, StageArgs};
use vantage_slam::{DepthView, DepthWorker, ScanView, Slam, SlamConfig, VoxelMap};

/// The grid is published at most this often (simulated time): twice a second.
pub const GRID_MIN_PERIOD_NS: u64 = 500_000_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PoseSource {
    Slam,
    GroundTruth,
}

pub fn run(args: &StageArgs, source: PoseSource) -> anyhow::Result<()> {
    let mut config: SlamConfig = args.load_config()?;
    if source == PoseSource::GroundTruth {
        // The ground truth stands in for the odometry; a near-zero noise model pins the match to it.
        config.odometry_translation_noise = 1e-6;
        config.odometry_rotation_noise = 1e-6;
        config.odometry_min_translation_sigma_m = 1e-6;
        config.odometry_min_rotation_sigma_rad = 1e-6;
    }
    let mut slam = match &config.prior_map {
        Some(path) => {
            let prior = vantage_slam::read_map_yaml(path)?;
            let occupancy = args.robot()?.occupancy;
            eprintln!("slam: starting from the known map {}", path.display());
            Slam::with_prior(&config, &prior, occupancy.free_at, occupancy.occupied_at)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
        }
        None => Slam::new(&config)?,
    };
    let mut depth = DepthWorker::new(VoxelMap::new(&config.voxels))?;
    let mut tracker = PoseTracker::new(400);
    let mut truth: BTreeMap<u64, Pose2> = BTreeMap::new();

    let mut stage = Stage::new(args)?;
    let mut scans = stage.input(&SCAN)?;
    let mut odometry = stage.input(&ODOMETRY)?;
    let mut frames = stage.input(&DEPTH)?;
    let mut ground_truth = match source {
        PoseSource::GroundTruth => Some(stage.input(&GROUND_TRUTH)?),
        PoseSource::Slam => None,
    };
    let mut pose_out = stage.output(&POSE_ESTIMATE)?;
    let mut grid_out = stage.output(&GRID)?;
    stage.ready()?;

    let mut published_version = u64::MAX;
    let mut last_grid_ns: Option<u64> = None;
    // The source stamp of the oldest scan integrated since the last grid went out.
    let mut grid_source_ns: Option<u64> = None;
    let mut next_cloud_s = vantage_runtime::CHECKPOINT_EVERY_S;
    stage.run_loop(|stage, tick| {
        for o in odometry.take(tick)? {
            tracker.add_odometry(o.payload().header.stamp_ns, pose_from_msg(&o.payload().pose));
        }
        if let Some(gt) = &mut ground_truth {
            for g in gt.take(tick)? {
                truth.insert(g.payload().header.stamp_ns, pose_from_msg(&g.payload().pose));
            }
            while truth.len() > 400 {
                truth.pop_first();
            }
        }
        for s in scans.take(tick)? {
            let s = s.payload();
            let stamp = s.header.stamp_ns;
            let prior = match source {
                PoseSource::GroundTruth => truth.get(&stamp).copied(),
                PoseSource::Slam => tracker.odometry_at(stamp),
            };
            let Some(prior) = prior else { continue };
            let view = ScanView {
                angle_min_rad: f64::from(s.angle_min_rad),
                angle_increment_rad: f64::from(s.angle_increment_rad),
                range_min_m: f64::from(s.range_min_m),
                range_max_m: f64::from(s.range_max_m),
                ranges_m: s.ranges(),
                mount_x_m: f64::from(s.mount_x_m),
            };
            let step = slam.step(&view, prior, stamp);
            // The next grid holds this scan: its latency counts from the oldest scan it holds.
            grid_source_ns.get_or_insert(s.header.source_ns);
            let pose = if source == PoseSource::GroundTruth { prior } else { step.pose };
            tracker.set_estimate(stamp, pose);
            pose_out.publish_stamped(tick, stamp, s.header.source_ns, |m| {
                m.pose = pose_to_msg(&pose);
                m.covariance = step.covariance;
                m.source = match source {
                    PoseSource::Slam => vantage_msg::PoseSource::Slam,
                    PoseSource::GroundTruth => vantage_msg::PoseSource::GroundTruth,
                }
                .code();
            })?;
        }
        for f in frames.take(tick)? {
            let f = f.payload();
            let Some(robot) = tracker.pose_at(f.header.stamp_ns) else { continue };
            let camera = camera_pose(f, &robot);
            let view = DepthView { pinhole: pinhole_from_msg(f), depth_m: f.depths() };
            depth.integrate(&view, &camera)?;
        }
        let due = last_grid_ns.is_none_or(|t| tick.sim_time_ns >= t + GRID_MIN_PERIOD_NS);
        if slam.version() != published_version && (due || tick.shutdown) {
            let mut result = Ok(());
            grid_out.publish(tick, grid_source_ns.take().unwrap_or(tick.woke_ns), |m| {
                match slam.occupancy_into(&mut m.cells) {
                    Some(g) => {
                        m.resolution_m = g.resolution_m;
                        m.origin_x_m = g.origin[0];
                        m.origin_y_m = g.origin[1];
                        m.width = g.width as u32;
                        m.height = g.height as u32;
                    }
                    None => result = Err(anyhow::anyhow!("the map outgrew the grid message")),
                }
                m.version = slam.version();
                m.free_area_m2 = slam.free_area_m2();
            })?;
            result?;
            published_version = slam.version();
            last_grid_ns = Some(tick.sim_time_ns);
        }
        // The point cloud as far as it got, at each checkpoint: a run killed later keeps it.
        if !tick.shutdown
            && tick.time_s() >= next_cloud_s
            && let Some(dir) = &args.out_dir
        {
            next_cloud_s += vantage_runtime::CHECKPOINT_EVERY_S;
            depth.queue_write_ply(&dir.join("cloud.ply"))?;
        }
        for outcome in depth.written() {
            if let Err(e) = outcome {
                eprintln!("slam: checkpoint: {e}");
            }
        }
        if tick.shutdown {
            stage.report_extra("scans", slam.n_scans() as f64);
            stage.report_extra("scans_matched", slam.n_matched() as f64);
            let (voxels, n_depth_points) = depth.finish()?;
            stage.report_extra("depth_points", n_depth_points as f64);
            stage.report_extra("voxels", voxels.len() as f64);
            if let Some(dir) = &args.out_dir {
                let path = dir.join("cloud.ply");
                let n = voxels.write_ply(&path)?;
                stage.report_extra("cloud_points", n as f64);
            }
        }
        Ok(())
    })
}
