//! The robot's body: commands, odometry, ground truth and contacts.

use crate::header::{Header, Pose2Msg, impl_message};
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

/// A differential-drive velocity command and the camera head's tilt. The simulator clamps both
/// to the robot's limits (`robot.camera.head`; a fixed camera keeps its tilt).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::VelocityCmd/v2")]
#[repr(C)]
pub struct VelocityCmd {
    pub header: Header,
    pub linear_mps: f64,
    pub angular_radps: f64,
    /// Where the head is to tilt (radians below the horizontal), when `head` is 1; with 0 the
    /// head goes to its rest tilt (`robot.camera.tilt_down_deg`).
    pub head_tilt_down_rad: f64,
    pub head: u8,
    pub reserved: [u8; 7],
}

/// The robot's pose integrated from its (noisy) wheel odometry, in the odometry frame, which
/// coincides with the map frame at the start of the run.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::Odometry/v2")]
#[repr(C)]
pub struct Odometry {
    pub header: Header,
    pub pose: Pose2Msg,
    /// Measured forward and angular velocity.
    pub linear_mps: f64,
    pub angular_radps: f64,
    /// The camera head's tilt from its joint encoder (radians below the horizontal).
    pub head_tilt_down_rad: f64,
}

/// The true pose of the robot. Only the sensors and the evaluator may read it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::GroundTruthPose/v2")]
#[repr(C)]
pub struct GroundTruthPose {
    pub header: Header,
    pub pose: Pose2Msg,
    pub linear_mps: f64,
    pub angular_radps: f64,
    /// The camera head's true tilt (radians below the horizontal): the camera renders at it.
    pub head_tilt_down_rad: f64,
    /// Collisions since the start of the run.
    pub collisions_total: u32,
    /// 1 while the robot touches an obstacle.
    pub in_contact: u8,
    pub reserved: [u8; 3],
}

/// Published once per new collision (the start of a contact with a wall, furniture or object).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::ContactEvent/v1")]
#[repr(C)]
pub struct ContactEvent {
    pub header: Header,
    pub pose: Pose2Msg,
    pub collisions_total: u32,
    pub reserved: u32,
}

impl_message!(VelocityCmd, Odometry, GroundTruthPose, ContactEvent);
