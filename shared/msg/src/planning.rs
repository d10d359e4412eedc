//! What the viewpoint generator, the planner, the navigator (and the test driver) produce.

use crate::header::{Header, Pose2Msg, impl_message};
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use vantage_vocab::{MissionPhase, NavState, Termination, UnknownBits, UnknownCode, ViewpointKind, ViewpointTriggers};

/// The most views (heading and tilt) a viewpoint can ask for, and the most objects it can
/// verify: a coverage viewpoint looks straight and up in up to 8 sectors.
pub const MAX_VIEWPOINT_HEADINGS: usize = 16;

#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::Viewpoint/v2")]
#[repr(C)]
pub struct Viewpoint {
    /// Stable while the viewpoint exists; new viewpoints get new ids.
    pub id: u32,
    /// A [`ViewpointKind`] code.
    pub kind: u8,
    pub n_headings: u8,
    pub n_objects: u8,
    pub reserved: u8,
    pub x_m: f64,
    pub y_m: f64,
    /// The views the robot takes at the viewpoint to see its targets or objects, in order:
    /// the heading it turns to and the head's tilt there (radians below the horizontal; a
    /// heading may come twice, with two tilts).
    pub headings_rad: [f32; MAX_VIEWPOINT_HEADINGS],
    pub tilts_down_rad: [f32; MAX_VIEWPOINT_HEADINGS],
    /// For a verification viewpoint: the ids of the objects it verifies.
    pub object_ids: [u32; MAX_VIEWPOINT_HEADINGS],
    /// For a coverage viewpoint: how many targets it covers.
    pub n_targets: u32,
    pub reserved2: u32,
}

impl Viewpoint {
    /// The `kind` field as a [`ViewpointKind`].
    pub fn kind(&self) -> Result<ViewpointKind, UnknownCode> {
        ViewpointKind::try_from(self.kind)
    }
}

/// The most viewpoints of all kinds in one set message.
pub const MAX_VIEWPOINTS: usize = 512;

#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::ViewpointSets/v2")]
#[repr(C)]
pub struct ViewpointSets {
    pub header: Header,
    /// The [`ViewpointTriggers`] bits that caused this publication.
    pub triggers: u32,
    pub n_viewpoints: u32,
    /// Grows by one per change of any set.
    pub version: u64,
    pub exploration_complete: u8,
    pub coverage_complete: u8,
    pub verification_complete: u8,
    pub reserved: [u8; 5],
    /// The current coverage targets: covered by the camera so far; coverable (all but the
    /// uncoverable ones, so covered / coverable is the share covered); uncoverable (not covered
    /// and found out of every viewpoint's sight).
    pub n_targets_covered: u32,
    pub n_targets_coverable: u32,
    pub n_targets_uncoverable: u32,
    /// Low-confidence objects still to verify that the last V_v generation found no reachable
    /// viewpoint for.
    pub n_objects_unverifiable: u32,
    pub viewpoints: [Viewpoint; MAX_VIEWPOINTS],
}

impl ViewpointSets {
    pub fn viewpoints(&self) -> &[Viewpoint] {
        &self.viewpoints[..(self.n_viewpoints as usize).min(MAX_VIEWPOINTS)]
    }

    /// The `triggers` field as [`ViewpointTriggers`].
    pub fn triggers(&self) -> Result<ViewpointTriggers, UnknownBits> {
        ViewpointTriggers::try_from(self.triggers)
    }
}

/// The planner's tour over the current viewpoints and its first element, the target.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::Tour/v2")]
#[repr(C)]
pub struct Tour {
    pub header: Header,
    pub n_stops: u32,
    /// 1 when `target` is valid.
    pub has_target: u8,
    pub reserved: [u8; 3],
    /// Grows by one per new target; the navigator reports against it.
    pub target_seq: u64,
    pub target: Viewpoint,
    /// Path length of the tour over the map, metres.
    pub length_m: f64,
    pub stops: [Viewpoint; MAX_VIEWPOINTS],
}

/// The mission's state, published by the planner (or the test driver) every tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::MissionState/v2")]
#[repr(C)]
pub struct MissionState {
    pub header: Header,
    /// A [`MissionPhase`] code.
    pub phase: u8,
    /// 1 once the mission is over; the launcher then stops the run.
    pub done: u8,
    /// 1 when it ended because everything was done.
    pub completed: u8,
    pub reserved: u8,
    /// A [`Termination`] code.
    pub termination: u32,
    pub n_replans: u32,
    /// Targets (viewpoints or waypoints) reached so far, by kind: exploration, coverage,
    /// verification, route waypoint.
    pub n_reached: [u32; 4],
    pub n_dropped: u32,
    /// Tour re-solves by trigger: target reached, a viewpoint set changed, target dropped,
    /// periodic retry without a target.
    pub n_replans_by_trigger: [u32; 4],
    /// Targets that left the viewpoint sets before the robot reached them, by kind: a frontier
    /// the laser closed or that moved on, a coverage viewpoint whose targets the camera saw on
    /// the way or that a new generation replaced, a verification viewpoint whose objects got
    /// verified on the way.
    pub n_left: [u32; 3],
    pub reserved2: u32,
}

impl MissionState {
    /// The `phase` field as a [`MissionPhase`].
    pub fn phase(&self) -> Result<MissionPhase, UnknownCode> {
        MissionPhase::try_from(self.phase)
    }

    /// The `termination` field as a [`Termination`].
    pub fn termination(&self) -> Result<Termination, UnknownCode> {
        Termination::try_from(self.termination)
    }
}

/// The most points of a path.
pub const MAX_PATH_POINTS: usize = 2048;

/// The navigator's current path to the target.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::PlannedPath/v1")]
#[repr(C)]
pub struct PlannedPath {
    pub header: Header,
    /// The `Tour::target_seq` this path leads to.
    pub target_seq: u64,
    pub n_points: u32,
    pub reserved: u32,
    pub length_m: f64,
    pub points: [[f32; 2]; MAX_PATH_POINTS],
}

impl PlannedPath {
    pub fn points(&self) -> &[[f32; 2]] {
        &self.points[..(self.n_points as usize).min(MAX_PATH_POINTS)]
    }
}

/// The navigator's report on the current target.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::NavStatus/v1")]
#[repr(C)]
pub struct NavStatus {
    pub header: Header,
    pub target_seq: u64,
    /// A [`NavState`] code.
    pub state: u8,
    pub reserved: [u8; 7],
    pub pose: Pose2Msg,
    pub n_replans: u32,
    pub reserved2: u32,
}

impl NavStatus {
    /// The `state` field as a [`NavState`].
    pub fn state(&self) -> Result<NavState, UnknownCode> {
        NavState::try_from(self.state)
    }
}

impl_message!(ViewpointSets, Tour, MissionState, PlannedPath, NavStatus);
