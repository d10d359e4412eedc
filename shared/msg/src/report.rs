//! The final report each stage publishes on [`crate::services::STATS`], bincode-encoded: the one
//! variable-length message of the pipeline.

use serde::{Deserialize, Serialize};

/// Percentiles and the mean of a latency distribution, nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LatencySummary {
    pub count: u64,
    /// The mean: with `count`, the total time (a stage's share of a run).
    pub mean_ns: u64,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub max_ns: u64,
}

/// What one stage received on one service.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct InputReport {
    pub service: String,
    pub received: u64,
    /// Receive time minus the publisher's `publish_ns`.
    pub hop_latency: LatencySummary,
    /// Receive time minus the message's `source_ns`.
    pub end_to_end_latency: LatencySummary,
}

/// What one stage published on one service.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OutputReport {
    pub service: String,
    pub published: u64,
    /// `publish_ns - compute_start_ns` of its messages.
    pub compute_time: LatencySummary,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StageReport {
    pub stage: String,
    pub stage_id: u32,
    pub pid: u32,
    pub ticks: u64,
    /// Wall time per tick from wake-up to acknowledgement.
    pub tick_compute: LatencySummary,
    pub inputs: Vec<InputReport>,
    pub outputs: Vec<OutputReport>,
    /// Stage-specific figures (e.g. ray-casting time per scan), name and value.
    pub extra: Vec<(String, f64)>,
}

impl StageReport {
    pub fn encode(&self) -> Vec<u8> {
        bincode::serde::encode_to_vec(self, bincode::config::standard()).unwrap_or_default()
    }

    pub fn decode(bytes: &[u8]) -> Result<StageReport, String> {
        bincode::serde::decode_from_slice(bytes, bincode::config::standard())
            .map(|(r, _)| r)
            .map_err(|e| format!("malformed stage report: {e}"))
    }
}
