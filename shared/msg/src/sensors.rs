//! Sensor readings: the laser scan and the RGB-D frame.

use crate::header::{Header, impl_message};
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

/// The most beams a scan can carry.
pub const MAX_BEAMS: usize = 2048;

/// A planar laser scan, beams counter-clockwise from `angle_min_rad` in the sensor frame, whose
/// origin is `mount_x_m` ahead of the robot's centre and `mount_z_m` above the floor.
///
/// A beam that saw nothing within `range_max_m` holds `f32::INFINITY` ("no return"); any other
/// value outside `[range_min_m, range_max_m]` is invalid and must be ignored by consumers.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::LaserScan/v1")]
#[repr(C)]
pub struct LaserScan {
    pub header: Header,
    pub angle_min_rad: f32,
    pub angle_increment_rad: f32,
    pub range_min_m: f32,
    pub range_max_m: f32,
    pub mount_x_m: f32,
    pub mount_z_m: f32,
    /// The number of valid entries of `ranges_m`.
    pub n_beams: u32,
    pub reserved: u32,
    pub ranges_m: [f32; MAX_BEAMS],
}

impl LaserScan {
    /// The valid beams.
    pub fn ranges(&self) -> &[f32] {
        &self.ranges_m[..(self.n_beams as usize).min(MAX_BEAMS)]
    }
}

impl Default for LaserScan {
    fn default() -> Self {
        LaserScan {
            header: Header::default(),
            angle_min_rad: 0.0,
            angle_increment_rad: 0.0,
            range_min_m: 0.0,
            range_max_m: 0.0,
            mount_x_m: 0.0,
            mount_z_m: 0.0,
            n_beams: 0,
            reserved: 0,
            ranges_m: [0.0; MAX_BEAMS],
        }
    }
}

/// The most pixels a depth frame can carry (320 x 240).
pub const MAX_PIXELS: usize = 320 * 240;

/// The most object instances a frame can name (instance ids `1..MAX_INSTANCES`).
pub const MAX_INSTANCES: usize = 1024;

/// `DepthFrame::instance_class` of an instance id that names no object.
pub const NO_CLASS: u16 = u16::MAX;

/// An RGB-D frame reduced to what the pipeline uses: metric depth and, per pixel, the id of the
/// object instance seen there (the simulator's stand-in for the colour image that a detector
/// would read).
///
/// Pixels are row-major from the top-left. `depth_m` is the z-depth along the optical axis;
/// 0.0 means no valid depth (nothing within `[range_min_m, range_max_m]`). `instance` is 0 for
/// structure (walls, floor, furniture) and for no hit, `i + 1` for object `i` of the environment.
/// The optical frame is x right, y down, z forward; the camera is mounted `mount_x_m` ahead of the
/// robot's centre, `mount_z_m` above the floor, pitched down by `tilt_down_rad`. Consumers combine
/// this mount with their own estimate of the robot's pose at `header.stamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::DepthFrame/v1")]
#[repr(C)]
pub struct DepthFrame {
    pub header: Header,
    pub width: u32,
    pub height: u32,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub range_min_m: f32,
    pub range_max_m: f32,
    pub mount_x_m: f32,
    pub mount_z_m: f32,
    pub tilt_down_rad: f32,
    pub reserved: u32,
    pub depth_m: [f32; MAX_PIXELS],
    pub instance: [u16; MAX_PIXELS],
    pub instance_class: [u16; MAX_INSTANCES],
}

impl DepthFrame {
    pub fn n_pixels(&self) -> usize {
        (self.width as usize * self.height as usize).min(MAX_PIXELS)
    }

    pub fn depths(&self) -> &[f32] {
        &self.depth_m[..self.n_pixels()]
    }

    pub fn instances(&self) -> &[u16] {
        &self.instance[..self.n_pixels()]
    }

    /// The class of an instance id, if it names an object.
    pub fn class_of(&self, instance: u16) -> Option<u16> {
        self.instance_class.get(usize::from(instance)).copied().filter(|c| *c != NO_CLASS && instance != 0)
    }
}

impl_message!(LaserScan, DepthFrame);
