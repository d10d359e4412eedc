//! The lockstep protocol: the simulator's clock, the launcher's control commands and the stages'
//! acknowledgements.

use crate::header::{Header, impl_message};
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use vantage_vocab::{StopReason, UnknownCode};

/// How the simulated clock advances.
pub mod clock_mode {
    /// A tick starts only when every participant acknowledged the previous one.
    pub const LOCKSTEP: u8 = 0;
    /// Ticks follow the wall clock scaled by the real-time factor; nobody waits.
    pub const REALTIME: u8 = 1;
}

/// One tick of simulated time, published by the simulator after its own outputs of that tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::ClockTick/v1")]
#[repr(C)]
pub struct ClockTick {
    pub header: Header,
    /// Simulated time at this tick, nanoseconds since the start of the run.
    pub sim_time_ns: u64,
    pub tick_period_ns: u64,
    /// One of [`clock_mode`].
    pub mode: u8,
    /// 1 on the last tick of a run: stages finish it, report and exit.
    pub shutdown: u8,
    pub reserved: [u8; 6],
}

/// Commands from the launcher.
pub mod control_command {
    /// Start ticking; `participants_mask` says whose acknowledgements the clock waits for.
    pub const START: u32 = 1;
    /// Stop the run: the simulator publishes a last tick with `shutdown = 1`.
    pub const STOP: u32 = 2;
}

#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::Control/v1")]
#[repr(C)]
pub struct Control {
    pub header: Header,
    /// One of [`control_command`].
    pub command: u32,
    /// A [`StopReason`] code for a stop.
    pub reason: u32,
    /// Bit `i` set: the stage with id `i` takes part in the lockstep.
    pub participants_mask: u64,
    /// Clock mode and real-time factor for a start.
    pub mode: u8,
    pub reserved: [u8; 7],
    pub real_time_factor: f64,
}

impl Control {
    /// The `reason` field as a [`StopReason`].
    pub fn reason(&self) -> Result<StopReason, UnknownCode> {
        StopReason::try_from(self.reason)
    }
}

/// What a [`StageAck`] acknowledges.
pub mod ack_kind {
    /// The stage created its ports and waits for the first tick.
    pub const READY: u32 = 1;
    /// The stage finished the tick in `header.tick` and published everything of it.
    pub const TICK_DONE: u32 = 2;
    /// The stage finished the shutdown tick and is exiting.
    pub const EXITING: u32 = 3;
}

#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, PlacementDefault)]
#[type_name("vantage::msg::StageAck/v1")]
#[repr(C)]
pub struct StageAck {
    pub header: Header,
    /// One of [`ack_kind`].
    pub kind: u32,
    pub pid: u32,
    /// Wall time the stage spent on this tick, from wake-up to acknowledgement.
    pub compute_ns: u64,
    /// The stage's name, zero-padded UTF-8.
    pub stage_name: [u8; 32],
}

impl_message!(ClockTick, Control, StageAck);
