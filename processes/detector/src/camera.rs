//! The pinhole camera and a borrowed view of one depth frame, in the conventions of the `rgbd`
//! process (`vantage_rgbd`'s module documentation is the reference):
//!
//! - the mount frame, the one [`Camera::pose`] places in the map frame: x forward along the
//!   optical axis, y left, z up;
//! - the optical frame of the pixel grid: x right, y down, z forward; a direction
//!   `(x_o, y_o, z_o)` there is `(z_o, -x_o, -y_o)` in the mount frame;
//! - pixel `(u, v)` (column, row from the top-left) is index `v * width + u`, its centre at integer
//!   coordinates, looking along `((u - cx) / fx, (v - cy) / fy, 1)`; depth is z-depth along the
//!   optical axis, 0 where invalid.

use vantage_geometry::Pose3;
use vantage_robot::{Pinhole, mount_to_optical, optical_to_mount};

/// A pinhole camera placed in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// The intrinsics and the depth range.
    pub pinhole: Pinhole,
    /// The mount frame (x forward, y left, z up) in the map frame, as `RgbdConfig::camera_pose`
    /// computes it, from the *estimated* robot pose.
    pub pose: Pose3,
}

/// One depth frame with its instance image, borrowed from wherever it lives (the message, a
/// rendered frame).
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    pub camera: Camera,
    /// Row-major z-depth in metres; 0 where there is no valid measurement.
    pub depth_m: &'a [f32],
    /// Row-major instance ids; 0 for structure and no depth.
    pub instance: &'a [u16],
    /// The COCO class of each instance id (index = id), [`crate::NO_CLASS`] for none: what the
    /// colour image shows. Ids beyond the slice have no class.
    pub instance_class: &'a [u16],
}

/// Why a frame cannot be processed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    #[error("a {width}x{height} frame needs {expected} pixels, got {depth} depths and {instance} instance ids")]
    PixelCount { width: usize, height: usize, expected: usize, depth: usize, instance: usize },
    #[error("invalid intrinsics: fx {fx}, fy {fy} (must be finite and positive)")]
    Intrinsics { fx: f64, fy: f64 },
    #[error("the image is empty ({width}x{height})")]
    Empty { width: usize, height: usize },
}

/// The rotation of a pose as a row-major matrix with its translation: computed once per frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Transform {
    m: [[f64; 3]; 3],
    t: [f64; 3],
}

impl Transform {
    pub(crate) fn new(pose: &Pose3) -> Transform {
        Transform { m: pose.rotation_matrix(), t: pose.translation }
    }

    /// Mount frame to map frame.
    pub(crate) fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let m = &self.m;
        [
            m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2] + self.t[0],
            m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2] + self.t[1],
            m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2] + self.t[2],
        ]
    }

    /// Map frame to mount frame: the transposed rotation.
    pub(crate) fn apply_inverse(&self, p: [f64; 3]) -> [f64; 3] {
        let m = &self.m;
        let d = [p[0] - self.t[0], p[1] - self.t[1], p[2] - self.t[2]];
        [
            m[0][0] * d[0] + m[1][0] * d[1] + m[2][0] * d[2],
            m[0][1] * d[0] + m[1][1] * d[1] + m[2][1] * d[2],
            m[0][2] * d[0] + m[1][2] * d[1] + m[2][2] * d[2],
        ]
    }

    pub(crate) fn origin(&self) -> [f64; 3] {
        self.t
    }
}

impl Camera {
    /// The map-frame point at z-depth `z_m` on the ray through the image point `(u, v)`.
    pub fn back_project(&self, u: f64, v: f64, z_m: f64) -> [f64; 3] {
        self.back_project_with(&Transform::new(&self.pose), u, v, z_m)
    }

    pub(crate) fn back_project_with(&self, tf: &Transform, u: f64, v: f64, z_m: f64) -> [f64; 3] {
        tf.apply(optical_to_mount(self.pinhole.back_project(u, v, z_m)))
    }

    /// The image point `[u, v]` and z-depth of the map-frame point `p`, or `None` when it is not
    /// in front of the camera. The point may fall outside the image.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        self.project_with(&Transform::new(&self.pose), p)
    }

    pub(crate) fn project_with(&self, tf: &Transform, p: [f64; 3]) -> Option<[f64; 3]> {
        self.pinhole.project(mount_to_optical(tf.apply_inverse(p)))
    }

    /// The horizontal distance from the camera to the map-frame point `p`: the distance the
    /// verification disks of the paper (section 5.2) are drawn with.
    pub fn horizontal_distance(&self, p: [f64; 3]) -> f64 {
        (p[0] - self.pose.translation[0]).hypot(p[1] - self.pose.translation[1])
    }
}

impl FrameView<'_> {
    /// Checks that the buffers match the image size and the intrinsics are usable.
    pub fn check(&self) -> Result<(), FrameError> {
        let c = &self.camera.pinhole;
        if c.width == 0 || c.height == 0 {
            return Err(FrameError::Empty { width: c.width, height: c.height });
        }
        let expected = c.width * c.height;
        if self.depth_m.len() != expected || self.instance.len() != expected {
            return Err(FrameError::PixelCount {
                width: c.width,
                height: c.height,
                expected,
                depth: self.depth_m.len(),
                instance: self.instance.len(),
            });
        }
        if !(c.fx.is_finite() && c.fy.is_finite() && c.fx > 0.0 && c.fy > 0.0) {
            return Err(FrameError::Intrinsics { fx: c.fx, fy: c.fy });
        }
        Ok(())
    }

    /// The class of an instance id, if it names one of the 80 classes.
    pub fn class_of(&self, instance: u16) -> Option<u16> {
        if instance == 0 {
            return None;
        }
        self.instance_class
            .get(usize::from(instance))
            .copied()
            .filter(|c| *c != crate::NO_CLASS && usize::from(*c) < vantage_world::coco::N_CLASSES)
    }
}
