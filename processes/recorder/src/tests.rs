//! The recorder's decisions and conversions, and a whole file written and read back.

use super::*;
use crate::foxglove as fg;
use serde_json::Value;
use std::collections::BTreeMap;
use vantage_geometry::{Pose2, Pose3};
use vantage_robot::Pinhole;
use vantage_vocab::{MissionPhase, ObjectFlags, Termination, ViewpointKind, ViewpointTriggers};

fn json<T: Serialize>(v: &T) -> Value {
    serde_json::to_value(v).expect("serialises")
}

fn unbase64(s: &str) -> Vec<u8> {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let digits: Vec<u32> = s
        .bytes()
        .filter(|b| *b != b'=')
        .map(|b| ALPHABET.iter().position(|a| *a == b).expect("base64 digit") as u32)
        .collect();
    let mut out = Vec::new();
    for chunk in digits.chunks(4) {
        let n = chunk.iter().enumerate().fold(0u32, |n, (i, d)| n | (d << (18 - 6 * i)));
        for i in 0..chunk.len().saturating_sub(1) {
            out.push((n >> (16 - 8 * i)) as u8);
        }
    }
    out
}

#[test]
fn a_rate_is_due_on_a_fixed_grid_of_stamps() {
    let mut every = Every::hz(2.0);
    let due: Vec<u64> = (0..30).map(|i| i * 100_000_000).filter(|t| every.due(*t)).collect();
    assert_eq!(due, [0, 500_000_000, 1_000_000_000, 1_500_000_000, 2_000_000_000, 2_500_000_000]);
    // A late message is due at once, and the next one on the grid, not a period later.
    let mut every = Every::hz(1.0);
    assert!(every.due(300_000_000));
    assert!(every.due(1_200_000_000));
    assert!(every.due(2_000_000_000));
    let mut never = Every::hz(0.0);
    assert!(!never.due(0) && !never.due(10_000_000_000));
}

#[test]
fn a_grid_is_written_only_when_its_version_changed_and_at_most_at_the_grid_rate() {
    let mut s = Schedule::new(&RecorderConfig { grid_every_s: 2.0, ..Default::default() });
    assert!(s.grid_due(1, 0));
    assert!(!s.grid_due(1, 5_000_000_000), "same version");
    assert!(!s.grid_due(2, 1_000_000_000), "too soon");
    assert!(s.grid_due(3, 2_000_000_000));
    assert!(s.grid_written(3) && !s.grid_written(2));
}

fn grid(version: u64, stamp_ns: u64) -> GridRecord {
    GridRecord { stamp_ns, version, resolution_m: 0.05, origin_m: [0.0, 0.0], width: 1, height: 1, cells: vec![0] }
}

#[test]
fn the_newest_unwritten_grid_waits_for_the_rate_and_the_shutdown_takes_it_anyway() {
    let mut s = Schedule::new(&RecorderConfig { grid_every_s: 2.0, ..Default::default() });
    assert!(s.wants_grid(1));
    s.offer_grid(grid(1, 0));
    assert!(!s.wants_grid(1), "already waiting");
    assert_eq!(s.take_grid(false).map(|g| g.version), Some(1));
    assert!(!s.wants_grid(1) && s.wants_grid(2), "written");
    s.offer_grid(grid(2, 500_000_000));
    assert_eq!(s.take_grid(false), None, "too soon");
    s.offer_grid(grid(3, 1_000_000_000));
    assert_eq!(s.take_grid(false), None, "still too soon: it waits");
    assert_eq!(s.take_grid(true).map(|g| g.version), Some(3), "the shutdown tick writes it");
    assert_eq!(s.take_grid(true), None);
}

#[test]
fn the_mission_record_carries_the_newest_sets_state_and_is_written_when_either_changes() {
    let mut s = Schedule::new(&RecorderConfig::default());
    assert_eq!(s.mission_to_write(), None, "no mission yet");
    let m = MissionRecord {
        stamp_ns: 0,
        phase: Some(MissionPhase::Integrated),
        done: false,
        completed: false,
        termination: Some(Termination::Running),
        n_replans: 1,
        n_reached: [0; 4],
        n_dropped: 0,
        sets_version: 0,
        triggers: None,
        complete: [false; 3],
    };
    s.sets_state(7, Some(ViewpointTriggers::GRID_UPDATE), [true, false, false]);
    s.offer_mission(m.clone());
    let written = s.mission_to_write().expect("first");
    assert_eq!((written.sets_version, written.complete), (7, [true, false, false]));
    assert_eq!(s.mission_to_write(), None, "nothing changed");
    s.sets_state(8, Some(ViewpointTriggers::GRID_UPDATE), [true, false, false]);
    assert_eq!(s.mission_to_write().map(|m| m.sets_version), Some(8), "the sets changed");
    s.offer_mission(MissionRecord { stamp_ns: 50, ..m });
    assert_eq!(s.mission_to_write(), None, "only the stamp differs");
}

#[test]
fn a_depth_frame_is_recorded_for_the_image_the_cloud_both_or_neither() {
    // Images once a second, cloud frames twice a second.
    let mut s = Schedule::new(&RecorderConfig { depth_image_hz: 1.0, cloud_frames_hz: 2.0, ..Default::default() });
    let camera = Pose3::sensor_on_robot(&Pose2::new(1.0, 2.0, 0.5), 0.1, 1.2, 0.3);
    assert_eq!(s.depth_record(0, || Some(camera)), Some((true, Some(camera))));
    assert_eq!(s.depth_record(100_000_000, || panic!("no cloud due: the camera is not asked")), None);
    // A cloud frame due but not placeable records nothing, and is still taken.
    assert_eq!(s.depth_record(500_000_000, || None), None);
    assert_eq!(s.depth_record(600_000_000, || Some(camera)), None);
    assert_eq!(s.depth_record(1_000_000_000, || None), Some((true, None)));
    assert_eq!(s.depth_record(1_500_000_000, || Some(camera)), Some((false, Some(camera))));
}

#[test]
fn compute_times_are_stamped_at_their_tick_and_sorted_in_stage_order() {
    let acks = vec![(9, 4, "slam".to_string(), 30), (9, 1, "sim".to_string(), 10), (8, 7, "planner".to_string(), 5)];
    let c = compute_records(10, 500_000_000, 50_000_000, acks);
    let order: Vec<(u64, u32, u64)> = c.iter().map(|c| (c.tick, c.stage_id, c.stamp_ns)).collect();
    assert_eq!(order, vec![(8, 7, 400_000_000), (9, 1, 450_000_000), (9, 4, 450_000_000)]);
}

/// Regression: a fast stage's acknowledgement of the current tick was written in this tick's
/// batch or the next one depending on whether it beat the recorder, so two lockstep
/// recordings ordered the compute series of one stamp differently.
#[test]
fn compute_times_of_the_current_tick_wait_for_the_next_one() {
    let mut s = Schedule::new(&RecorderConfig::default());
    let ack = |tick, id, name: &str| (tick, id, name.to_string(), 1);
    let first = s.computes_due(10, 500_000_000, 50_000_000, vec![ack(9, 4, "slam"), ack(10, 2, "rgbd")]);
    assert_eq!(first.iter().map(|c| (c.tick, c.stage_id)).collect::<Vec<_>>(), vec![(9, 4)]);
    let second = s.computes_due(11, 550_000_000, 50_000_000, vec![ack(10, 4, "slam")]);
    let order: Vec<(u64, u32, u64)> = second.iter().map(|c| (c.tick, c.stage_id, c.stamp_ns)).collect();
    assert_eq!(order, vec![(10, 2, 500_000_000), (10, 4, 500_000_000)]);
}

#[test]
fn viewpoints_and_mission_are_written_on_change_and_mounts_once() {
    let mut s = Schedule::new(&RecorderConfig::default());
    assert!(s.viewpoints_due(4));
    assert!(!s.viewpoints_due(4));
    assert!(s.viewpoints_due(5));
    let m = MissionRecord {
        stamp_ns: 0,
        phase: Some(MissionPhase::Integrated),
        done: false,
        completed: false,
        termination: Some(Termination::Running),
        n_replans: 1,
        n_reached: [0; 4],
        n_dropped: 0,
        sets_version: 4,
        triggers: Some(ViewpointTriggers::GRID_UPDATE),
        complete: [false; 3],
    };
    assert!(s.mission_due(&m));
    assert!(!s.mission_due(&MissionRecord { stamp_ns: 50_000_000, ..m.clone() }), "only the stamp differs");
    assert!(s.mission_due(&MissionRecord { n_replans: 2, ..m.clone() }));
    assert!(s.mount_due(LASER_FRAME) && !s.mount_due(LASER_FRAME) && s.mount_due(CAMERA_FRAME));
    let tour = TourRecord { stamp_ns: 0, stops: vec![vp(2, ViewpointKind::Coverage, 1.0)], target: None };
    assert!(s.tour_due(&tour));
    assert!(!s.tour_due(&TourRecord { stamp_ns: 50_000_000, ..tour.clone() }), "republished unchanged");
    assert!(s.tour_due(&TourRecord { target: Some(vp(3, ViewpointKind::Exploration, 0.0)), ..tour }));
    let objects = ObjectsRecord { stamp_ns: 0, objects: vec![] };
    assert!(s.objects_due(&objects) && !s.objects_due(&ObjectsRecord { stamp_ns: 9, ..objects }));
}

#[test]
fn grid_message_is_cropped_to_the_known_cells_and_keeps_the_map_position() {
    // 4 x 3 cells of 0.5 m at (-1, -2); known cells only at (1, 1) and (2, 2).
    let mut cells = vec![-1i8; 12];
    cells[4 + 1] = 0;
    cells[2 * 4 + 2] = 100;
    let g =
        GridRecord { stamp_ns: 7, version: 1, resolution_m: 0.5, origin_m: [-1.0, -2.0], width: 4, height: 3, cells };
    let m = grid_message(&g);
    assert_eq!((m.column_count, m.row_stride, m.cell_stride), (2, 2, 1));
    assert_eq!((m.pose.position.x, m.pose.position.y), (-0.5, -1.5));
    assert_eq!(unbase64(&m.data), [0, 0xff, 0xff, 100], "rows from the origin, -1 as 0xff");
    assert_eq!(m.fields[0].numeric_type, fg::numeric_type::INT8);
    let unknown = GridRecord { cells: vec![-1; 12], ..g };
    assert_eq!(grid_message(&unknown).column_count, 4, "an unknown grid stays whole");
}

#[test]
fn scan_message_spans_the_beams_in_millimetres_and_zeroes_missing_returns() {
    let s = ScanRecord {
        stamp_ns: 1_000_000_000,
        angle_min_rad: -1.0,
        angle_increment_rad: 0.5,
        range_max_m: 10.0,
        ranges_m: vec![1.23456, f32::INFINITY, 12.0, 2.0],
    };
    let m = scan_message(&s);
    assert!((m.end_angle - 0.5).abs() < 1e-9, "{}", m.end_angle);
    assert_eq!(m.ranges, [1.235, 0.0, 0.0, 2.0]);
    assert_eq!(m.frame_id, LASER_FRAME);
    // JSON can carry every value (no infinity).
    assert!(serde_json::to_string(&m).expect("serialises").contains("1.235"));
}

fn pinhole(width: usize, height: usize) -> Pinhole {
    Pinhole::from_fov(width, height, 1.0, 0.8, [0.1, 4.0])
}

#[test]
fn depth_image_is_decimated_to_16_bit_millimetres() {
    let d = DepthRecord {
        stamp_ns: 0,
        pinhole: pinhole(4, 2),
        depth_m: vec![1.0, 9.0, 2.5, 0.0, 3.0, 3.0, 3.0, 3.0],
        image: true,
        cloud_camera: None,
    };
    let m = depth_image_message(&d, 2);
    assert_eq!((m.width, m.height, m.step, m.encoding.as_str()), (2, 1, 4, "16UC1"));
    assert_eq!(unbase64(&m.data), [0xe8, 0x03, 0xc4, 0x09], "1000 mm and 2500 mm, little-endian");
    let out_of_range = DepthRecord { depth_m: vec![9.0; 8], ..d };
    assert_eq!(unbase64(&depth_image_message(&out_of_range, 1).data), [0; 16]);
}

#[test]
fn cloud_message_packs_three_floats_per_point() {
    let m = cloud_message(5, &[[1.0, 2.0, 3.0], [-1.0, 0.5, 0.25]]);
    let bytes = unbase64(&m.data);
    assert_eq!(bytes.len(), 24);
    assert_eq!(m.point_stride, 12);
    assert_eq!(f32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]), -1.0);
    assert_eq!(
        m.fields.iter().map(|f| (f.name.as_str(), f.offset)).collect::<Vec<_>>(),
        [("x", 0), ("y", 4), ("z", 8)]
    );
}

#[test]
fn poses_and_their_frames_name_the_frame_tree() {
    let p = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
    let t = pose_transform(PoseKind::Estimate, 3, &p);
    assert_eq!((t.parent_frame_id.as_str(), t.child_frame_id.as_str()), ("map", "base_link"));
    assert_eq!((t.translation.x, t.translation.y), (1.0, 2.0));
    assert!((t.rotation.z - 0.5f64.sqrt()).abs() < 1e-12);
    assert_eq!(pose_message(PoseKind::Odometry, 3, &p).frame_id, ODOM_FRAME);
    assert_eq!(pose_transform(PoseKind::GroundTruth, 3, &p).child_frame_id, "base_link_truth");
}

#[test]
fn the_camera_frame_is_optical_and_looks_along_the_robot_heading() {
    let t = mount_transform(CAMERA_FRAME, 0, &Mount { forward_m: 0.1, height_m: 1.0, tilt_down_rad: 0.0 });
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        t.rotation.w,
        t.rotation.x,
        t.rotation.y,
        t.rotation.z,
    ));
    let forward = q * nalgebra::Vector3::z();
    let right = q * nalgebra::Vector3::x();
    assert!((forward - nalgebra::Vector3::x()).norm() < 1e-9, "optical z is the robot's x: {forward}");
    assert!((right + nalgebra::Vector3::y()).norm() < 1e-9, "optical x is the robot's -y: {right}");
    assert_eq!((t.translation.x, t.translation.z), (0.1, 1.0));
}

fn vp(id: u32, kind: ViewpointKind, x: f64) -> ViewpointMark {
    ViewpointMark { id, kind: Some(kind), position_m: [x, 0.0], headings_rad: vec![0.0] }
}

#[test]
fn viewpoints_are_one_entity_per_kind_in_the_kinds_colour() {
    let v = ViewpointsRecord {
        stamp_ns: 0,
        version: 3,
        viewpoints: vec![
            vp(1, ViewpointKind::Exploration, 0.0),
            vp(2, ViewpointKind::Coverage, 1.0),
            vp(3, ViewpointKind::Coverage, 2.0),
        ],
    };
    let m = viewpoints_message(&v);
    assert_eq!(m.deletions[0].deletion_type, fg::deletion_type::ALL, "earlier sets are removed");
    let ids: Vec<&str> = m.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["viewpoints/coverage", "viewpoints/exploration"]);
    assert_eq!(m.entities[0].spheres.len(), 2);
    assert_eq!(m.entities[0].spheres[0].color, fg::Color::rgb(colours::COVERAGE));
    assert_eq!(m.entities[1].spheres[0].color, fg::Color::rgb(colours::EXPLORATION));
    assert_eq!(m.entities[0].lines[0].points.len(), 4, "a line per heading");
}

#[test]
fn tour_runs_from_the_target_through_the_stops() {
    let t = TourRecord {
        stamp_ns: 0,
        stops: vec![vp(2, ViewpointKind::Coverage, 1.0), vp(3, ViewpointKind::Verification, 2.0)],
        target: Some(vp(1, ViewpointKind::Exploration, 0.0)),
    };
    let m = tour_message(&t);
    let e = &m.entities[0];
    assert_eq!(e.lines[0].points.iter().map(|p| p.x).collect::<Vec<_>>(), [0.0, 1.0, 2.0]);
    assert_eq!(e.spheres.last().map(|s| s.color.g), Some(fg::Color::rgb(colours::TARGET).g));
    assert_eq!(e.spheres[1].color, fg::Color::rgb(colours::VERIFICATION));
}

#[test]
fn objects_carry_class_confidence_and_verified_flag() {
    let o = ObjectsRecord {
        stamp_ns: 0,
        objects: vec![
            ObjectMark {
                id: 7,
                class_name: "chair".into(),
                position_m: [1.0, 2.0, 0.4],
                confidence: 0.834,
                flags: Some(ObjectFlags::LOW_CONFIDENCE | ObjectFlags::VERIFIED),
            },
            ObjectMark {
                id: 8,
                class_name: "tv".into(),
                position_m: [0.0, 0.0, 1.0],
                confidence: 0.3,
                flags: Some(ObjectFlags::LOW_CONFIDENCE),
            },
        ],
    };
    let m = objects_message(&o);
    assert_eq!(m.entities[0].id, "object/7");
    assert_eq!(m.entities[0].texts[0].text, "chair 0.83 verified");
    assert_eq!(m.entities[0].cubes[0].color, fg::Color::rgb(colours::OBJECT_VERIFIED));
    assert_eq!(m.entities[1].texts[0].text, "tv 0.30 low confidence");
    assert_eq!(m.entities[1].cubes[0].color, fg::Color::rgb(colours::OBJECT_UNVERIFIED));
    let meta = json(&m.entities[0].metadata);
    assert_eq!(meta[2], serde_json::json!({ "key": "verified", "value": "true" }));
}

#[test]
fn mission_and_compute_messages_name_their_codes_and_units() {
    let m = MissionRecord {
        stamp_ns: 2_500_000_000,
        phase: Some(MissionPhase::Covering),
        done: false,
        completed: false,
        termination: Some(Termination::Running),
        n_replans: 3,
        n_reached: [1, 2, 0, 0],
        n_dropped: 0,
        sets_version: 9,
        triggers: Some(ViewpointTriggers::GRID_UPDATE | ViewpointTriggers::NEW_AREA),
        complete: [true, false, false],
    };
    let j = mission_message(&m);
    assert_eq!(j["phase"], "covering");
    assert_eq!(j["triggers"], serde_json::json!(["grid_update", "new_area"]));
    assert_eq!(j["n_reached"]["coverage"], 2);
    assert_eq!(j["timestamp"], serde_json::json!({ "sec": 2, "nsec": 500_000_000 }));
    let c = compute_message(&ComputeRecord {
        stamp_ns: 0,
        tick: 4,
        stage_id: 2,
        stage: "slam".into(),
        compute_ns: 1_500_000,
    });
    assert_eq!(c["compute_ms"], 1.5);
    assert_eq!(compute_topic("slam"), "/stages/slam/compute");
}

#[test]
fn config_rejects_rates_that_cannot_work_and_unknown_keys() {
    RecorderConfig::default().validate().expect("the defaults are valid");
    for bad in [
        RecorderConfig { scan_hz: -1.0, ..Default::default() },
        RecorderConfig { voxel_size_m: 0.0, ..Default::default() },
        RecorderConfig { queue_capacity: 0, ..Default::default() },
        // Found by review while fuzzing the `--set` values: the queue's slots are allocated up
        // front, so `--set recorder.queue_capacity=1000000000000` passed the launcher's checks
        // and then asked for terabytes.
        RecorderConfig { queue_capacity: MAX_QUEUE_CAPACITY + 1, ..Default::default() },
        RecorderConfig { grid_every_s: f64::NAN, ..Default::default() },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
    assert!(toml::from_str::<RecorderConfig>("scan_hz = 1.0\nnope = 2").is_err());
}

/// A few records of each kind, as a short run would produce them.
fn sample_records() -> Vec<Record> {
    let mut records = vec![
        Record::SensorMount {
            frame: LASER_FRAME,
            stamp_ns: 0,
            mount: Mount { forward_m: 0.0, height_m: 0.3, tilt_down_rad: 0.0 },
        },
        Record::SensorMount {
            frame: CAMERA_FRAME,
            stamp_ns: 0,
            mount: Mount { forward_m: 0.1, height_m: 1.0, tilt_down_rad: 0.2 },
        },
    ];
    for i in 0..40u64 {
        let stamp_ns = i * 50_000_000;
        let pose = Pose2::new(i as f64 * 0.01, 0.0, 0.0);
        for kind in PoseKind::ALL {
            records.push(Record::Pose { kind, stamp_ns, pose });
        }
        records.push(Record::Depth(DepthRecord {
            stamp_ns,
            pinhole: pinhole(8, 6),
            depth_m: vec![2.0; 48],
            image: i % 20 == 0,
            cloud_camera: Some(Pose3::sensor_on_robot(&pose, 0.1, 1.0, 0.2)),
        }));
        records.push(Record::Compute(vec![ComputeRecord {
            stamp_ns,
            tick: i,
            stage_id: 2,
            stage: "slam".into(),
            compute_ns: 1000 * i,
        }]));
    }
    records.extend([
        Record::Grid(GridRecord {
            stamp_ns: 0,
            version: 1,
            resolution_m: 0.05,
            origin_m: [0.0; 2],
            width: 2,
            height: 2,
            cells: vec![0, 100, -1, 0],
        }),
        Record::Scan(ScanRecord {
            stamp_ns: 0,
            angle_min_rad: 0.0,
            angle_increment_rad: 0.1,
            range_max_m: 8.0,
            ranges_m: vec![1.0; 10],
        }),
        Record::Path { stamp_ns: 0, points_m: vec![[0.0, 0.0], [1.0, 1.0]] },
        Record::Viewpoints(ViewpointsRecord {
            stamp_ns: 0,
            version: 1,
            viewpoints: vec![vp(1, ViewpointKind::Coverage, 1.0)],
        }),
        Record::Tour(TourRecord { stamp_ns: 0, stops: vec![], target: Some(vp(1, ViewpointKind::Coverage, 1.0)) }),
        Record::Objects(ObjectsRecord { stamp_ns: 0, objects: vec![] }),
        Record::Mission(MissionRecord {
            stamp_ns: 0,
            phase: None,
            done: false,
            completed: false,
            termination: None,
            n_replans: 0,
            n_reached: [0; 4],
            n_dropped: 0,
            sets_version: 0,
            triggers: None,
            complete: [false; 3],
        }),
    ]);
    records
}

#[test]
fn a_written_file_reads_back_with_every_channel_its_schema_and_the_stamps_as_times() {
    let config = RecorderConfig { cloud_every_s: 1.0, ..Default::default() };
    let mut bytes = std::io::Cursor::new(Vec::new());
    let summary = write_records(&mut bytes, &config, None, sample_records()).expect("writes");
    let bytes = bytes.into_inner();
    let mut per_topic: BTreeMap<String, (String, usize)> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a message");
        assert_eq!(m.log_time, m.publish_time);
        let schema = m.channel.schema.as_ref().expect("a schema");
        assert_eq!((schema.encoding.as_str(), m.channel.message_encoding.as_str()), ("jsonschema", "json"));
        let _: Value = serde_json::from_slice(&m.data).expect("JSON");
        per_topic.entry(m.channel.topic.clone()).or_insert((schema.name.clone(), 0)).1 += 1;
    }
    for (topic, schema) in CHANNELS {
        let entry = per_topic.get(*topic).unwrap_or_else(|| panic!("no messages on {topic}"));
        assert_eq!(entry.0, *schema, "{topic}");
    }
    // 40 frames over 1.95 s with a cloud every second, plus the last one.
    assert_eq!(per_topic["/map/points"].1, 3);
    assert_eq!(per_topic["/rgbd/depth"].1, 2);
    assert_eq!(per_topic["/stages/slam/compute"], (COMPUTE_SCHEMA.to_string(), 40));
    // 3 x 40 pose transforms, 2 mounts and the odometry frame.
    assert_eq!(per_topic["/tf"].1, 123);
    assert_eq!(summary.messages as usize, per_topic.values().map(|(_, n)| n).sum::<usize>());
    assert!(summary.voxels > 0);
    // The same records give the same bytes.
    let mut again = std::io::Cursor::new(Vec::new());
    write_records(&mut again, &config, None, sample_records()).expect("writes");
    assert!(again.into_inner() == bytes, "the file depends only on its records");
}

#[test]
fn the_recorder_thread_finishes_the_file_under_its_final_name_only() {
    let dir = std::env::temp_dir().join(format!("vantage-recorder-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(FILE_NAME);
    let mut rec =
        McapRecorder::start(&path, &RecorderConfig { queue_capacity: 2, ..Default::default() }, None).expect("starts");
    for r in sample_records() {
        rec.send(r).expect("queued");
    }
    assert!(!path.exists(), "nothing under the final name before the end");
    let summary = rec.finish().expect("finishes");
    let bytes = std::fs::read(&path).expect("the file");
    assert_eq!(mcap::MessageStream::new(&bytes).expect("MCAP").count() as u64, summary.messages);
    let names: Vec<String> = std::fs::read_dir(&dir)
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, [FILE_NAME], "no temporary file left");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn compute_times_are_none_when_turned_off_and_objects_are_labelled_by_class() {
    let mut s = Schedule::new(&RecorderConfig { compute_times: false, ..RecorderConfig::default() });
    assert!(s.computes_due(10, 500_000_000, 50_000_000, vec![(9, 4, "slam".to_string(), 1)]).is_empty());
    let chair = vantage_world::coco::class_id("chair").expect("a COCO class");
    assert_eq!(ObjectMark::class_label(chair), "chair");
    assert_eq!(ObjectMark::class_label(200), "class 200");
}
