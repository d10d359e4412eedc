//! The final report each stage publishes on [`crate::services::STATS`]: the one variable-length
//! message of the pipeline, as UTF-8 JSON so that a stage in any language can write it (the
//! contract lists its fields: [`crate::contract::stage_report_fields`]).

use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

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
    /// In real time: ticks whose compute took longer than the tick period (0 in lockstep).
    #[serde(default)]
    pub deadline_misses: u64,
    /// In real time: clock ticks that arrived while the stage was busy and that it skipped.
    #[serde(default)]
    pub ticks_skipped: u64,
    /// In real time: steps run again for a tick because an input arrived (not counted in
    /// `ticks`; their compute is in `tick_compute`).
    #[serde(default)]
    pub input_wakes: u64,
    pub inputs: Vec<InputReport>,
    pub outputs: Vec<OutputReport>,
    /// Stage-specific figures (e.g. ray-casting time per scan), name and value. In JSON an
    /// object in this order, with `null` for a value that is not a finite number.
    #[serde(serialize_with = "extra_to_object", deserialize_with = "extra_from_object", default)]
    pub extra: Vec<(String, f64)>,
}

impl StageReport {
    /// The report as UTF-8 JSON, as it travels on [`crate::services::STATS`].
    pub fn encode(&self) -> Vec<u8> {
        serde_json::to_vec(self).expect("a stage report has string keys and serialisable values")
    }

    /// Reads a report from its JSON bytes; the error names the offending line and column.
    pub fn decode(bytes: &[u8]) -> Result<StageReport, String> {
        serde_json::from_slice(bytes).map_err(|e| format!("malformed stage report (JSON expected): {e}"))
    }
}

fn extra_to_object<S: Serializer>(extra: &[(String, f64)], serializer: S) -> Result<S::Ok, S::Error> {
    let mut map = serializer.serialize_map(Some(extra.len()))?;
    for (name, value) in extra {
        map.serialize_entry(name, &Some(*value).filter(|v| v.is_finite()))?;
    }
    map.end()
}

fn extra_from_object<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Vec<(String, f64)>, D::Error> {
    struct InOrder;
    impl<'de> Visitor<'de> for InOrder {
        type Value = Vec<(String, f64)>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object of figure names and numbers (or null)")
        }

        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some((name, value)) = map.next_entry::<String, Option<f64>>()? {
                out.push((name, value.unwrap_or(f64::NAN)));
            }
            Ok(out)
        }
    }
    deserializer.deserialize_map(InOrder)
}
