//! Tests over rendered frames (vantage-rgbd and vantage-world are dev-dependencies: the tests know
//! the ground truth, the library does not) and over hand-built frames and detections.

use super::*;
use vantage_geometry::{Pose2, Pose3};
use vantage_rgbd::{DepthNoise, Frame, Rgbd, RgbdConfig};
use vantage_robot::Pinhole;
use vantage_world::{DEFAULT_WALL_HEIGHT_M, Environment, Furniture, FurnitureKind, Object, Wall, World, coco};

/// The class of each instance id of an environment, as the rgbd process publishes it.
fn instance_classes(env: &Environment) -> Vec<u16> {
    std::iter::once(NO_CLASS).chain(env.objects.iter().map(|o| o.class_id)).collect()
}

fn view<'a>(frame: &'a Frame, classes: &'a [u16], pose: Pose3) -> FrameView<'a> {
    FrameView {
        camera: Camera { pinhole: frame.pinhole(), pose },
        depth_m: &frame.depth_m,
        instance: &frame.instance,
        instance_class: classes,
    }
}

fn class(name: &str) -> u16 {
    coco::class_id(name).unwrap()
}

/// A room with a wall 6 m ahead, a chair on the floor and a laptop on a table.
fn room() -> Environment {
    Environment {
        name: "test".into(),
        width_m: 20.0,
        height_m: 20.0,
        robot_start: Pose2::IDENTITY,
        walls: vec![Wall {
            points: vec![[6.0, -10.0], [6.0, 10.0]],
            thickness_m: 0.2,
            height_m: DEFAULT_WALL_HEIGHT_M,
        }],
        furniture: vec![Furniture {
            kind: FurnitureKind::Table,
            center: [3.0, -0.9],
            size: [0.8, 0.8],
            height_m: 0.75,
            yaw_rad: 0.0,
        }],
        objects: vec![
            Object {
                class_id: class("chair"),
                center: [3.0, 0.6],
                size: [0.5, 0.5, 0.9],
                yaw_rad: 0.3,
                on: None,
                base_z_m: 0.0,
            },
            Object {
                class_id: class("laptop"),
                center: [3.0, -0.9],
                size: [0.35, 0.25, 0.25],
                yaw_rad: 1.2,
                on: Some(0),
                base_z_m: 0.75,
            },
        ],
        route: vec![],
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A detector without false positives or wrong classes, for geometry tests.
fn quiet_config() -> DetectorConfig {
    DetectorConfig { false_positive_rate: 0.0, wrong_class_rate: 0.0, ..DetectorConfig::default() }
}

#[test]
fn camera_projection_agrees_with_the_rgbd_frame_conventions() {
    let env = room();
    let world = World::build(&env);
    let robot = Pose2::new(0.3, -0.2, 0.15);
    let frame = Rgbd::new(&RgbdConfig::default()).render(&world, &robot);
    let classes = instance_classes(&env);
    let v = view(&frame, &classes, frame.camera_pose);
    for (u, row) in [(10, 100), (80, 60), (150, 20), (33, 77)] {
        let p = frame.point_at(u, row).unwrap();
        let q = v.camera.back_project(u as f64, row as f64, f64::from(frame.depth_at(u, row)));
        assert!(distance(p, q) < 1e-9, "{p:?} {q:?}");
        let a = frame.project_point(p).unwrap();
        let b = v.camera.project(p).unwrap();
        assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9 && (a[2] - b[2]).abs() < 1e-9);
        assert!((b[0] - u as f64).abs() < 1e-6 && (b[1] - row as f64).abs() < 1e-6);
    }
}

#[test]
fn a_known_object_at_a_known_pose_gets_its_class_and_a_small_localisation_error() {
    let env = room();
    let world = World::build(&env);
    let classes = instance_classes(&env);
    let mut rgbd = Rgbd::new(&RgbdConfig::default());
    let mut detector = Detector::new(&quiet_config()).unwrap();
    for robot in [Pose2::new(0.0, 0.0, 0.0), Pose2::new(0.8, 0.2, -0.1), Pose2::new(1.5, -0.4, 0.1)] {
        let frame = rgbd.render(&world, &robot);
        let detections = detector.detect(&view(&frame, &classes, frame.camera_pose)).unwrap();
        assert_eq!(detections.len(), 2, "{robot:?}: {detections:?}");
        for d in &detections {
            let truth = &env.objects[usize::from(d.instance) - 1];
            assert_eq!(d.class_id, truth.class_id);
            let error = distance(d.position_m, truth.center_3d());
            assert!(error < 0.15, "{robot:?} {}: error {error:.3} m", coco::class_name(d.class_id).unwrap());
            // Inside 4 m and in full view: the verification guarantee.
            assert!(d.distance_m < 4.0 && d.confidence >= 0.5, "{d:?}");
            assert!(d.bbox.width() > 3 && d.bbox.height() > 3 && d.n_pixels >= 30);
        }
    }
}

#[test]
fn the_estimated_pose_moves_the_detection_with_it() {
    let env = room();
    let world = World::build(&env);
    let classes = instance_classes(&env);
    let robot = Pose2::new(0.5, 0.0, 0.0);
    let frame = Rgbd::new(&RgbdConfig::default()).render(&world, &robot);
    let config = RgbdConfig::default();
    // The robot believes it is 0.3 m farther north than it is.
    let believed = config.camera_pose(&Pose2::new(0.5, 0.3, 0.0));
    let mut a = Detector::new(&quiet_config()).unwrap();
    let mut b = Detector::new(&quiet_config()).unwrap();
    let true_view = a.detect(&view(&frame, &classes, frame.camera_pose)).unwrap();
    let shifted = b.detect(&view(&frame, &classes, believed)).unwrap();
    for (t, s) in true_view.iter().zip(&shifted) {
        assert!((s.position_m[1] - t.position_m[1] - 0.3).abs() < 1e-9);
        assert!((s.position_m[0] - t.position_m[0]).abs() < 1e-9);
    }
}

/// A hand-built 40 x 30 frame: a flat background at 3 m and rectangles of instance ids at 2 m.
struct Synthetic {
    depth: Vec<f32>,
    instance: Vec<u16>,
    classes: Vec<u16>,
}

impl Synthetic {
    const W: usize = 40;
    const H: usize = 30;

    fn new() -> Synthetic {
        Synthetic {
            depth: vec![3.0; Self::W * Self::H],
            instance: vec![0; Self::W * Self::H],
            classes: vec![NO_CLASS, class("chair"), class("vase"), NO_CLASS, class("cup")],
        }
    }

    fn fill(&mut self, id: u16, u0: usize, v0: usize, u1: usize, v1: usize) {
        for v in v0..=v1 {
            for u in u0..=u1 {
                self.instance[v * Self::W + u] = id;
                self.depth[v * Self::W + u] = 2.0;
            }
        }
    }

    fn view(&self) -> FrameView<'_> {
        FrameView {
            camera: Camera {
                pinhole: Pinhole {
                    width: Self::W,
                    height: Self::H,
                    fx: 36.0,
                    fy: 36.0,
                    cx: 19.5,
                    cy: 14.5,
                    range_min_m: 0.5,
                    range_max_m: 4.5,
                },
                pose: Pose3::sensor_on_robot(&Pose2::IDENTITY, 0.0, 1.2, 0.0),
            },
            depth_m: &self.depth,
            instance: &self.instance,
            instance_class: &self.classes,
        }
    }
}

#[test]
fn instances_get_their_box_and_pixel_count_and_small_or_classless_ones_are_skipped() {
    let mut s = Synthetic::new();
    s.fill(1, 10, 5, 19, 14); // 100 pixels, a chair
    s.fill(2, 25, 20, 27, 22); // 9 pixels: below min_pixels
    s.fill(3, 30, 2, 37, 9); // 64 pixels, no class
    s.fill(4, 0, 18, 7, 25); // 64 pixels, a cup touching the left border
    let mut detector = Detector::new(&quiet_config()).unwrap();
    let detections = detector.detect(&s.view()).unwrap();
    let ids: Vec<u16> = detections.iter().map(|d| d.instance).collect();
    assert_eq!(ids, [1, 4]);
    let chair = &detections[0];
    assert_eq!(chair.bbox, BoundingBox { u0: 10, v0: 5, u1: 19, v1: 14 });
    assert_eq!((chair.n_pixels, chair.class_id, chair.truncated), (100, class("chair"), false));
    assert!((chair.depth_m - 2.0).abs() < 1e-6);
    // Box centre (14.5, 9.5): 5 px left of and 5 px above the principal point, at 2 m, plus half
    // the chair's depth along the horizontal viewing direction.
    let surface: [f64; 3] = [2.0, 5.0 / 36.0 * 2.0, 1.2 + 5.0 / 36.0 * 2.0];
    let dir = [surface[0], surface[1]];
    let n = dir[0].hypot(dir[1]);
    let expected = [surface[0] + 0.25 * dir[0] / n, surface[1] + 0.25 * dir[1] / n, surface[2]];
    assert!(distance(chair.position_m, expected) < 1e-6, "{:?} {expected:?}", chair.position_m);
    let cup = &detections[1];
    assert!(cup.truncated);
    assert!(cup.visible_fraction <= detector.config().truncation_factor + 1e-12);
}

#[test]
fn wrong_classes_appear_only_beyond_the_verification_distance_and_never_verify() {
    // A chair at 2 m (inside its 4 m) and a cup at 2 m (beyond its 1.5 m).
    let mut s = Synthetic::new();
    s.fill(1, 10, 5, 19, 14);
    s.fill(4, 25, 18, 28, 21);
    let config = DetectorConfig { wrong_class_rate: 1.0, false_positive_rate: 0.0, ..DetectorConfig::default() };
    let mut detector = Detector::new(&config).unwrap();
    let mut n_wrong = 0;
    for _ in 0..500 {
        for d in detector.detect(&s.view()).unwrap() {
            let true_class = s.classes[usize::from(d.instance)];
            if d.class_id != true_class {
                n_wrong += 1;
                assert_eq!(d.instance, 4, "{d:?}");
                assert!(f64::from(d.confidence) <= config.false_positive_max_confidence + 1e-6, "{d:?}");
            }
        }
    }
    assert!(n_wrong > 20, "{n_wrong}");
}

#[test]
fn the_centre_depth_ignores_a_hole_in_the_instance() {
    // A ring: the box centre belongs to the background, so the instance's own pixels decide.
    let mut s = Synthetic::new();
    s.fill(1, 10, 5, 29, 24);
    for v in 10..=19 {
        for u in 15..=24 {
            s.instance[v * Synthetic::W + u] = 0;
            s.depth[v * Synthetic::W + u] = 3.0;
        }
    }
    let mut detector = Detector::new(&quiet_config()).unwrap();
    let d = detector.detect(&s.view()).unwrap();
    assert_eq!(d.len(), 1);
    assert!((d[0].depth_m - 2.0).abs() < 1e-6, "{}", d[0].depth_m);
}

#[test]
fn a_frame_with_wrong_buffer_sizes_is_an_error() {
    let s = Synthetic::new();
    let mut v = s.view();
    v.depth_m = &s.depth[..10];
    let mut detector = Detector::new(&DetectorConfig::default()).unwrap();
    assert!(matches!(detector.detect(&v), Err(FrameError::PixelCount { expected: 1200, depth: 10, .. })));
    let mut v = s.view();
    v.camera.pinhole.fx = 0.0;
    assert!(matches!(detector.detect(&v), Err(FrameError::Intrinsics { .. })));
}

fn detection(class_id: u16, position_m: [f64; 3], confidence: f32, distance_m: f64) -> Detection {
    Detection {
        class_id,
        confidence,
        bbox: BoundingBox { u0: 0, v0: 0, u1: 9, v1: 9 },
        n_pixels: 100,
        depth_m: distance_m,
        distance_m,
        position_m,
        visible_fraction: 1.0,
        truncated: false,
        position_tolerance_m: 0.0,
        camera_m: [position_m[0] - distance_m, position_m[1]],
        instance: 1,
    }
}

#[test]
fn repeated_observations_fuse_into_one_object_with_an_averaged_position() {
    let mut map = SemanticMap::new(&DetectorConfig::default());
    let chair = class("chair");
    // Seen once below th_o: a tentative candidate, not yet in the map.
    let s = map.update(&[detection(chair, [2.0, 1.0, 0.4], 0.3, 2.0)], 1_000);
    assert_eq!(s, UpdateSummary::default());
    assert_eq!(map.objects()[0].status, ObjectStatus::Tentative);
    // Seen twice: in the map, as a low-confidence object that needs verification.
    let s = map.update(&[detection(chair, [2.2, 1.1, 0.5], 0.4, 2.0)], 2_000);
    assert_eq!((s.new_objects.as_slice(), s.new_low_confidence.as_slice()), (&[0][..], &[0][..]));
    assert!(s.newly_verified.is_empty());
    let s = map.update(&[detection(chair, [2.1, 0.9, 0.45], 0.7, 2.0)], 3_000);
    assert_eq!(s.newly_verified, [0]);
    let s = map.update(&[detection(chair, [2.1, 1.0, 0.45], 0.9, 2.0)], 4_000);
    assert!(s.newly_verified.is_empty());

    assert_eq!(map.objects().len(), 1);
    let o = map.objects()[0];
    assert_eq!(o.n_observations, 4);
    // Equal distances: the plain mean.
    assert!(distance(o.position_m, [2.1, 1.0, 0.45]) < 1e-12, "{:?}", o.position_m);
    assert_eq!((o.first_confidence, o.best_confidence), (0.3, 0.9));
    assert!(o.low_confidence && o.verified && o.in_map());
    assert_eq!((o.first_seen_ns, o.verified_ns), (1_000, Some(3_000)));
}

#[test]
fn with_verification_off_a_confident_observation_fuses_but_does_not_verify() {
    let mut map = SemanticMap::new(&DetectorConfig::default());
    let chair = class("chair");
    map.set_verifying(false);
    map.update(&[detection(chair, [2.0, 1.0, 0.4], 0.3, 2.0)], 1_000);
    let s = map.update(&[detection(chair, [2.0, 1.0, 0.4], 0.9, 2.0)], 2_000);
    assert_eq!((s.new_low_confidence.as_slice(), s.newly_verified.len()), (&[0][..], 0));
    let o = map.objects()[0];
    assert!(o.in_map() && o.low_confidence && !o.verified);
    assert_eq!(o.n_observations, 2);
    // A first sighting at or above th_o is a detection, not a second look: verified at once.
    let table = class("dining table");
    map.update(&[detection(table, [5.0, 1.0, 0.4], 0.8, 2.0)], 2_500);
    assert!(map.objects()[1].verified);
    map.set_verifying(true);
    let s = map.update(&[detection(chair, [2.0, 1.0, 0.4], 0.6, 2.0)], 3_000);
    assert_eq!(s.newly_verified, [0]);
    assert_eq!(map.objects()[0].verified_ns, Some(3_000));
}

#[test]
fn a_sequential_missions_mapping_phases_do_not_verify_and_every_other_phase_does() {
    use vantage_vocab::MissionPhase;
    let chair = class("chair");
    let verifies = |config: &DetectorConfig, phase: Option<MissionPhase>| {
        let mut map = SemanticMap::new(config);
        map.set_phase(phase);
        map.update(&[detection(chair, [2.0, 1.0, 0.4], 0.3, 2.0)], 1_000);
        map.update(&[detection(chair, [2.0, 1.0, 0.4], 0.9, 2.0)], 2_000);
        map.objects()[0].verified
    };
    let config = DetectorConfig::default();
    for phase in MissionPhase::ALL {
        let mapping = matches!(phase, MissionPhase::Exploring | MissionPhase::Covering);
        assert_eq!(verifies(&config, Some(*phase)), !mapping, "{phase}");
    }
    assert!(verifies(&config, None), "without a planner");
    let always = DetectorConfig { verify_while_mapping: true, ..DetectorConfig::default() };
    assert!(verifies(&always, Some(MissionPhase::Exploring)));
}

#[test]
fn the_seen_from_bearing_points_from_the_object_to_the_camera() {
    let mut map = SemanticMap::new(&DetectorConfig::default());
    let mut d = detection(class("chair"), [2.0, 1.0, 0.4], 0.6, 2.0);
    d.camera_m = [2.0, 3.0];
    map.update(&[d], 1_000);
    let bearing = map.objects()[0].seen_from_rad();
    assert!((bearing - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{bearing}");
}

#[test]
fn nearer_observations_weigh_more() {
    let mut map = SemanticMap::new(&DetectorConfig::default());
    let chair = class("chair");
    map.update(&[detection(chair, [2.0, 0.0, 0.0], 0.8, 4.0)], 1);
    map.update(&[detection(chair, [2.3, 0.0, 0.0], 0.8, 1.0)], 2);
    // Weights 1/16 and 1: 2.0 + 0.3 * 16 / 17.
    assert!((map.objects()[0].position_m[0] - (2.0 + 0.3 * 16.0 / 17.0)).abs() < 1e-12);
}

#[test]
fn different_classes_distant_detections_and_boxes_of_one_frame_stay_apart() {
    let mut map = SemanticMap::new(&DetectorConfig::default());
    let (chair, vase) = (class("chair"), class("vase"));
    map.update(&[detection(chair, [0.0, 0.0, 0.4], 0.8, 2.0)], 1);
    let s = map.update(
        &[
            detection(vase, [0.1, 0.0, 0.4], 0.8, 2.0),
            detection(chair, [0.8, 0.0, 0.4], 0.8, 2.0),
            detection(chair, [0.1, 0.0, 0.4], 0.8, 2.0),
            detection(chair, [0.2, 0.1, 0.4], 0.8, 2.0),
        ],
        2,
    );
    // The vase, the far chair and one of the two near chairs are new; the nearest joins object 0.
    assert_eq!(s.new_objects.len(), 3);
    assert_eq!(map.objects()[0].n_observations, 2);
    assert!((map.objects()[0].position_m[0] - 0.05).abs() < 1e-12);
}

#[test]
fn the_map_is_capped_at_the_message_capacity() {
    let mut map = SemanticMap::new(&DetectorConfig::default());
    let detections: Vec<Detection> =
        (0..MAX_OBJECTS + 10).map(|i| detection(0, [i as f64, 0.0, 0.0], 0.8, 2.0)).collect();
    let s = map.update(&detections, 1);
    assert_eq!(
        (s.new_objects.len(), s.n_dropped, map.n_confirmed(), map.n_dropped()),
        (MAX_OBJECTS, 10, MAX_OBJECTS, 10)
    );
    assert_eq!(map.confirmed().count(), MAX_OBJECTS);
}

#[test]
fn a_false_positive_seen_once_is_never_verified_and_is_rejected_when_looked_at_again() {
    // A room without objects: every detection is a false positive.
    let env = Environment { objects: vec![], furniture: vec![], ..room() };
    let world = World::build(&env);
    let classes = instance_classes(&env);
    let config = DetectorConfig { false_positive_rate: 1.0, ..DetectorConfig::default() };
    let mut detector = Detector::new(&config).unwrap();
    let mut rgbd = Rgbd::new(&RgbdConfig { noise: DepthNoise::NONE, ..RgbdConfig::default() });
    let robot = Pose2::new(3.5, 0.0, 0.0);
    let frame = rgbd.render(&world, &robot);
    let v = view(&frame, &classes, frame.camera_pose);

    let mut fp_count = 0;
    for k in 0..200u64 {
        let mut map = SemanticMap::new(&config);
        let detections = detector.detect(&v).unwrap();
        assert!(detections.iter().all(|d| d.instance == 0 && d.confidence < 0.5), "{detections:?}");
        let s = map.update(&detections, k);
        fp_count += detections.len();
        assert_eq!(s, UpdateSummary::default());
        assert!(map.objects().iter().all(|o| o.low_confidence && !o.verified && o.status == ObjectStatus::Tentative));
        // Looked at again from the same place with nothing detected: rejected after three misses
        // when within the class's verification distance, else left alone.
        let mut rejected = Vec::new();
        for t in 1..=3 {
            rejected.extend(map.record_misses(&v, detector.classes(), k + 1000 * t).unwrap());
        }
        for o in map.objects() {
            let close =
                v.camera.horizontal_distance(o.position_m) <= detector.classes().d_verify_m(o.class_id).unwrap();
            let p = v.camera.project(o.position_m).unwrap();
            let central = p[0] > 3.0 && p[0] < 156.0 && p[1] > 3.0 && p[1] < 116.0;
            if close && central {
                assert_eq!(o.status, ObjectStatus::Rejected, "{o:?}");
            }
            if !close {
                assert_eq!(o.status, ObjectStatus::Tentative, "{o:?}");
            }
        }
        let n_tentative = map.objects().iter().filter(|o| o.status == ObjectStatus::Tentative).count();
        assert_eq!(n_tentative + rejected.len(), map.objects().len());
        assert_eq!(map.n_confirmed(), 0);
    }
    assert!(fp_count > 150, "{fp_count}");
}

#[test]
fn a_real_object_behind_an_obstacle_is_not_rejected() {
    let mut map = SemanticMap::new(&DetectorConfig::default());
    let classes = ClassTable::builtin().unwrap();
    // A vase believed 2.5 m straight ahead at camera height; the frame sees a wall at 1 m.
    let cam = Camera {
        pinhole: Pinhole {
            width: 40,
            height: 30,
            fx: 36.0,
            fy: 36.0,
            cx: 19.5,
            cy: 14.5,
            range_min_m: 0.5,
            range_max_m: 4.5,
        },
        pose: Pose3::sensor_on_robot(&Pose2::IDENTITY, 0.0, 1.2, 0.0),
    };
    map.update(&[detection(class("vase"), [2.5, 0.0, 1.2], 0.3, 2.5)], 1);
    let near_wall = vec![1.0f32; 1200];
    let far_wall = vec![4.0f32; 1200];
    let ids = vec![0u16; 1200];
    let occluded = FrameView { camera: cam, depth_m: &near_wall, instance: &ids, instance_class: &[] };
    for t in 2..10 {
        assert!(map.record_misses(&occluded, &classes, t).unwrap().is_empty());
    }
    let clear = FrameView { depth_m: &far_wall, ..occluded };
    assert!(map.record_misses(&clear, &classes, 10).unwrap().is_empty());
    assert!(map.record_misses(&clear, &classes, 11).unwrap().is_empty());
    assert_eq!(map.record_misses(&clear, &classes, 12).unwrap(), [0]);
    assert!(map.objects()[0].status == ObjectStatus::Rejected && map.confirmed().next().is_none());
    // A rejected object no longer takes detections: a new one is made.
    let s = map.update(&[detection(class("vase"), [2.5, 0.0, 1.2], 0.8, 2.5)], 13);
    assert_eq!(s.new_objects, [1]);
}

#[test]
fn detections_are_deterministic_per_seed() {
    let env = room();
    let world = World::build(&env);
    let classes = instance_classes(&env);
    let robots = [Pose2::new(-0.5, 0.0, 0.0), Pose2::new(0.0, 0.3, -0.1), Pose2::new(0.5, -0.3, 0.1)];
    let mut rgbd = Rgbd::new(&RgbdConfig::default());
    let frames: Vec<Frame> = robots.iter().map(|r| rgbd.render(&world, r)).collect();
    let config = DetectorConfig { false_positive_rate: 0.5, seed: 42, ..DetectorConfig::default() };
    let run = |config: &DetectorConfig| {
        let mut detector = Detector::new(config).unwrap();
        let mut out = Vec::new();
        for _ in 0..5 {
            for f in &frames {
                out.extend(detector.detect(&view(f, &classes, f.camera_pose)).unwrap());
            }
        }
        out
    };
    let a = run(&config);
    assert!(!a.is_empty());
    assert_eq!(a, run(&config));
    assert_ne!(a, run(&DetectorConfig { seed: 43, ..config }));
}

#[test]
fn semantic_map_json_has_the_documented_fields() {
    let mut map = SemanticMap::new(&DetectorConfig::default());
    map.update(&[detection(class("vase"), [1.0, 2.0, 0.9], 0.3, 2.0)], 2_500_000_000);
    map.update(&[detection(class("vase"), [1.0, 2.0, 0.9], 0.35, 2.0)], 2_700_000_000);
    map.update(&[detection(class("laptop"), [4.0, 2.0, 0.9], 0.8, 2.0)], 3_000_000_000);
    // Seen once below th_o: tentative, left out.
    map.update(&[detection(class("cup"), [6.0, 2.0, 0.9], 0.3, 2.0)], 3_000_000_000);
    let json = semantic_map_json(map.objects());
    let objects = json["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 2);
    let vase = &objects[0];
    let keys: Vec<&str> = vase.as_object().unwrap().keys().map(String::as_str).collect();
    for key in [
        "id",
        "class",
        "class_id",
        "x",
        "y",
        "z",
        "best_confidence",
        "first_confidence",
        "low_confidence",
        "verified",
        "n_observations",
        "first_seen_s",
        "verified_s",
    ] {
        assert!(keys.contains(&key), "{key} missing from {keys:?}");
    }
    assert_eq!(vase["class"], "vase");
    assert_eq!(vase["low_confidence"], true);
    assert!(vase["verified_s"].is_null());
    assert_eq!(vase["first_seen_s"], 2.5);
    assert_eq!(objects[1]["verified_s"], 3.0);
    let parsed: SemanticMapFile = serde_json::from_value(json).unwrap();
    assert_eq!(parsed.objects[1].class, "laptop");
}

#[test]
fn config_parses_from_toml_with_defaults_and_rejects_unknown_keys_and_bad_values() {
    let c: DetectorConfig = toml::from_str("th_o = 0.6\nseed = 3\n").unwrap();
    assert_eq!((c.th_o, c.seed, c.min_pixels), (0.6, 3, DetectorConfig::default().min_pixels));
    assert!(toml::from_str::<DetectorConfig>("th_0 = 0.6\n").is_err());
    let bad = DetectorConfig { mean_confidence_at_2dv: 0.9, ..DetectorConfig::default() };
    assert!(matches!(Detector::new(&bad), Err(ConfigError::Invalid { field: "mean_confidence_at_dv", .. })));
    let bad = DetectorConfig { th_o: 1.5, ..DetectorConfig::default() };
    assert!(Detector::new(&bad).unwrap_err().to_string().contains("th_o"));
}

/// Poses along environment A's default route, as the driver drives it: every `step_m` along each
/// leg, facing along it, and turns in place at the waypoints in steps of `turn_rad`.
fn route_poses(env: &Environment, step_m: f64, turn_rad: f64) -> Vec<Pose2> {
    let mut poses = Vec::new();
    let mut yaw = env.robot_start.yaw;
    for leg in env.route.windows(2) {
        let (a, b) = (leg[0], leg[1]);
        let heading = (b[1] - a[1]).atan2(b[0] - a[0]);
        let turn = vantage_geometry::normalize_angle(heading - yaw);
        let n_turn = (turn.abs() / turn_rad).ceil() as usize;
        for k in 1..=n_turn {
            poses.push(Pose2::new(a[0], a[1], yaw + turn * k as f64 / n_turn as f64));
        }
        yaw = heading;
        let length = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (length / step_m).ceil() as usize;
        for k in 0..n {
            let s = k as f64 / n as f64;
            poses.push(Pose2::new(a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), heading));
        }
    }
    poses
}

#[test]
fn environment_a_default_route_meets_the_detection_bars() {
    let env = Environment::builtin("A").unwrap();
    let world = World::build(&env);
    let classes = instance_classes(&env);
    let rgbd_config = RgbdConfig::default();
    let mut rgbd = Rgbd::new(&rgbd_config);
    let config = DetectorConfig::default();
    let mut detector = Detector::new(&config).unwrap();
    let mut map = SemanticMap::new(&config);
    let mut seen = vec![false; env.objects.len()];
    // The driver at 0.4 m/s and 1 rad/s, a frame at 5 Hz.
    let poses = route_poses(&env, 0.08, 0.2);
    let mut frame = rgbd.render(&world, &env.robot_start);
    for (k, robot) in poses.iter().enumerate() {
        rgbd.render_into(&world, robot, &mut frame);
        let v = view(&frame, &classes, frame.camera_pose);
        for (i, o) in env.objects.iter().enumerate() {
            let id = i as u16 + 1;
            if v.camera.horizontal_distance(o.center_3d()) <= 4.0 && frame.instance.contains(&id) {
                seen[i] = true;
            }
        }
        let time_ns = k as u64 * 200_000_000;
        let detections = detector.detect(&v).unwrap();
        map.update(&detections, time_ns);
        map.record_misses(&v, detector.classes(), time_ns).unwrap();
    }
    let truth: Vec<(u16, [f64; 3])> = env.objects.iter().map(|o| (o.class_id, o.center_3d())).collect();
    let report = evaluate(map.objects(), &truth, &seen);
    println!("{} frames: {report:#?}", poses.len());
    // Some objects are first seen from afar or in part: the verification planner has work.
    assert!(report.low_confidence > 0, "{report:#?}");
    assert!(report.recall_seen.unwrap() >= 0.9, "{report:#?}");
    assert!(report.precision.unwrap() >= 0.9, "{report:#?}");
    assert!(report.mean_localisation_error_m.unwrap() <= 0.15, "{report:#?}");
}
