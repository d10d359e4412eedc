//! The detector's loop: each depth frame is read at the robot's *estimated* pose at the frame's
//! stamp (the newest SLAM estimate moved by odometry), detected, fused, and the object map
//! published.

use vantage_detector::{Camera, Detector, DetectorConfig, FrameView, SemanticMap};
use vantage_msg::services::{DEPTH, MISSION, OBJECTS, ODOMETRY, POSE_ESTIMATE};
use vantage_msg::{MAX_OBJECTS, MapObject, ObjectFlags};
use vantage_runtime::convert::{camera_pose, pinhole_from_msg, pose_from_msg};
use vantage_runtime::{PoseTracker, Stage, StageArgs};

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut config: DetectorConfig = args.load_config()?;
    config.seed = args.stream_seed(4);
    config.validate()?;
    let mut detector = Detector::new(&config)?;
    let mut map = SemanticMap::new(&config);
    let mut tracker = PoseTracker::new(200);
    let mut n_frames = 0u64;
    let mut n_bad_frames = 0u64;
    let mut n_detections = 0u64;

    let mut stage = Stage::new(args)?;
    let mut frames = stage.input(&DEPTH)?;
    let mut poses = stage.input(&POSE_ESTIMATE)?;
    let mut odometry = stage.input(&ODOMETRY)?;
    let mut missions = stage.input(&MISSION)?;
    let mut out = stage.output(&OBJECTS)?;
    stage.ready()?;
    stage.run_loop(|stage, tick| {
        for o in odometry.take(tick)? {
            tracker.add_odometry(o.payload().header.stamp_ns, pose_from_msg(&o.payload().pose));
        }
        for p in poses.take(tick)? {
            tracker.set_estimate(p.payload().header.stamp_ns, pose_from_msg(&p.payload().pose));
        }
        if let Some(m) = missions.latest(tick)? {
            map.set_phase(m.payload().phase().ok());
        }
        let mut changed = false;
        let mut source_ns = tick.woke_ns;
        for f in frames.take(tick)? {
            let f = f.payload();
            let Some(robot) = tracker.pose_at(f.header.stamp_ns) else { continue };
            let camera = Camera { pinhole: pinhole_from_msg(f), pose: camera_pose(f, &robot) };
            let view =
                FrameView { camera, depth_m: f.depths(), instance: f.instances(), instance_class: &f.instance_class };
            n_frames += 1;
            let detections = match detector.detect(&view) {
                Ok(d) => d,
                Err(e) => {
                    n_bad_frames += 1;
                    if n_bad_frames == 1 {
                        eprintln!("detector: frame at tick {} ignored: {e}", f.header.tick);
                    }
                    continue;
                }
            };
            n_detections += detections.len() as u64;
            let before = map.version();
            map.update(&detections, f.header.stamp_ns);
            map.record_misses(&view, detector.classes(), f.header.stamp_ns)?;
            changed |= map.version() != before;
            source_ns = f.header.source_ns;
        }
        if changed {
            out.publish(tick, source_ns, |m| {
                let mut n = 0;
                for (dst, o) in m.objects.iter_mut().zip(map.confirmed().take(MAX_OBJECTS)) {
                    *dst = MapObject {
                        id: o.id,
                        class_id: o.class_id,
                        flags: {
                            let mut flags = ObjectFlags::EMPTY;
                            flags.set(ObjectFlags::LOW_CONFIDENCE, o.low_confidence);
                            flags.set(ObjectFlags::VERIFIED, o.verified);
                            flags.bits()
                        },
                        position_m: o.position_m,
                        best_confidence: o.best_confidence,
                        first_confidence: o.first_confidence,
                        n_observations: o.n_observations,
                        seen_from_rad: o.seen_from_rad() as f32,
                        first_seen_ns: o.first_seen_ns,
                        verified_ns: o.verified_ns.unwrap_or(0),
                    };
                    n += 1;
                }
                m.n_objects = n;
                m.version = map.version();
            })?;
        }
        if tick.shutdown {
            stage.report_extra("frames", n_frames as f64);
            stage.report_extra("bad_frames", n_bad_frames as f64);
            stage.report_extra("detections", n_detections as f64);
            stage.report_extra("objects_confirmed", map.n_confirmed() as f64);
            stage.report_extra("objects_dropped", map.n_dropped() as f64);
        }
        Ok(())
    })
}
