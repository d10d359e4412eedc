//! The recorder: what a run did, as `run.mcap` for Foxglove.
//!
//! The process's node copies what is due out of shared memory into [`Record`]s, chosen by a
//! [`Schedule`] on the messages' simulated stamps, and hands them to a [`McapRecorder`], whose
//! writer thread converts them into Foxglove messages (JSON with JSON Schema), builds the point
//! cloud and writes the file. So the recorder's tick never waits for serialisation,
//! compression or the disk, and the file depends only on the messages: every message's log and
//! publish time is its simulated stamp.
//!
//! Architecture invariant: no iceoryx2 and no wall clock here (the per-tick compute times the
//! recorder writes are measured by the stages and arrive as data).

pub mod foxglove;

use crate::foxglove as fg;
use crossbeam::channel::{Receiver, Sender, TrySendError, bounded};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use vantage_geometry::{Pose2, Pose3};
use vantage_robot::Pinhole;
use vantage_slam::{DepthView, VoxelConfig, VoxelMap};
use vantage_vocab::{MissionPhase, ObjectFlags, Termination, ViewpointKind, ViewpointTriggers};

/// The file a run's recording goes to, in the run's output folder.
pub const FILE_NAME: &str = "run.mcap";

/// The recorder's configuration (`[process.config]` of `recorder`). Rates are in simulated time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecorderConfig {
    /// The grid is written when its version changed, at most this often (seconds).
    pub grid_every_s: f64,
    /// Laser scans written per second.
    pub scan_hz: f64,
    /// Depth images written per second.
    pub depth_image_hz: f64,
    /// The depth image keeps every `depth_image_step`-th pixel in each direction.
    pub depth_image_step: usize,
    /// Poses and their frames written per second (each of estimate, ground truth, odometry).
    pub pose_hz: f64,
    /// Depth frames per second added to the point cloud's voxels.
    pub cloud_frames_hz: f64,
    /// The point cloud is written this often (seconds), and once more at the end.
    pub cloud_every_s: f64,
    /// The point cloud's voxel edge.
    pub voxel_size_m: f64,
    /// Every `cloud_pixel_step`-th depth pixel in each direction goes into the voxels.
    pub cloud_pixel_step: usize,
    /// A voxel is drawn once this many points fell into it.
    pub cloud_min_points: u32,
    /// Records waiting for the writer thread; the tick waits only when all are taken.
    pub queue_capacity: usize,
    /// The zstd level of the file's chunks (0: zstd's default).
    pub compression_level: u32,
    /// Record each stage's per-tick compute time (wall time: the one part of the file that
    /// differs between two lockstep runs).
    pub compute_times: bool,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        RecorderConfig {
            grid_every_s: 2.0,
            scan_hz: 2.0,
            depth_image_hz: 1.0,
            depth_image_step: 2,
            pose_hz: 10.0,
            cloud_frames_hz: 2.0,
            cloud_every_s: 10.0,
            voxel_size_m: 0.1,
            cloud_pixel_step: 4,
            cloud_min_points: 3,
            queue_capacity: 1024,
            compression_level: 0,
            compute_times: true,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error("recorder.{field}: {message}")]
    Invalid { field: &'static str, message: String },
    #[error("{}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("the writer thread stopped early (see its error at the end of the run)")]
    WriterGone,
    #[error("the writer thread panicked")]
    WriterPanicked,
}

impl RecorderConfig {
    pub fn validate(&self) -> Result<(), RecorderError> {
        let invalid = |field: &'static str, message: String| Err(RecorderError::Invalid { field, message });
        for (field, v) in [
            ("grid_every_s", self.grid_every_s),
            ("scan_hz", self.scan_hz),
            ("depth_image_hz", self.depth_image_hz),
            ("pose_hz", self.pose_hz),
            ("cloud_frames_hz", self.cloud_frames_hz),
            ("cloud_every_s", self.cloud_every_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return invalid(field, format!("must be finite and >= 0 (0: never), got {v}"));
            }
        }
        if !(self.voxel_size_m.is_finite() && self.voxel_size_m >= 0.01) {
            return invalid("voxel_size_m", format!("must be at least 0.01, got {}", self.voxel_size_m));
        }
        for (field, v) in [
            ("depth_image_step", self.depth_image_step),
            ("cloud_pixel_step", self.cloud_pixel_step),
            ("queue_capacity", self.queue_capacity),
        ] {
            if v == 0 {
                return invalid(field, "must be at least 1".into());
            }
        }
        if self.compression_level > 22 {
            return invalid("compression_level", format!("must be at most 22, got {}", self.compression_level));
        }
        Ok(())
    }
}

// ---- What the node hands over. ----

/// The occupancy grid, copied out of its message.
#[derive(Debug, Clone, PartialEq)]
pub struct GridRecord {
    pub stamp_ns: u64,
    pub version: u64,
    pub resolution_m: f64,
    pub origin_m: [f64; 2],
    pub width: usize,
    pub height: usize,
    /// Row-major from the origin (rows along +y): occupancy percent, -1 unknown.
    pub cells: Vec<i8>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ScanRecord {
    pub stamp_ns: u64,
    pub angle_min_rad: f32,
    pub angle_increment_rad: f32,
    pub range_max_m: f32,
    pub ranges_m: Vec<f32>,
}

/// Where a sensor sits on the robot: ahead of its centre, above the floor, pitched down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    pub forward_m: f64,
    pub height_m: f64,
    pub tilt_down_rad: f64,
}

/// A depth frame: for the depth image, for the point cloud (with the camera's estimated pose),
/// or both.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthRecord {
    pub stamp_ns: u64,
    pub pinhole: Pinhole,
    /// Row-major z-depth in metres; 0 or out of range for no measurement.
    pub depth_m: Vec<f32>,
    pub image: bool,
    /// The camera's mount frame in the map at the SLAM estimate, when the frame goes into the
    /// point cloud.
    pub cloud_camera: Option<Pose3>,
}

/// Which pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseKind {
    /// SLAM's estimate: `map -> base_link`.
    Estimate,
    /// The simulator's ground truth: `map -> base_link_truth`.
    GroundTruth,
    /// Odometry: `odom -> base_link_odom` (the odometry frame starts at the map's origin).
    Odometry,
}

impl PoseKind {
    pub const ALL: [PoseKind; 3] = [PoseKind::Estimate, PoseKind::GroundTruth, PoseKind::Odometry];

    pub fn topic(self) -> &'static str {
        match self {
            PoseKind::Estimate => "/pose/estimate",
            PoseKind::GroundTruth => "/pose/ground_truth",
            PoseKind::Odometry => "/pose/odometry",
        }
    }

    /// The parent and child frames of its transform.
    pub fn frames(self) -> (&'static str, &'static str) {
        match self {
            PoseKind::Estimate => (MAP_FRAME, "base_link"),
            PoseKind::GroundTruth => (MAP_FRAME, "base_link_truth"),
            PoseKind::Odometry => (ODOM_FRAME, "base_link_odom"),
        }
    }
}

pub const MAP_FRAME: &str = "map";
pub const ODOM_FRAME: &str = "odom";
pub const LASER_FRAME: &str = "laser";
pub const CAMERA_FRAME: &str = "camera";

#[derive(Debug, Clone, PartialEq)]
pub struct ViewpointMark {
    pub id: u32,
    /// `None` for a kind code this build does not know.
    pub kind: Option<ViewpointKind>,
    pub position_m: [f64; 2],
    pub headings_rad: Vec<f32>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ViewpointsRecord {
    pub stamp_ns: u64,
    pub version: u64,
    pub viewpoints: Vec<ViewpointMark>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TourRecord {
    pub stamp_ns: u64,
    pub stops: Vec<ViewpointMark>,
    pub target: Option<ViewpointMark>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ObjectMark {
    pub id: u32,
    pub class_name: String,
    pub position_m: [f64; 3],
    pub confidence: f32,
    /// `None` for bits this build does not know.
    pub flags: Option<ObjectFlags>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ObjectsRecord {
    pub stamp_ns: u64,
    pub objects: Vec<ObjectMark>,
}

/// The mission's state and the viewpoint generator's last triggers and completion flags.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionRecord {
    pub stamp_ns: u64,
    pub phase: Option<MissionPhase>,
    pub done: bool,
    pub completed: bool,
    pub termination: Option<Termination>,
    pub n_replans: u32,
    pub n_reached: [u32; 4],
    pub n_dropped: u32,
    pub sets_version: u64,
    pub triggers: Option<ViewpointTriggers>,
    pub complete: [bool; 3],
}

/// One stage's compute time for one tick, from its acknowledgement.
#[derive(Debug, Clone, PartialEq)]
pub struct ComputeRecord {
    pub stamp_ns: u64,
    pub tick: u64,
    pub stage_id: u32,
    pub stage: String,
    pub compute_ns: u64,
}

/// Everything the writer thread writes.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    Grid(GridRecord),
    Scan(ScanRecord),
    Depth(DepthRecord),
    Pose {
        kind: PoseKind,
        stamp_ns: u64,
        pose: Pose2,
    },
    /// A sensor's fixed transform from `base_link` (written once).
    SensorMount {
        frame: &'static str,
        stamp_ns: u64,
        mount: Mount,
    },
    /// The navigator's path.
    Path {
        stamp_ns: u64,
        points_m: Vec<[f32; 2]>,
    },
    Viewpoints(ViewpointsRecord),
    Tour(TourRecord),
    Objects(ObjectsRecord),
    Mission(MissionRecord),
    /// The compute times of one tick's acknowledgements, in stage order.
    Compute(Vec<ComputeRecord>),
}

// ---- What is due. ----

/// A rate in simulated time: due at the first stamp and then once per period, on a fixed grid
/// of stamps (so that the choice does not drift with the message timing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Every {
    period_ns: u64,
    next_ns: Option<u64>,
    never: bool,
}

impl Every {
    pub fn period_s(period_s: f64) -> Every {
        Every { period_ns: (period_s * 1e9).round() as u64, next_ns: None, never: false }
    }

    /// `hz` per second; 0 never.
    pub fn hz(hz: f64) -> Every {
        if hz > 0.0 { Every::period_s(1.0 / hz) } else { Every { period_ns: 0, next_ns: None, never: true } }
    }

    /// Whether a message stamped `stamp_ns` is due; if so, the next one is due a period later.
    pub fn due(&mut self, stamp_ns: u64) -> bool {
        if self.never || self.next_ns.is_some_and(|next| stamp_ns < next) {
            return false;
        }
        self.next_ns = Some(match self.period_ns {
            0 => stamp_ns + 1,
            p => (stamp_ns / p + 1) * p,
        });
        true
    }
}

/// Decides what the recorder writes: the node asks it about every message it takes.
#[derive(Debug, Clone)]
pub struct Schedule {
    grid: Every,
    last_grid_version: Option<u64>,
    scan: Every,
    image: Every,
    cloud_frames: Every,
    poses: [Every; 3],
    last_viewpoints_version: Option<u64>,
    last_mission: Option<MissionRecord>,
    last_tour: Option<TourRecord>,
    last_objects: Option<ObjectsRecord>,
    mounts_written: Vec<&'static str>,
}

/// Whether `new` differs from `last` apart from its stamp (`unstamped` clears it); if so it
/// becomes the last.
fn changed<T: Clone + PartialEq>(last: &mut Option<T>, new: &T, unstamped: impl Fn(&T) -> T) -> bool {
    let new = unstamped(new);
    if last.as_ref() == Some(&new) {
        return false;
    }
    *last = Some(new);
    true
}

impl Schedule {
    pub fn new(config: &RecorderConfig) -> Schedule {
        Schedule {
            grid: Every::period_s(config.grid_every_s),
            last_grid_version: None,
            scan: Every::hz(config.scan_hz),
            image: Every::hz(config.depth_image_hz),
            cloud_frames: Every::hz(config.cloud_frames_hz),
            poses: [Every::hz(config.pose_hz); 3],
            last_viewpoints_version: None,
            last_mission: None,
            last_tour: None,
            last_objects: None,
            mounts_written: Vec::new(),
        }
    }

    /// A grid of a version not yet written, at most every `grid_every_s`. The node keeps the
    /// newest unwritten grid and asks again on later ticks (and writes it at the end).
    pub fn grid_due(&mut self, version: u64, stamp_ns: u64) -> bool {
        if self.last_grid_version == Some(version) || !self.grid.due(stamp_ns) {
            return false;
        }
        self.last_grid_version = Some(version);
        true
    }

    /// Whether the grid of `version` was already written.
    pub fn grid_written(&self, version: u64) -> bool {
        self.last_grid_version == Some(version)
    }

    pub fn scan_due(&mut self, stamp_ns: u64) -> bool {
        self.scan.due(stamp_ns)
    }

    /// Whether a depth frame goes into the depth image, the point cloud, both or neither.
    pub fn depth_due(&mut self, stamp_ns: u64) -> (bool, bool) {
        (self.image.due(stamp_ns), self.cloud_frames.due(stamp_ns))
    }

    pub fn pose_due(&mut self, kind: PoseKind, stamp_ns: u64) -> bool {
        self.poses[kind as usize].due(stamp_ns)
    }

    /// Viewpoint sets are written when their version changes.
    pub fn viewpoints_due(&mut self, version: u64) -> bool {
        let due = self.last_viewpoints_version != Some(version);
        self.last_viewpoints_version = Some(version);
        due
    }

    /// The mission is written when its state changes.
    pub fn mission_due(&mut self, m: &MissionRecord) -> bool {
        changed(&mut self.last_mission, m, |m| MissionRecord { stamp_ns: 0, ..m.clone() })
    }

    /// The tour is written when its stops or its target change (the planner publishes it
    /// every tick).
    pub fn tour_due(&mut self, t: &TourRecord) -> bool {
        changed(&mut self.last_tour, t, |t| TourRecord { stamp_ns: 0, ..t.clone() })
    }

    /// The objects are written when one of them changes.
    pub fn objects_due(&mut self, o: &ObjectsRecord) -> bool {
        changed(&mut self.last_objects, o, |o| ObjectsRecord { stamp_ns: 0, ..o.clone() })
    }

    /// A sensor's mount is written once.
    pub fn mount_due(&mut self, frame: &'static str) -> bool {
        let due = !self.mounts_written.contains(&frame);
        if due {
            self.mounts_written.push(frame);
        }
        due
    }
}

// ---- Conversions to Foxglove messages. ----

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

// ---- The file. ----

/// The topics and schemas of the file, besides one compute channel per stage.
pub const CHANNELS: &[(&str, &str)] = &[
    ("/map/grid", "foxglove.Grid"),
    ("/lrf/scan", "foxglove.LaserScan"),
    ("/rgbd/depth", "foxglove.RawImage"),
    ("/map/points", "foxglove.PointCloud"),
    ("/pose/estimate", "foxglove.PoseInFrame"),
    ("/pose/ground_truth", "foxglove.PoseInFrame"),
    ("/pose/odometry", "foxglove.PoseInFrame"),
    ("/tf", "foxglove.FrameTransform"),
    ("/navigator/path", "foxglove.SceneUpdate"),
    ("/viewpoints", "foxglove.SceneUpdate"),
    ("/planner/tour", "foxglove.SceneUpdate"),
    ("/objects", "foxglove.SceneUpdate"),
    ("/mission", "vantage.Mission"),
];

/// The schema of the compute channels.
pub const COMPUTE_SCHEMA: &str = "vantage.StageCompute";

/// What the writer wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WriterSummary {
    pub messages: u64,
    /// The point cloud's voxels at the end.
    pub voxels: usize,
}

/// The MCAP file being written: channels opened on first use, the point cloud's voxels, and
/// each channel's sequence numbers.
struct McapFile<W: Write + Seek> {
    writer: mcap::Writer<W>,
    schemas: BTreeMap<&'static str, u16>,
    channels: BTreeMap<String, (u16, u32)>,
    voxels: VoxelMap,
    cloud: Every,
    last_cloud_ns: Option<u64>,
    cloud_min_points: u32,
    depth_image_step: usize,
    last_stamp_ns: u64,
    odom_written: bool,
    messages: u64,
}

type McapResult<T> = Result<T, mcap::McapError>;

impl<W: Write + Seek> McapFile<W> {
    fn new(w: W, config: &RecorderConfig) -> McapResult<Self> {
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(config.compression_level)
            // Compression runs on this thread alone: the machine's cores belong to the stages.
            .compression_threads(0)
            .profile("")
            .create(w)?;
        let voxels = VoxelMap::new(&VoxelConfig {
            size_m: config.voxel_size_m,
            max_voxels: 2_000_000,
            min_points_export: config.cloud_min_points,
            pixel_step: config.cloud_pixel_step,
        });
        let mut file = McapFile {
            writer,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            voxels,
            cloud: Every::period_s(config.cloud_every_s),
            last_cloud_ns: None,
            cloud_min_points: config.cloud_min_points,
            depth_image_step: config.depth_image_step,
            last_stamp_ns: 0,
            odom_written: false,
            messages: 0,
        };
        // Every channel exists from the start, so that the file lists them all even when a
        // pipeline publishes nothing on some.
        for (topic, schema) in CHANNELS {
            file.channel(topic, schema)?;
        }
        Ok(file)
    }

    fn channel(&mut self, topic: &str, schema: &'static str) -> McapResult<(u16, u32)> {
        if let Some(c) = self.channels.get(topic) {
            return Ok(*c);
        }
        let schema_id = match self.schemas.get(schema) {
            Some(id) => *id,
            None => {
                let text = fg::schema(schema).map(|s| s.to_string()).unwrap_or_default();
                let id = self.writer.add_schema(schema, fg::SCHEMA_ENCODING, text.as_bytes())?;
                self.schemas.insert(schema, id);
                id
            }
        };
        let id = self.writer.add_channel(schema_id, topic, fg::MESSAGE_ENCODING, &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), (id, 0));
        Ok((id, 0))
    }

    fn write<T: Serialize>(&mut self, topic: &str, schema: &'static str, stamp_ns: u64, msg: &T) -> McapResult<()> {
        let (id, _) = self.channel(topic, schema)?;
        let data = serde_json::to_vec(msg).map_err(|e| mcap::McapError::Io(std::io::Error::other(e)))?;
        let sequence = self.channels.get_mut(topic).map_or(0, |c| {
            c.1 += 1;
            c.1
        });
        let header =
            mcap::records::MessageHeader { channel_id: id, sequence, log_time: stamp_ns, publish_time: stamp_ns };
        self.writer.write_to_known_channel(&header, &data)?;
        self.messages += 1;
        self.last_stamp_ns = self.last_stamp_ns.max(stamp_ns);
        Ok(())
    }

    fn write_cloud(&mut self, stamp_ns: u64) -> McapResult<()> {
        self.last_cloud_ns = Some(stamp_ns);
        let points = self.voxels.centres(self.cloud_min_points);
        self.write("/map/points", "foxglove.PointCloud", stamp_ns, &cloud_message(stamp_ns, &points))
    }

    fn record(&mut self, r: Record) -> McapResult<()> {
        match r {
            Record::Grid(g) => self.write("/map/grid", "foxglove.Grid", g.stamp_ns, &grid_message(&g)),
            Record::Scan(s) => self.write("/lrf/scan", "foxglove.LaserScan", s.stamp_ns, &scan_message(&s)),
            Record::Depth(d) => {
                if d.image {
                    let image = depth_image_message(&d, self.depth_image_step);
                    self.write("/rgbd/depth", "foxglove.RawImage", d.stamp_ns, &image)?;
                }
                if let Some(camera) = &d.cloud_camera {
                    self.voxels.integrate_depth(&DepthView { pinhole: d.pinhole, depth_m: &d.depth_m }, camera);
                    if self.cloud.due(d.stamp_ns) {
                        self.write_cloud(d.stamp_ns)?;
                    }
                }
                Ok(())
            }
            Record::Pose { kind, stamp_ns, pose } => {
                if kind == PoseKind::Odometry && !self.odom_written {
                    self.odom_written = true;
                    self.write("/tf", "foxglove.FrameTransform", stamp_ns, &odom_transform(stamp_ns))?;
                }
                self.write(kind.topic(), "foxglove.PoseInFrame", stamp_ns, &pose_message(kind, stamp_ns, &pose))?;
                self.write("/tf", "foxglove.FrameTransform", stamp_ns, &pose_transform(kind, stamp_ns, &pose))
            }
            Record::SensorMount { frame, stamp_ns, mount } => {
                self.write("/tf", "foxglove.FrameTransform", stamp_ns, &mount_transform(frame, stamp_ns, &mount))
            }
            Record::Path { stamp_ns, points_m } => {
                self.write("/navigator/path", "foxglove.SceneUpdate", stamp_ns, &path_message(stamp_ns, &points_m))
            }
            Record::Viewpoints(v) => {
                self.write("/viewpoints", "foxglove.SceneUpdate", v.stamp_ns, &viewpoints_message(&v))
            }
            Record::Tour(t) => self.write("/planner/tour", "foxglove.SceneUpdate", t.stamp_ns, &tour_message(&t)),
            Record::Objects(o) => self.write("/objects", "foxglove.SceneUpdate", o.stamp_ns, &objects_message(&o)),
            Record::Mission(m) => self.write("/mission", "vantage.Mission", m.stamp_ns, &mission_message(&m)),
            Record::Compute(computes) => {
                for c in &computes {
                    self.write(&compute_topic(&c.stage), COMPUTE_SCHEMA, c.stamp_ns, &compute_message(c))?;
                }
                Ok(())
            }
        }
    }

    /// The last point cloud (unless one was just written), then the summary.
    fn finish(mut self) -> McapResult<WriterSummary> {
        if !self.voxels.is_empty() && self.last_cloud_ns != Some(self.last_stamp_ns) {
            self.write_cloud(self.last_stamp_ns)?;
        }
        self.writer.finish()?;
        Ok(WriterSummary { messages: self.messages, voxels: self.voxels.len() })
    }
}

/// Writes every record it receives until the sender is dropped, then finishes the file.
pub fn write_records<W: Write + Seek>(
    w: W,
    config: &RecorderConfig,
    records: impl IntoIterator<Item = Record>,
) -> Result<WriterSummary, mcap::McapError> {
    let mut file = McapFile::new(w, config)?;
    for r in records {
        file.record(r)?;
    }
    file.finish()
}

/// `run.mcap` being written by its own thread, fed through a bounded channel.
#[derive(Debug)]
pub struct McapRecorder {
    sender: Option<Sender<Record>>,
    thread: Option<std::thread::JoinHandle<Result<WriterSummary, RecorderError>>>,
    /// How often a record found the queue full and the tick waited for the writer.
    pub n_waits: u64,
}

impl McapRecorder {
    /// Starts writing `path` (through a temporary file, renamed into place at the end).
    pub fn start(path: &Path, config: &RecorderConfig) -> Result<McapRecorder, RecorderError> {
        let (sender, receiver): (Sender<Record>, Receiver<Record>) = bounded(config.queue_capacity);
        let (path, config) = (path.to_path_buf(), config.clone());
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || {
                let mut summary = WriterSummary::default();
                vantage_record::write_atomic(&path, |w| {
                    summary = write_records(w, &config, receiver.iter()).map_err(std::io::Error::other)?;
                    Ok(())
                })
                .map_err(|e| RecorderError::Write { path: e.path, source: e.cause })?;
                Ok(summary)
            })
            .map_err(|e| RecorderError::Write { path: PathBuf::from(FILE_NAME), source: e })?;
        Ok(McapRecorder { sender: Some(sender), thread: Some(thread), n_waits: 0 })
    }

    /// Queues a record; waits only when the queue is full.
    pub fn send(&mut self, r: Record) -> Result<(), RecorderError> {
        let Some(sender) = &self.sender else { return Err(RecorderError::WriterGone) };
        match sender.try_send(r) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(r)) => {
                self.n_waits += 1;
                sender.send(r).map_err(|_| RecorderError::WriterGone)
            }
            Err(TrySendError::Disconnected(_)) => Err(RecorderError::WriterGone),
        }
    }

    /// Closes the queue, waits for the writer to finish the file, and returns what it wrote.
    pub fn finish(mut self) -> Result<WriterSummary, RecorderError> {
        self.sender = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(RecorderError::WriterPanicked),
            None => Err(RecorderError::WriterGone),
        }
    }
}

#[cfg(test)]
mod tests;
