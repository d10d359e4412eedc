//! The robot's body: commands, odometry, ground truth and contacts.

use crate::header::{Header, Pose2Msg, impl_message};
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

/// A differential-drive velocity command. The simulator clamps it to the robot's limits.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::VelocityCmd/v1")]
#[repr(C)]
pub struct VelocityCmd {
    pub header: Header,
    pub linear_mps: f64,
    pub angular_radps: f64,
}

/// The robot's pose integrated from its (noisy) wheel odometry, in the odometry frame, which
/// coincides with the map frame at the start of the run.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::Odometry/v1")]
#[repr(C)]
pub struct Odometry {
    pub header: Header,
    pub pose: Pose2Msg,
    /// Measured forward and angular velocity.
    pub linear_mps: f64,
    pub angular_radps: f64,
}

/// The true pose of the robot. Only the sensors and the evaluator may read it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::GroundTruthPose/v1")]
#[repr(C)]
pub struct GroundTruthPose {
    pub header: Header,
    pub pose: Pose2Msg,
    pub linear_mps: f64,
    pub angular_radps: f64,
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
