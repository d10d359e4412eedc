//! The records as Foxglove messages.

use crate::foxglove as fg;
use crate::records::*;
use std::collections::BTreeMap;
use vantage_geometry::{Pose2, Pose3};
use vantage_vocab::{ObjectFlags, ViewpointKind};

/// Colours as `mission.png` and `vantage viewpoints` draw them: exploration viewpoints
/// magenta, coverage red, verification cyan; the tour yellow with the current target green;
/// the path red; objects purple, pale while unverified.
pub mod colours {
    pub type Rgb = [u8; 3];
    pub const EXPLORATION: Rgb = [230, 0, 230];
    pub const COVERAGE: Rgb = [220, 0, 0];
    pub const VERIFICATION: Rgb = [0, 200, 220];
    pub const UNKNOWN_KIND: Rgb = [150, 150, 150];
    pub const TOUR: Rgb = [235, 200, 0];
    pub const TARGET: Rgb = [0, 170, 0];
    pub const PATH: Rgb = [220, 0, 0];
    pub const OBJECT_VERIFIED: Rgb = [130, 0, 180];
    pub const OBJECT_UNVERIFIED: Rgb = [210, 160, 240];

    pub fn of_kind(kind: Option<vantage_vocab::ViewpointKind>) -> Rgb {
        use vantage_vocab::ViewpointKind as K;
        match kind {
            Some(K::Exploration) => EXPLORATION,
            Some(K::Coverage) => COVERAGE,
            Some(K::Verification) => VERIFICATION,
            None => UNKNOWN_KIND,
        }
    }
}

/// The grid cropped to its known cells (an unknown grid stays whole), as `foxglove.Grid` with
/// one `INT8` field `occupancy` (percent, -1 unknown).
pub fn grid_message(g: &GridRecord) -> fg::Grid {
    let (mut c0, mut c1, mut r0, mut r1) = (usize::MAX, 0, usize::MAX, 0);
    for (r, row) in g.cells.chunks(g.width.max(1)).take(g.height).enumerate() {
        if let (Some(first), Some(last)) = (row.iter().position(|v| *v >= 0), row.iter().rposition(|v| *v >= 0)) {
            (c0, c1, r0, r1) = (c0.min(first), c1.max(last), r0.min(r), r1.max(r));
        }
    }
    if c0 == usize::MAX {
        (c0, c1, r0, r1) = (0, g.width.saturating_sub(1), 0, g.height.saturating_sub(1));
    }
    let width = if g.width == 0 { 0 } else { c1 - c0 + 1 };
    let mut data = Vec::with_capacity(width * (r1 + 1).saturating_sub(r0));
    for r in r0..=r1 {
        if let Some(row) = g.cells.get(r * g.width + c0..r * g.width + c0 + width) {
            data.extend(row.iter().map(|v| *v as u8));
        }
    }
    fg::Grid {
        timestamp: fg::Time::from_ns(g.stamp_ns),
        frame_id: MAP_FRAME.into(),
        pose: fg::Pose::at(g.origin_m[0] + c0 as f64 * g.resolution_m, g.origin_m[1] + r0 as f64 * g.resolution_m, 0.0),
        column_count: width as u32,
        cell_size: fg::Vector2 { x: g.resolution_m, y: g.resolution_m },
        row_stride: width as u32,
        cell_stride: 1,
        fields: vec![fg::PackedElementField {
            name: "occupancy".into(),
            offset: 0,
            numeric_type: fg::numeric_type::INT8,
        }],
        data: fg::base64(&data),
    }
}

/// Millimetres are enough for a scan or a pose, and keep the JSON short.
fn mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// A scan in the laser's frame; a beam without a return (or beyond the range) becomes 0,
/// which Foxglove shows at the sensor.
pub fn scan_message(s: &ScanRecord) -> fg::LaserScan {
    let n = s.ranges_m.len();
    let start = f64::from(s.angle_min_rad);
    fg::LaserScan {
        timestamp: fg::Time::from_ns(s.stamp_ns),
        frame_id: LASER_FRAME.into(),
        pose: fg::Pose::IDENTITY,
        start_angle: start,
        end_angle: start + f64::from(s.angle_increment_rad) * n.saturating_sub(1) as f64,
        ranges: s
            .ranges_m
            .iter()
            .map(|r| if r.is_finite() && *r > 0.0 && *r <= s.range_max_m { mm(f64::from(*r)) } else { 0.0 })
            .collect(),
        intensities: Vec::new(),
    }
}

/// The depth image as `16UC1` millimetres (0: no measurement), every `step`-th pixel.
pub fn depth_image_message(d: &DepthRecord, step: usize) -> fg::RawImage {
    let step = step.max(1);
    let (w, h) = (d.pinhole.width.div_ceil(step), d.pinhole.height.div_ceil(step));
    let mut data = Vec::with_capacity(w * h * 2);
    for v in (0..d.pinhole.height).step_by(step) {
        for u in (0..d.pinhole.width).step_by(step) {
            let z = d.depth_m.get(v * d.pinhole.width + u).copied().unwrap_or(0.0);
            let valid = z.is_finite() && f64::from(z) >= d.pinhole.range_min_m && f64::from(z) <= d.pinhole.range_max_m;
            let mm = if valid && z > 0.0 { (z * 1000.0).round().min(f32::from(u16::MAX)) as u16 } else { 0 };
            data.extend_from_slice(&mm.to_le_bytes());
        }
    }
    fg::RawImage {
        timestamp: fg::Time::from_ns(d.stamp_ns),
        frame_id: CAMERA_FRAME.into(),
        width: w as u32,
        height: h as u32,
        encoding: "16UC1".into(),
        step: (w * 2) as u32,
        data: fg::base64(&data),
    }
}

/// Voxel centres as a `foxglove.PointCloud` in the map frame: `x`, `y`, `z` as `FLOAT32`.
pub fn cloud_message(stamp_ns: u64, points: &[[f32; 3]]) -> fg::PointCloud {
    let mut data = Vec::with_capacity(points.len() * 12);
    for p in points {
        for c in p {
            data.extend_from_slice(&c.to_le_bytes());
        }
    }
    let field = |name: &str, offset: u32| fg::PackedElementField {
        name: name.into(),
        offset,
        numeric_type: fg::numeric_type::FLOAT32,
    };
    fg::PointCloud {
        timestamp: fg::Time::from_ns(stamp_ns),
        frame_id: MAP_FRAME.into(),
        pose: fg::Pose::IDENTITY,
        point_stride: 12,
        fields: vec![field("x", 0), field("y", 4), field("z", 8)],
        data: fg::base64(&data),
    }
}

fn planar_pose(p: &Pose2) -> fg::Pose {
    fg::Pose::planar(mm(p.x), mm(p.y), p.yaw)
}

pub fn pose_message(kind: PoseKind, stamp_ns: u64, pose: &Pose2) -> fg::PoseInFrame {
    fg::PoseInFrame {
        timestamp: fg::Time::from_ns(stamp_ns),
        frame_id: kind.frames().0.into(),
        pose: planar_pose(pose),
    }
}

pub fn pose_transform(kind: PoseKind, stamp_ns: u64, pose: &Pose2) -> fg::FrameTransform {
    let (parent, child) = kind.frames();
    let p = planar_pose(pose);
    fg::FrameTransform {
        timestamp: fg::Time::from_ns(stamp_ns),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: p.position,
        rotation: p.orientation,
    }
}

/// `map -> odom`: the odometry starts at the map's origin, as the simulator starts it.
pub fn odom_transform(stamp_ns: u64) -> fg::FrameTransform {
    fg::FrameTransform {
        timestamp: fg::Time::from_ns(stamp_ns),
        parent_frame_id: MAP_FRAME.into(),
        child_frame_id: ODOM_FRAME.into(),
        translation: fg::Vector3 { x: 0.0, y: 0.0, z: 0.0 },
        rotation: fg::Quaternion::IDENTITY,
    }
}

/// `base_link -> frame` for a sensor's mount. The camera's frame is its optical frame (x right,
/// y down, z forward), as images are drawn; the laser's is the mount frame.
pub fn mount_transform(frame: &str, stamp_ns: u64, mount: &Mount) -> fg::FrameTransform {
    let on_robot =
        Pose3::sensor_on_robot(&Pose2::new(0.0, 0.0, 0.0), mount.forward_m, mount.height_m, mount.tilt_down_rad);
    let rotation = if frame == CAMERA_FRAME {
        // Mount to optical: optical x is mount -y, optical y is mount -z, optical z is mount x.
        let optical = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.5, -0.5, 0.5, -0.5));
        let q = on_robot.to_nalgebra().rotation * optical;
        fg::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
    } else {
        fg::Quaternion::from_wxyz(on_robot.rotation_wxyz)
    };
    let t = on_robot.translation;
    fg::FrameTransform {
        timestamp: fg::Time::from_ns(stamp_ns),
        parent_frame_id: "base_link".into(),
        child_frame_id: frame.into(),
        translation: fg::Vector3 { x: t[0], y: t[1], z: t[2] },
        rotation,
    }
}

fn clear_all(stamp_ns: u64) -> Vec<fg::SceneEntityDeletion> {
    vec![fg::SceneEntityDeletion {
        timestamp: fg::Time::from_ns(stamp_ns),
        deletion_type: fg::deletion_type::ALL,
        id: String::new(),
    }]
}

fn line(line_type: u32, points: Vec<fg::Vector3>, thickness: f64, colour: colours::Rgb) -> fg::LinePrimitive {
    fg::LinePrimitive {
        line_type,
        pose: fg::Pose::IDENTITY,
        thickness,
        scale_invariant: false,
        points,
        color: fg::Color::rgb(colour),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

const VIEWPOINT_DIAMETER_M: f64 = 0.2;
const HEADING_LENGTH_M: f64 = 0.35;
const DRAW_HEIGHT_M: f64 = 0.05;

/// The viewpoint sets: one entity per kind (`viewpoints/exploration`, ...), a sphere per
/// viewpoint and a short line per heading, in the kind's colour. Earlier sets are deleted.
pub fn viewpoints_message(v: &ViewpointsRecord) -> fg::SceneUpdate {
    let t = fg::Time::from_ns(v.stamp_ns);
    let mut by_kind: BTreeMap<String, (Option<ViewpointKind>, Vec<&ViewpointMark>)> = BTreeMap::new();
    for m in &v.viewpoints {
        let name = m.kind.map_or("unknown", |k| k.name()).to_string();
        by_kind.entry(name).or_insert_with(|| (m.kind, Vec::new())).1.push(m);
    }
    let entities = by_kind
        .into_iter()
        .map(|(name, (kind, marks))| {
            let colour = colours::of_kind(kind);
            let mut e = fg::SceneEntity::new(t, MAP_FRAME, format!("viewpoints/{name}"));
            e.metadata.push(fg::KeyValuePair { key: "version".into(), value: v.version.to_string() });
            let mut headings = Vec::new();
            for m in marks {
                let [x, y] = m.position_m;
                e.spheres.push(fg::SpherePrimitive {
                    pose: fg::Pose::at(x, y, DRAW_HEIGHT_M),
                    size: fg::Vector3 { x: VIEWPOINT_DIAMETER_M, y: VIEWPOINT_DIAMETER_M, z: VIEWPOINT_DIAMETER_M },
                    color: fg::Color::rgb(colour),
                });
                for h in &m.headings_rad {
                    let (s, c) = f64::from(*h).sin_cos();
                    headings.push(fg::Vector3 { x, y, z: DRAW_HEIGHT_M });
                    headings.push(fg::Vector3 {
                        x: x + HEADING_LENGTH_M * c,
                        y: y + HEADING_LENGTH_M * s,
                        z: DRAW_HEIGHT_M,
                    });
                }
            }
            if !headings.is_empty() {
                e.lines.push(line(fg::line_type::LINE_LIST, headings, 0.02, colour));
            }
            e
        })
        .collect();
    fg::SceneUpdate { deletions: clear_all(v.stamp_ns), entities }
}

/// The tour: a yellow line through its stops, each stop a small sphere in its kind's colour,
/// and the current target in green.
pub fn tour_message(tour: &TourRecord) -> fg::SceneUpdate {
    let t = fg::Time::from_ns(tour.stamp_ns);
    let mut e = fg::SceneEntity::new(t, MAP_FRAME, "tour".into());
    let at = |m: &ViewpointMark| fg::Vector3 { x: m.position_m[0], y: m.position_m[1], z: DRAW_HEIGHT_M };
    let stops: Vec<fg::Vector3> = tour.target.iter().chain(&tour.stops).map(at).collect();
    if stops.len() >= 2 {
        e.lines.push(line(fg::line_type::LINE_STRIP, stops, 0.03, colours::TOUR));
    }
    for (i, m) in tour.stops.iter().enumerate() {
        e.spheres.push(fg::SpherePrimitive {
            pose: fg::Pose::at(m.position_m[0], m.position_m[1], DRAW_HEIGHT_M),
            size: fg::Vector3 { x: 0.12, y: 0.12, z: 0.12 },
            color: fg::Color::rgb(colours::of_kind(m.kind)),
        });
        e.texts.push(fg::TextPrimitive {
            pose: fg::Pose::at(m.position_m[0], m.position_m[1], 0.3),
            billboard: true,
            font_size: 12.0,
            scale_invariant: true,
            color: fg::Color::rgb(colours::TOUR),
            text: (i + 1).to_string(),
        });
    }
    if let Some(target) = &tour.target {
        e.spheres.push(fg::SpherePrimitive {
            pose: fg::Pose::at(target.position_m[0], target.position_m[1], DRAW_HEIGHT_M),
            size: fg::Vector3 { x: 0.3, y: 0.3, z: 0.3 },
            color: fg::Color { a: 0.6, ..fg::Color::rgb(colours::TARGET) },
        });
        e.metadata.push(fg::KeyValuePair { key: "target".into(), value: target.id.to_string() });
    }
    fg::SceneUpdate { deletions: clear_all(tour.stamp_ns), entities: vec![e] }
}

/// The navigator's path, a red line.
pub fn path_message(stamp_ns: u64, points_m: &[[f32; 2]]) -> fg::SceneUpdate {
    let mut e = fg::SceneEntity::new(fg::Time::from_ns(stamp_ns), MAP_FRAME, "path".into());
    let points =
        points_m.iter().map(|p| fg::Vector3 { x: f64::from(p[0]), y: f64::from(p[1]), z: DRAW_HEIGHT_M }).collect();
    e.lines.push(line(fg::line_type::LINE_STRIP, points, 0.03, colours::PATH));
    fg::SceneUpdate { deletions: clear_all(stamp_ns), entities: vec![e] }
}

const OBJECT_SIZE_M: f64 = 0.2;

/// One entity per object (`object/ID`): a cube, purple when verified and pale otherwise, with
/// its class, best confidence and flags as text and as metadata.
pub fn objects_message(o: &ObjectsRecord) -> fg::SceneUpdate {
    let t = fg::Time::from_ns(o.stamp_ns);
    let entities = o
        .objects
        .iter()
        .map(|obj| {
            let verified = obj.flags.is_some_and(|f| f.contains(ObjectFlags::VERIFIED));
            let low = obj.flags.is_some_and(|f| f.contains(ObjectFlags::LOW_CONFIDENCE));
            let colour = if verified { colours::OBJECT_VERIFIED } else { colours::OBJECT_UNVERIFIED };
            let [x, y, z] = obj.position_m;
            let mut e = fg::SceneEntity::new(t, MAP_FRAME, format!("object/{}", obj.id));
            e.cubes.push(fg::CubePrimitive {
                pose: fg::Pose::at(x, y, z),
                size: fg::Vector3 { x: OBJECT_SIZE_M, y: OBJECT_SIZE_M, z: OBJECT_SIZE_M },
                color: fg::Color::rgb(colour),
            });
            let state = if verified {
                "verified"
            } else if low {
                "low confidence"
            } else {
                "unverified"
            };
            e.texts.push(fg::TextPrimitive {
                pose: fg::Pose::at(x, y, z + 0.3),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: fg::Color::rgb(colour),
                text: format!("{} {:.2} {state}", obj.class_name, obj.confidence),
            });
            let kv = |key: &str, value: String| fg::KeyValuePair { key: key.into(), value };
            e.metadata.extend([
                kv("class", obj.class_name.clone()),
                kv("confidence", format!("{:.3}", obj.confidence)),
                kv("verified", verified.to_string()),
                kv("low_confidence", low.to_string()),
            ]);
            e
        })
        .collect();
    fg::SceneUpdate { deletions: clear_all(o.stamp_ns), entities }
}

/// The mission channel's message (`vantage.Mission`).
pub fn mission_message(m: &MissionRecord) -> serde_json::Value {
    serde_json::json!({
        "timestamp": fg::Time::from_ns(m.stamp_ns),
        "phase": m.phase.map_or("unknown", |p| p.name()),
        "done": m.done,
        "completed": m.completed,
        "termination": m.termination.map_or("unknown", |t| t.name()),
        "n_replans": m.n_replans,
        "n_reached": {
            "exploration": m.n_reached[0], "coverage": m.n_reached[1],
            "verification": m.n_reached[2], "route": m.n_reached[3],
        },
        "n_dropped": m.n_dropped,
        "sets_version": m.sets_version,
        "triggers": m.triggers.map(|t| t.names().collect::<Vec<_>>()).unwrap_or_default(),
        "exploration_complete": m.complete[0],
        "coverage_complete": m.complete[1],
        "verification_complete": m.complete[2],
    })
}

/// A stage's compute time (`vantage.StageCompute`), milliseconds.
pub fn compute_message(c: &ComputeRecord) -> serde_json::Value {
    serde_json::json!({
        "timestamp": fg::Time::from_ns(c.stamp_ns),
        "tick": c.tick,
        "stage_id": c.stage_id,
        "stage": c.stage,
        "compute_ms": c.compute_ns as f64 * 1e-6,
    })
}

/// The channel of a stage's compute times: `/stages/NAME/compute`.
pub fn compute_topic(stage: &str) -> String {
    format!("/stages/{stage}/compute")
}
