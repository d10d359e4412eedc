//! The recorder: what a run did, as `run.mcap` for Foxglove.
//!
//! The process's node copies what is due out of shared memory into [`Record`]s, chosen by a
//! [`Schedule`] on the messages' simulated stamps, and hands them to a [`McapRecorder`], whose
//! writer thread converts them into Foxglove messages (JSON with JSON Schema), builds the point
//! cloud and writes the file. So the recorder's tick never waits for serialisation,
//! compression or the disk, and the file depends only on the messages: every message's log and
//! publish time is its simulated stamp.
//!
//! With `live_port` set, the writer thread also serves every message it writes to Foxglove
//! clients over WebSocket ([`LiveView`]).
//!
//! Architecture invariant: no iceoryx2 and no wall clock here (the per-tick compute times the
//! recorder writes are measured by the stages and arrive as data).

mod convert;
mod file;
pub mod foxglove;
mod live;
mod records;
mod schedule;

pub use convert::*;
pub use file::{CHANNELS, COMPUTE_SCHEMA, McapRecorder, WriterSummary, write_records};
pub use live::{LiveView, LiveViewError};
pub use records::*;
pub use schedule::{Every, Schedule, compute_records};

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The file a run's recording goes to, in the run's output folder.
pub const FILE_NAME: &str = "run.mcap";

/// The recorder's configuration (`[process.config]` of `recorder`). Rates are in simulated time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecorderConfig {
    /// The grid is written when its version changed, at most this often (seconds).
    pub grid_every_s: f64,
    /// Laser scans written per second.
    pub scan_hz: f64,
    /// Depth images written per second.
    pub depth_image_hz: f64,
    /// The depth image keeps every `depth_image_step`-th pixel in each direction.
    pub depth_image_step: usize,
    /// Poses and their frames written per second (each of estimate, ground truth, odometry).
    pub pose_hz: f64,
    /// Depth frames per second added to the point cloud's voxels.
    pub cloud_frames_hz: f64,
    /// The point cloud is written this often (seconds), and once more at the end.
    pub cloud_every_s: f64,
    /// The point cloud's voxel edge.
    pub voxel_size_m: f64,
    /// Every `cloud_pixel_step`-th depth pixel in each direction goes into the voxels.
    pub cloud_pixel_step: usize,
    /// A voxel is drawn once this many points fell into it.
    pub cloud_min_points: u32,
    /// Records waiting for the writer thread; the tick waits only when all are taken. At most
    /// [`MAX_QUEUE_CAPACITY`]: the queue's slots are allocated when it is made.
    pub queue_capacity: usize,
    /// The zstd level of the file's chunks (0: zstd's default).
    pub compression_level: u32,
    /// Record each stage's per-tick compute time (wall time: the one part of the file that
    /// differs between two lockstep runs).
    pub compute_times: bool,
    /// Serve the recording's channels over the Foxglove WebSocket protocol on this port while
    /// the run goes (`vantage run --foxglove [PORT]`; 0: a port the system picks). None: no
    /// live view.
    pub live_port: Option<u16>,
    /// The address the live view listens on: this machine only by default; `0.0.0.0` for every
    /// network interface (for a viewer on another machine).
    pub live_host: String,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        RecorderConfig {
            grid_every_s: 2.0,
            scan_hz: 2.0,
            depth_image_hz: 1.0,
            depth_image_step: 2,
            pose_hz: 10.0,
            cloud_frames_hz: 2.0,
            cloud_every_s: 10.0,
            voxel_size_m: 0.1,
            cloud_pixel_step: 4,
            cloud_min_points: 3,
            queue_capacity: 1024,
            compression_level: 0,
            compute_times: true,
            live_port: None,
            live_host: "127.0.0.1".into(),
        }
    }
}

/// The largest `queue_capacity`.
pub const MAX_QUEUE_CAPACITY: usize = 1 << 16;

#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error("recorder.{field}: {message}")]
    Invalid { field: &'static str, message: String },
    #[error("{}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("the writer thread stopped early (see its error at the end of the run)")]
    WriterGone,
    #[error("the writer thread panicked")]
    WriterPanicked,
}

impl RecorderConfig {
    pub fn validate(&self) -> Result<(), RecorderError> {
        let invalid = |field: &'static str, message: String| Err(RecorderError::Invalid { field, message });
        for (field, v) in [
            ("grid_every_s", self.grid_every_s),
            ("scan_hz", self.scan_hz),
            ("depth_image_hz", self.depth_image_hz),
            ("pose_hz", self.pose_hz),
            ("cloud_frames_hz", self.cloud_frames_hz),
            ("cloud_every_s", self.cloud_every_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return invalid(field, format!("must be finite and >= 0 (0: never), got {v}"));
            }
        }
        if !(self.voxel_size_m.is_finite() && self.voxel_size_m >= 0.01) {
            return invalid("voxel_size_m", format!("must be at least 0.01, got {}", self.voxel_size_m));
        }
        for (field, v) in [
            ("depth_image_step", self.depth_image_step),
            ("cloud_pixel_step", self.cloud_pixel_step),
            ("queue_capacity", self.queue_capacity),
        ] {
            if v == 0 {
                return invalid(field, "must be at least 1".into());
            }
        }
        if self.live_port.is_some() && self.live_host.trim().is_empty() {
            return invalid("live_host", "must be an address to listen on, e.g. 127.0.0.1".into());
        }
        if self.queue_capacity > MAX_QUEUE_CAPACITY {
            return invalid(
                "queue_capacity",
                format!("must be at most {MAX_QUEUE_CAPACITY}, got {}", self.queue_capacity),
            );
        }
        if self.compression_level > 22 {
            return invalid("compression_level", format!("must be at most 22, got {}", self.compression_level));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
