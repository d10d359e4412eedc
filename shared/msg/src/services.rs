//! Every service of the pipeline with its settings: the one place that lists them.
//!
//! A run isolates its services from every other run by an iceoryx2 prefix (see the runtime
//! crate), so the names below are the same in every run.

use crate::*;
use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};
use std::marker::PhantomData;

/// A publish-subscribe service carrying messages of type `T`.
#[derive(Debug)]
pub struct Topic<T: ?Sized> {
    pub name: &'static str,
    /// The topic's wake-up event (`<name>/wake`): every publisher notifies it after each message,
    /// and every subscriber listens on it (see [`Topic::wake_max_listeners`]).
    pub wake: &'static str,
    /// How many messages a subscriber buffers before the oldest is dropped.
    pub subscriber_buffer: usize,
    pub max_subscribers: usize,
    pub max_publishers: usize,
    /// How many messages a subscriber may hold back (lockstep defers messages of the current tick).
    pub max_borrowed: usize,
    /// How many of the last messages a late subscriber receives.
    pub history: usize,
    _payload: PhantomData<fn() -> Box<T>>,
}

impl<T: ?Sized> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T: ?Sized> Copy for Topic<T> {}

impl<T: ?Sized> Topic<T> {
    const fn new(name: &'static str, wake: &'static str, subscriber_buffer: usize, max_subscribers: usize) -> Self {
        Topic {
            name,
            wake,
            subscriber_buffer,
            max_subscribers,
            max_publishers: 2,
            max_borrowed: subscriber_buffer,
            history: 0,
            _payload: PhantomData,
        }
    }

    const fn publishers(mut self, n: usize) -> Self {
        self.max_publishers = n;
        self
    }

    const fn borrowed(mut self, n: usize) -> Self {
        self.max_borrowed = n;
        self
    }

    const fn history(mut self, n: usize) -> Self {
        self.history = n;
        self
    }

    /// A protocol topic (clock, control, acknowledgements, reports): no wake-up event of its own
    /// (the clock and the acknowledgements have [`CLOCK_EVENT`] and [`ACK_EVENT`]).
    const fn no_wake(mut self) -> Self {
        self.wake = "";
        self
    }

    /// The wake-up event's listener limit: one listener per subscriber.
    pub const fn wake_max_listeners(&self) -> usize {
        self.max_subscribers
    }

    /// The wake-up event's notifier limit: one notifier per publisher.
    pub const fn wake_max_notifiers(&self) -> usize {
        self.max_publishers
    }
}

/// A topic named `$name` whose wake-up event is `$name/wake`.
macro_rules! topic {
    ($name:literal, $buffer:expr, $subscribers:expr) => {
        Topic::new($name, concat!($name, "/wake"), $buffer, $subscribers)
    };
}

/// Lockstep and control.
pub const CLOCK: Topic<ClockTick> = topic!("vantage/clock", 16, 32).no_wake();
pub const CONTROL: Topic<Control> = topic!("vantage/control", 8, 8).history(4).no_wake();
pub const ACK: Topic<StageAck> = topic!("vantage/ack", 128, 4).publishers(MAX_STAGES as usize).borrowed(8).no_wake();
/// Each stage's final report, a [`crate::StageReport`] as UTF-8 JSON in a byte slice.
pub const STATS: Topic<[u8]> = topic!("vantage/stats", 64, 4).publishers(MAX_STAGES as usize).borrowed(8).no_wake();

/// Event service the simulator notifies after each tick.
pub const CLOCK_EVENT: &str = "vantage/clock/wake";
/// Event service stages notify after each acknowledgement.
pub const ACK_EVENT: &str = "vantage/ack/wake";

/// The robot.
pub const CMD_VEL: Topic<VelocityCmd> = topic!("vantage/cmd_vel", 16, 8);
pub const ODOMETRY: Topic<Odometry> = topic!("vantage/sim/odometry", 16, 16);
pub const GROUND_TRUTH: Topic<GroundTruthPose> = topic!("vantage/sim/ground_truth", 16, 16);
pub const CONTACT: Topic<ContactEvent> = topic!("vantage/sim/contact", 16, 8);

/// Sensors.
pub const SCAN: Topic<LaserScan> = topic!("vantage/lrf/scan", 8, 8);
pub const DEPTH: Topic<DepthFrame> = topic!("vantage/rgbd/frame", 4, 6);

/// Mapping.
pub const POSE_ESTIMATE: Topic<PoseEstimate> = topic!("vantage/slam/pose", 16, 16);
pub const GRID: Topic<OccupancyGrid> = topic!("vantage/slam/grid", 2, 6);
pub const OBJECTS: Topic<ObjectMap> = topic!("vantage/detector/objects", 4, 8);

/// Planning and navigation.
pub const VIEWPOINTS: Topic<ViewpointSets> = topic!("vantage/viewpoints/sets", 4, 8);
pub const TOUR: Topic<Tour> = topic!("vantage/planner/tour", 4, 8);
pub const MISSION: Topic<MissionState> = topic!("vantage/planner/mission", 16, 8);
pub const PATH: Topic<PlannedPath> = topic!("vantage/navigator/path", 4, 8);
pub const NAV_STATUS: Topic<NavStatus> = topic!("vantage/navigator/status", 16, 8);

/// One row of [`ALL`]: a service, its constant's name and its payload type.
#[derive(Debug, Clone, Copy)]
pub struct ServiceInfo {
    pub name: &'static str,
    /// The constant's name in this module (`SCAN`).
    pub constant: &'static str,
    /// The payload's Rust type (`LaserScan`).
    pub message: &'static str,
    pub payload_bytes: usize,
    /// The service's settings, without its payload type.
    pub settings: Topic<()>,
    /// The payload's iceoryx2 type details (type name, size, alignment).
    pub type_detail: fn() -> TypeDetail,
}

impl<T: ?Sized> Topic<T> {
    /// The same settings without the payload type.
    const fn erased(&self) -> Topic<()> {
        Topic {
            name: self.name,
            wake: self.wake,
            subscriber_buffer: self.subscriber_buffer,
            max_subscribers: self.max_subscribers,
            max_publishers: self.max_publishers,
            max_borrowed: self.max_borrowed,
            history: self.history,
            _payload: PhantomData,
        }
    }
}

macro_rules! service_table {
    ($($topic:ident: $t:ty),* $(,)?) => {
        /// Every fixed-layout publish-subscribe service of the pipeline.
        pub const ALL: &[ServiceInfo] = &[
            $(ServiceInfo {
                name: $topic.name,
                constant: stringify!($topic),
                message: stringify!($t),
                payload_bytes: std::mem::size_of::<$t>(),
                settings: $topic.erased(),
                type_detail: || TypeDetail::new::<$t>(TypeVariant::FixedSize),
            }),*
        ];
    };
}

service_table!(
    CLOCK: ClockTick,
    CONTROL: Control,
    ACK: StageAck,
    CMD_VEL: VelocityCmd,
    ODOMETRY: Odometry,
    GROUND_TRUTH: GroundTruthPose,
    CONTACT: ContactEvent,
    SCAN: LaserScan,
    DEPTH: DepthFrame,
    POSE_ESTIMATE: PoseEstimate,
    GRID: OccupancyGrid,
    OBJECTS: ObjectMap,
    VIEWPOINTS: ViewpointSets,
    TOUR: Tour,
    MISSION: MissionState,
    PATH: PlannedPath,
    NAV_STATUS: NavStatus,
);
