//! `report.json` and the atomic writing of every output file.

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use vantage_msg::{LatencySummary, StageReport};

/// Writes `content` to `path` through a temporary file in the same folder and a rename, so that
/// a reader never sees half a file and an earlier version survives a crash.
pub fn write_atomic(path: &Path, content: &[u8]) -> anyhow::Result<()> {
    let file_name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let tmp = path.with_file_name(format!(".{file_name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, content).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .map_err(|e| anyhow::anyhow!("cannot rename {} to {}: {e}", tmp.display(), path.display()))
}

/// Percentiles in microseconds.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct LatencyUs {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl From<LatencySummary> for LatencyUs {
    fn from(s: LatencySummary) -> Self {
        LatencyUs {
            count: s.count,
            p50_us: s.p50_ns as f64 * 1e-3,
            p99_us: s.p99_ns as f64 * 1e-3,
            max_us: s.max_ns as f64 * 1e-3,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct ProcessEntry {
    pub name: String,
    pub stage_id: u32,
    pub command: Vec<String>,
    pub pid: u32,
    /// "exit 0", "exit 3", "signal 9", or "running" if it had to be killed and did not exit.
    pub exit_status: String,
    pub log: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct InputEntry {
    pub service: String,
    pub received: u64,
    pub hop_latency: LatencyUs,
    pub end_to_end_latency: LatencyUs,
}

#[derive(Debug, Clone, Serialize)]
pub struct OutputEntry {
    pub service: String,
    pub published: u64,
    pub compute_time: LatencyUs,
}

#[derive(Debug, Clone, Serialize)]
pub struct StageEntry {
    pub name: String,
    pub ticks: u64,
    /// Wall time per tick, from wake-up to acknowledgement.
    pub tick_compute: LatencyUs,
    pub inputs: Vec<InputEntry>,
    pub outputs: Vec<OutputEntry>,
    pub extra: BTreeMap<String, f64>,
}

impl From<&StageReport> for StageEntry {
    fn from(r: &StageReport) -> Self {
        StageEntry {
            name: r.stage.clone(),
            ticks: r.ticks,
            tick_compute: r.tick_compute.into(),
            inputs: r
                .inputs
                .iter()
                .map(|i| InputEntry {
                    service: i.service.clone(),
                    received: i.received,
                    hop_latency: i.hop_latency.into(),
                    end_to_end_latency: i.end_to_end_latency.into(),
                })
                .collect(),
            outputs: r
                .outputs
                .iter()
                .map(|o| OutputEntry {
                    service: o.service.clone(),
                    published: o.published,
                    compute_time: o.compute_time.into(),
                })
                .collect(),
            extra: r.extra.iter().cloned().collect(),
        }
    }
}

/// The whole `report.json`.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// The `--env` argument: a built-in name or a file.
    pub environment: String,
    /// The environment's own name.
    pub environment_name: String,
    pub pipeline: String,
    /// The planner's strategy, when the pipeline has a planner.
    pub strategy: Option<String>,
    pub seed: u64,
    pub clock: String,
    /// The iceoryx2 prefix of the run's services and shared-memory files.
    pub run_prefix: String,
    pub real_time_factor: Option<f64>,
    /// "ok" or "failed".
    pub status: String,
    pub error: Option<String>,
    /// "mission_done", "time_limit", "interrupted", "process_failed".
    pub termination: String,
    pub completed: bool,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub speedup: f64,
    pub ticks: u64,
    pub distance_m: f64,
    pub collisions: u32,
    pub processes: Vec<ProcessEntry>,
    /// Messages published per service, summed over the publishers' reports.
    pub messages: BTreeMap<String, u64>,
    pub stages: Vec<StageEntry>,
    /// Stages that sent no final report (they died or were killed).
    pub missing_stage_reports: Vec<String>,
    /// Sections that later stages add (slam, objects, coverage, ...), by name.
    #[serde(flatten)]
    pub sections: BTreeMap<String, serde_json::Value>,
}

/// Sums the published counts of every stage's outputs by service.
pub fn message_counts(reports: &[StageReport]) -> BTreeMap<String, u64> {
    let mut counts = BTreeMap::new();
    for r in reports {
        for o in &r.outputs {
            *counts.entry(o.service.clone()).or_insert(0) += o.published;
        }
    }
    counts
}
