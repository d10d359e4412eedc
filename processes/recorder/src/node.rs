//! The recorder's loop: takes every input each tick, asks the [`Schedule`] what is due, copies
//! that out of shared memory and queues it for the writer thread. On the shutdown tick it
//! queues what is still unwritten and waits for the file to be finished.

use anyhow::Context;
use vantage_msg::services::{
    ACK, DEPTH, GRID, GROUND_TRUTH, MISSION, OBJECTS, ODOMETRY, PATH, POSE_ESTIMATE, SCAN, TOUR, VIEWPOINTS,
};
use vantage_msg::{MAX_VIEWPOINT_HEADINGS, MAX_VIEWPOINTS, StageAck, Viewpoint, ack_kind};
use vantage_recorder::{
    CAMERA_FRAME, DepthRecord, FILE_NAME, GridRecord, LASER_FRAME, LiveView, McapRecorder, MissionRecord, Mount,
    ObjectMark, ObjectsRecord, PoseKind, Record, RecorderConfig, ScanRecord, Schedule, TourRecord, ViewpointMark,
    ViewpointsRecord,
};
use vantage_runtime::convert::{camera_pose, pinhole_from_msg, pose_from_msg};
use vantage_runtime::{PoseTracker, Stage, StageArgs};

/// Odometry poses kept to move an estimate to a depth frame's stamp (10 s at 20 Hz).
const ODOM_HISTORY: usize = 200;

fn mark(v: &Viewpoint) -> ViewpointMark {
    let n = usize::from(v.n_headings).min(MAX_VIEWPOINT_HEADINGS);
    ViewpointMark {
        id: v.id,
        kind: v.kind().ok(),
        position_m: [v.x_m, v.y_m],
        headings_rad: v.headings_rad[..n].to_vec(),
    }
}

/// The name a stage gave itself in its acknowledgement.
fn stage_name(ack: &StageAck) -> String {
    let end = ack.stage_name.iter().position(|b| *b == 0).unwrap_or(ack.stage_name.len());
    String::from_utf8_lossy(&ack.stage_name[..end]).into_owned()
}

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let config: RecorderConfig = args.load_config()?;
    config.validate()?;
    let out_dir = args.out_dir.clone().context("the recorder needs the run's output folder (--out-dir)")?;
    let mut stage = Stage::new(args)?;
    let mut grids = stage.input(&GRID)?;
    let mut scans = stage.input(&SCAN)?;
    let mut depth = stage.input(&DEPTH)?;
    let mut estimates = stage.input(&POSE_ESTIMATE)?;
    let mut ground_truth = stage.input(&GROUND_TRUTH)?;
    let mut odometry = stage.input(&ODOMETRY)?;
    let mut paths = stage.input(&PATH)?;
    let mut viewpoints = stage.input(&VIEWPOINTS)?;
    let mut tours = stage.input(&TOUR)?;
    let mut objects = stage.input(&OBJECTS)?;
    let mut missions = stage.input(&MISSION)?;
    let mut acks = stage.input(&ACK)?;
    let live = match config.live_port {
        Some(port) => {
            let live = LiveView::start(&config.live_host, port)?;
            if let Some(port) = live.port() {
                eprintln!("recorder: Foxglove live view on ws://{}:{port}", config.live_host);
            }
            Some(live)
        }
        None => None,
    };
    let mut recorder = Some(McapRecorder::start(&out_dir.join(FILE_NAME), &config, live)?);
    stage.ready()?;

    let mut schedule = Schedule::new(&config);
    let mut tracker = PoseTracker::new(ODOM_HISTORY);
    stage.run_loop(|stage, tick| {
        let Some(rec) = recorder.as_mut() else { return Ok(()) };
        for o in odometry.take(tick)? {
            let o = o.payload();
            let pose = pose_from_msg(&o.pose);
            tracker.add_odometry(o.header.stamp_ns, pose);
            if schedule.pose_due(PoseKind::Odometry, o.header.stamp_ns) {
                rec.send(Record::Pose { kind: PoseKind::Odometry, stamp_ns: o.header.stamp_ns, pose })?;
            }
        }
        for e in estimates.take(tick)? {
            let e = e.payload();
            let pose = pose_from_msg(&e.pose);
            tracker.set_estimate(e.header.stamp_ns, pose);
            if schedule.pose_due(PoseKind::Estimate, e.header.stamp_ns) {
                rec.send(Record::Pose { kind: PoseKind::Estimate, stamp_ns: e.header.stamp_ns, pose })?;
            }
        }
        for g in ground_truth.take(tick)? {
            let g = g.payload();
            if schedule.pose_due(PoseKind::GroundTruth, g.header.stamp_ns) {
                let pose = pose_from_msg(&g.pose);
                rec.send(Record::Pose { kind: PoseKind::GroundTruth, stamp_ns: g.header.stamp_ns, pose })?;
            }
        }
        for s in scans.take(tick)? {
            let s = s.payload();
            let stamp_ns = s.header.stamp_ns;
            if schedule.mount_due(LASER_FRAME) {
                let mount =
                    Mount { forward_m: f64::from(s.mount_x_m), height_m: f64::from(s.mount_z_m), tilt_down_rad: 0.0 };
                rec.send(Record::SensorMount { frame: LASER_FRAME, stamp_ns, mount })?;
            }
            if schedule.scan_due(stamp_ns) {
                rec.send(Record::Scan(ScanRecord {
                    stamp_ns,
                    angle_min_rad: s.angle_min_rad,
                    angle_increment_rad: s.angle_increment_rad,
                    range_max_m: s.range_max_m,
                    ranges_m: s.ranges().to_vec(),
                }))?;
            }
        }
        for f in depth.take(tick)? {
            let f = f.payload();
            let stamp_ns = f.header.stamp_ns;
            if schedule.mount_due(CAMERA_FRAME) {
                let mount = Mount {
                    forward_m: f64::from(f.mount_x_m),
                    height_m: f64::from(f.mount_z_m),
                    tilt_down_rad: f64::from(f.tilt_down_rad),
                };
                rec.send(Record::SensorMount { frame: CAMERA_FRAME, stamp_ns, mount })?;
            }
            // The point cloud is built at SLAM's estimate, moved along the odometry to the frame.
            let camera = || tracker.pose_at(stamp_ns).map(|p| camera_pose(f, &p));
            if let Some((image, cloud_camera)) = schedule.depth_record(stamp_ns, camera) {
                rec.send(Record::Depth(DepthRecord {
                    stamp_ns,
                    pinhole: pinhole_from_msg(f),
                    depth_m: f.depths().to_vec(),
                    image,
                    cloud_camera,
                }))?;
            }
        }
        if let Some(g) = grids.latest(tick)? {
            let g = g.payload();
            if schedule.wants_grid(g.version) {
                schedule.offer_grid(GridRecord {
                    stamp_ns: g.header.stamp_ns,
                    version: g.version,
                    resolution_m: g.resolution_m,
                    origin_m: [g.origin_x_m, g.origin_y_m],
                    width: g.width as usize,
                    height: g.height as usize,
                    cells: g.cells().to_vec(),
                });
            }
        }
        if let Some(g) = schedule.take_grid(tick.shutdown) {
            rec.send(Record::Grid(g))?;
        }
        if let Some(p) = paths.latest(tick)? {
            let p = p.payload();
            rec.send(Record::Path { stamp_ns: p.header.stamp_ns, points_m: p.points().to_vec() })?;
        }
        if let Some(v) = viewpoints.latest(tick)? {
            let v = v.payload();
            let complete = [v.exploration_complete != 0, v.coverage_complete != 0, v.verification_complete != 0];
            schedule.sets_state(v.version, v.triggers().ok(), complete);
            if schedule.viewpoints_due(v.version) {
                rec.send(Record::Viewpoints(ViewpointsRecord {
                    stamp_ns: v.header.stamp_ns,
                    version: v.version,
                    viewpoints: v.viewpoints().iter().map(mark).collect(),
                }))?;
            }
        }
        if let Some(t) = tours.latest(tick)? {
            let t = t.payload();
            let n = (t.n_stops as usize).min(MAX_VIEWPOINTS);
            let tour = TourRecord {
                stamp_ns: t.header.stamp_ns,
                stops: t.stops[..n].iter().map(mark).collect(),
                target: (t.has_target != 0).then(|| mark(&t.target)),
            };
            if schedule.tour_due(&tour) {
                rec.send(Record::Tour(tour))?;
            }
        }
        if let Some(o) = objects.latest(tick)? {
            let o = o.payload();
            let objects = ObjectsRecord {
                stamp_ns: o.header.stamp_ns,
                objects: o
                    .objects()
                    .iter()
                    .map(|m| ObjectMark {
                        id: m.id,
                        class_name: ObjectMark::class_label(m.class_id),
                        position_m: m.position_m,
                        confidence: m.best_confidence,
                        flags: m.flags().ok(),
                    })
                    .collect(),
            };
            if schedule.objects_due(&objects) {
                rec.send(Record::Objects(objects))?;
            }
        }
        if let Some(m) = missions.latest(tick)? {
            let m = m.payload();
            schedule.offer_mission(MissionRecord {
                stamp_ns: m.header.stamp_ns,
                phase: m.phase().ok(),
                done: m.done != 0,
                completed: m.completed != 0,
                termination: m.termination().ok(),
                n_replans: m.n_replans,
                n_reached: m.n_reached,
                n_dropped: m.n_dropped,
                sets_version: 0,
                triggers: None,
                complete: [false; 3],
            });
        }
        if let Some(m) = schedule.mission_to_write() {
            rec.send(Record::Mission(m))?;
        }
        // Each stage's acknowledgement of an earlier tick carries that tick's compute time.
        let mut done = Vec::new();
        for a in acks.take(tick)? {
            let a = a.payload();
            if a.kind == ack_kind::TICK_DONE {
                done.push((a.header.tick, a.header.stage_id, stage_name(a), a.compute_ns));
            }
        }
        let computes = schedule.computes_due(tick.tick, tick.sim_time_ns, tick.period_ns, done);
        if !computes.is_empty() {
            rec.send(Record::Compute(computes))?;
        }
        if tick.shutdown
            && let Some(rec) = recorder.take()
        {
            let n_waits = rec.n_waits;
            let summary = rec.finish()?;
            stage.report_extra("mcap_messages", summary.messages as f64);
            stage.report_extra("mcap_voxels", summary.voxels as f64);
            stage.report_extra("mcap_queue_full_waits", n_waits as f64);
        }
        Ok(())
    })
}
