//! The runtime every process shares: the iceoryx2 node and its ports, the lockstep stage loop,
//! the clock owner's side of it, stage timing and configuration loading.
//!
//! Architecture invariant: this is the only crate (besides the launcher) that talks to iceoryx2.
//! Algorithm code never sees it: a process's `node.rs` uses [`Stage`] to wait for a tick, take its
//! inputs, call its library's `step`, and publish the result.
//!
//! # The lockstep protocol
//!
//! The simulator owns the clock. For tick `n` it publishes its own outputs (odometry, ground
//! truth), then a [`ClockTick`](vantage_msg::ClockTick) and a wake-up event. Every participant
//! wakes, takes the messages of earlier ticks (and the simulator's messages of tick `n`, which
//! were published before the tick itself), computes, publishes its outputs stamped `n`, and
//! acknowledges. Messages other stages published during tick `n` are held back until tick
//! `n + 1`, so what a stage sees never depends on scheduling. The simulator starts tick `n + 1`
//! when every participant acknowledged tick `n`. So each hop between stages costs one tick of
//! simulated time, and two runs with one seed are identical.
//!
//! In real-time mode the simulator ticks on the wall clock scaled by the real-time factor, nobody
//! waits for anybody, and a stage takes whatever has arrived when it wakes.

mod config;
mod control;
pub mod convert;
mod iox;
pub(crate) mod ports;
mod pose_tracker;
mod stage;
mod stats;

pub use config::{StageArgs, load_config, stream_seed};
pub use control::{RunControl, StageSeen};
pub use iox::{CleanReport, clean_run, cleanup_run, iox_config, launcher_run_prefixes, monotonic_ns, run_files};
pub use ports::{Input, Output};
pub use pose_tracker::PoseTracker;
pub use vantage_record::{WriteError, write_atomic};

/// Direct access to iceoryx2 services for tools that do not follow the clock (the latency
/// harness in `perf/`). Stages use [`Stage`] instead.
pub mod raw {
    pub use crate::iox::node;
    pub use crate::ports::{Svc, loan_default, open_service};
}
pub use stage::{ClockStart, Stage, StageError, Tick};
pub use stats::Histogram;

/// Long runs write what they have this often, simulated seconds: the launcher its report,
/// trajectory, map and semantic map, SLAM its point cloud, so that a run killed at any moment
/// leaves its last checkpoint on disk.
pub const CHECKPOINT_EVERY_S: f64 = 60.0;

/// Ends a stage process's `main`: on error, prints it once, prefixed with the process's name, and
/// exits with status 1 (the launcher then reports the process and stops the run).
pub fn exit_on_error(process: &str, result: anyhow::Result<()>) {
    if let Err(e) = result {
        eprintln!("{process}: {e:#}");
        std::process::exit(1);
    }
}
