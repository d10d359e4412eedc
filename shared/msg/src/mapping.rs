//! What SLAM and the detector produce: the pose estimate, the occupancy grid, the object map.

use crate::header::{Header, Pose2Msg, impl_message};
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use vantage_vocab::{ObjectFlags, PoseSource, UnknownBits, UnknownCode};

#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::PoseEstimate/v1")]
#[repr(C)]
pub struct PoseEstimate {
    pub header: Header,
    pub pose: Pose2Msg,
    /// Row-major 3x3 covariance of (x, y, yaw).
    pub covariance: [f64; 9],
    /// A [`PoseSource`] code.
    pub source: u8,
    pub reserved: [u8; 7],
}

impl PoseEstimate {
    /// The `source` field as a [`PoseSource`].
    pub fn source(&self) -> Result<PoseSource, UnknownCode> {
        PoseSource::try_from(self.source)
    }
}

/// The most cells a grid can carry: 2000 x 2000, a 100 m x 100 m building at 0.05 m (4 MB; a
/// publisher writes and a subscriber reads only the `width x height` cells in use).
pub const MAX_GRID_CELLS: usize = 2000 * 2000;

/// The most cells a grid can have on its longer side: the side of [`MAX_GRID_CELLS`]' square.
pub const MAX_GRID_SIDE_CELLS: usize = 2000;

/// Cell values of an [`OccupancyGrid`], as in ROS: -1 unknown, 0 free ... 100 occupied.
pub const CELL_UNKNOWN: i8 = -1;

/// The 2D occupancy grid. Cells are row-major from the bottom-left: cell `(col, row)` covers
/// `[origin_x_m + col * resolution_m, +resolution_m) x [origin_y_m + row * resolution_m, ...)`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::OccupancyGrid/v1")]
#[repr(C)]
pub struct OccupancyGrid {
    pub header: Header,
    pub resolution_m: f64,
    pub origin_x_m: f64,
    pub origin_y_m: f64,
    pub width: u32,
    pub height: u32,
    /// Grows by one whenever the content changes.
    pub version: u64,
    /// Known free area in square metres.
    pub free_area_m2: f64,
    pub cells: [i8; MAX_GRID_CELLS],
}

impl OccupancyGrid {
    pub fn n_cells(&self) -> usize {
        (self.width as usize * self.height as usize).min(MAX_GRID_CELLS)
    }

    pub fn cells(&self) -> &[i8] {
        &self.cells[..self.n_cells()]
    }
}

/// The most objects an object map can carry.
pub const MAX_OBJECTS: usize = 256;

/// One fused object of the semantic map.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::MapObject/v2")]
#[repr(C)]
pub struct MapObject {
    pub id: u32,
    /// COCO class id, 0..80.
    pub class_id: u16,
    /// [`ObjectFlags`] bits.
    pub flags: u16,
    pub position_m: [f64; 3],
    pub best_confidence: f32,
    pub first_confidence: f32,
    pub n_observations: u32,
    /// The bearing (map frame, radians) from the object to the camera of its most confident
    /// observation: the object is in sight from that side.
    pub seen_from_rad: f32,
    pub first_seen_ns: u64,
    /// Simulated time of verification, 0 while unverified.
    pub verified_ns: u64,
}

impl MapObject {
    /// The `flags` field as [`ObjectFlags`].
    pub fn flags(&self) -> Result<ObjectFlags, UnknownBits> {
        ObjectFlags::try_from(self.flags)
    }
}

/// The detector's fused object map.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::ObjectMap/v2")]
#[repr(C)]
pub struct ObjectMap {
    pub header: Header,
    pub n_objects: u32,
    pub reserved: u32,
    /// Grows by one whenever the content changes.
    pub version: u64,
    pub objects: [MapObject; MAX_OBJECTS],
}

impl ObjectMap {
    pub fn objects(&self) -> &[MapObject] {
        &self.objects[..(self.n_objects as usize).min(MAX_OBJECTS)]
    }
}

impl Default for ObjectMap {
    fn default() -> Self {
        ObjectMap {
            header: Header::default(),
            n_objects: 0,
            reserved: 0,
            version: 0,
            objects: [MapObject::default(); MAX_OBJECTS],
        }
    }
}

impl_message!(PoseEstimate, OccupancyGrid, ObjectMap);
