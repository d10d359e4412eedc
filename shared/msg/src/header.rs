use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

/// The common header of every message.
///
/// With these fields any subscriber can compute, for one message: the hop latency
/// (its receive time minus `publish_ns`), the publishing stage's compute time
/// (`publish_ns - compute_start_ns`) and the end-to-end latency from the data's origin
/// (its receive time minus `source_ns`). All `_ns` stamps except `stamp_ns` are readings of the
/// machine's monotonic clock (`CLOCK_MONOTONIC`), comparable between processes on one machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::Header/v1")]
#[repr(C)]
pub struct Header {
    /// The simulator tick during which the message was produced.
    pub tick: u64,
    /// Per publisher, starts at 0 and grows by one per message.
    pub sequence: u64,
    /// Simulated time of the data, nanoseconds since the start of the run.
    pub stamp_ns: u64,
    /// Monotonic time at which the oldest input this message was computed from was published
    /// (for a sensor reading: when the simulator published the pose it was taken at).
    pub source_ns: u64,
    /// Monotonic time at which the publishing stage started computing this message.
    pub compute_start_ns: u64,
    /// Monotonic time at which the message was handed to the transport.
    pub publish_ns: u64,
    /// The launch-file index of the publishing process ([`SIM_STAGE_ID`] for the simulator).
    pub stage_id: u32,
    pub reserved: u32,
}

/// The stage id of the simulator, which owns the clock.
pub const SIM_STAGE_ID: u32 = 0;
/// The stage id the launcher uses for its own recorder.
pub const LAUNCHER_STAGE_ID: u32 = 63;
/// Stage ids are below this bound, so that a set of stages fits a `u64` mask.
pub const MAX_STAGES: u32 = 64;

/// Implemented by every message: access to its header.
pub trait Message {
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

/// A planar pose in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::Pose2/v1")]
#[repr(C)]
pub struct Pose2Msg {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

/// Implements [`Message`] for types whose first field is `header: Header`.
macro_rules! impl_message {
    ($($t:ty),* $(,)?) => {
        $(impl $crate::Message for $t {
            fn header(&self) -> &$crate::Header { &self.header }
            fn header_mut(&mut self) -> &mut $crate::Header { &mut self.header }
        })*
    };
}
pub(crate) use impl_message;
