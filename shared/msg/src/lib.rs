//! The message contract of the vantage pipeline: every inter-process message type and every
//! service name, and nothing else.
//!
//! Every message is a `#[repr(C)]` plain-data type (fixed arrays plus a length, no heap types)
//! deriving iceoryx2's `ZeroCopySend` with a stable `type_name`, so a process built elsewhere can
//! open the same service. Every message starts with a [`Header`]. Large messages (the depth frame,
//! the occupancy grid) derive `PlacementDefault` so that a publisher can initialise them in
//! shared memory without building them on the stack first.
//!
//! Codes and bit sets (phases, states, kinds, terminations, triggers, flags) are defined once, in
//! `vantage-vocab`, and re-exported here; the messages carry them as raw integers, and each such
//! field has a typed accessor of the same name (`MissionState::phase()`).
//!
//! Units are in the field names (`_m`, `_rad`, `_ns`, `_mps`). Poses are in the map frame (x, y
//! in metres, yaw in radians counter-clockwise from +x).
//!
//! Architecture invariant: this crate knows nothing about how messages are transported (no
//! nodes, no ports) and nothing about the algorithms that fill them.

mod clock;
pub mod contract;
mod header;
mod mapping;
mod planning;
mod robot;
mod sensors;
pub mod services;

pub use clock::*;
pub use header::*;
pub use mapping::*;
pub use planning::*;
pub use robot::*;
pub use sensors::*;
pub use services::Topic;
pub use vantage_vocab::{
    MissionPhase, NavState, ObjectFlags, PoseSource, StopReason, Termination, UnknownBits, UnknownCode, ViewpointKind,
    ViewpointTriggers,
};

/// Re-exported so that users of this crate can name the traits the messages implement.
pub use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

/// Copies `text` into a fixed, zero-padded byte array, cutting it at the array's length.
pub fn fixed_str<const N: usize>(text: &str) -> [u8; N] {
    let mut out = [0u8; N];
    let n = text.len().min(N);
    out[..n].copy_from_slice(&text.as_bytes()[..n]);
    out
}

/// Reads a zero-padded byte array written by [`fixed_str`].
pub fn read_fixed_str(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    std::str::from_utf8(&bytes[..end]).unwrap_or("<invalid utf-8>")
}

mod report;
pub use report::*;

#[cfg(test)]
mod tests;
