//! What the node hands over to the writer thread: the messages' content, copied out of shared
//! memory into plain types.

use vantage_geometry::{Pose2, Pose3};
use vantage_robot::Pinhole;
use vantage_vocab::{MissionPhase, ObjectFlags, Termination, ViewpointKind, ViewpointTriggers};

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

impl ObjectMark {
    /// The label of a COCO class id: its name, or "class N" for an id outside the 80.
    pub fn class_label(class_id: u16) -> String {
        vantage_world::coco::class_name(class_id).map_or_else(|| format!("class {class_id}"), str::to_string)
    }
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
