//! `report.json`: its sections and what they are made from.

pub mod mission_png;

use crate::recorder::ViewpointsSummary;
use serde::Serialize;
use std::collections::BTreeMap;
use vantage_msg::{LatencySummary, MissionPhase, MissionState, StageReport, Termination, UnknownCode};

/// Percentiles, mean and total in microseconds (the total is `count` times the mean: for a
/// stage's compute time, its share of the run).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct LatencyUs {
    pub count: u64,
    pub mean_us: f64,
    pub total_ms: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl From<LatencySummary> for LatencyUs {
    fn from(s: LatencySummary) -> Self {
        LatencyUs {
            count: s.count,
            mean_us: s.mean_ns as f64 * 1e-3,
            total_ms: s.mean_ns as f64 * s.count as f64 * 1e-6,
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
    /// CPU time of all its threads (user and system), and of that in user mode, seconds; its peak
    /// resident memory, MiB (measured from `/proc`: see `usage.rs`).
    pub cpu_time_s: f64,
    pub user_time_s: f64,
    pub peak_rss_mib: f64,
    /// The resident set size at each simulated minute (the checkpoints), mebibytes: a long
    /// run's memory over time.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rss_per_minute_mib: Vec<f64>,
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
    /// Real time only: ticks whose compute exceeded the tick period, and ticks skipped.
    pub deadline_misses: u64,
    pub ticks_skipped: u64,
    /// Real time only: steps run again for a tick because an input arrived.
    pub input_wakes: u64,
    /// Lockstep only: the share of the run's wall time during which the clock waited for this
    /// stage (its acknowledgement was the last of a tick), or for the simulator's own tick.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clock_share: Option<f64>,
    /// Lockstep only: the mean tick compute in each simulated minute, milliseconds (from the
    /// acknowledgements), so that a drift over a long run shows.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub compute_per_minute_ms: Vec<f64>,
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
            deadline_misses: r.deadline_misses,
            ticks_skipped: r.ticks_skipped,
            input_wakes: r.input_wakes,
            clock_share: None,
            compute_per_minute_ms: Vec::new(),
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
    /// The largest number of times the planner chose one exploration goal again after it had
    /// abandoned it (the planner's `exploration_target_max_rechosen`; see its `targets` module);
    /// `None` without a planner report.
    pub exploration_target_max_rechosen: Option<u32>,
    pub processes: Vec<ProcessEntry>,
    /// Messages published per service, summed over the publishers' reports.
    pub messages: BTreeMap<String, u64>,
    pub stages: Vec<StageEntry>,
    /// Stages that sent no final report (they died or were killed).
    pub missing_stage_reports: Vec<String>,
    /// The files the launcher writes at the end of the run, `report.json` first, and how
    /// writing each went.
    pub output_files: Vec<OutputFile>,
    /// Sections that later stages add (slam, objects, coverage, ...), by name.
    #[serde(flatten)]
    pub sections: BTreeMap<String, serde_json::Value>,
}

/// How writing one of the run's output files went.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OutputFile {
    /// The file's name in the output folder.
    pub file: String,
    /// "written", "failed", or "pending" (not yet written: `report.json` is written before the
    /// others, and again after them).
    pub status: String,
    /// Why writing failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl OutputFile {
    pub fn pending(file: &str) -> Self {
        OutputFile { file: file.into(), status: "pending".into(), error: None }
    }

    pub fn written(file: &str) -> Self {
        OutputFile { file: file.into(), status: "written".into(), error: None }
    }

    pub fn failed(file: &str, error: String) -> Self {
        OutputFile { file: file.into(), status: "failed".into(), error: Some(error) }
    }
}

/// A whole-number figure from the planner's report (`extra`), if it sent one.
pub fn planner_count(stages: &[StageEntry], name: &str) -> Option<u32> {
    let value = stages.iter().find(|s| s.name == "planner")?.extra.get(name)?;
    (value.is_finite() && *value >= 0.0).then_some(*value as u32)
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

/// The name of a known code, or `unknown (<code>)`.
fn name_or_unknown(name: Result<&'static str, UnknownCode>) -> String {
    name.map_or_else(|e| format!("unknown ({})", e.code), str::to_string)
}

/// Viewpoints reached, by kind.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct ViewpointCounts {
    pub exploration: u32,
    pub coverage: u32,
    pub verification: u32,
}

/// Tour re-solves, in total and by trigger.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct ReplanCounts {
    pub total: u32,
    pub target_reached: u32,
    pub set_changed: u32,
    pub target_dropped: u32,
    /// Periodic retries while there was no target.
    pub retry: u32,
}

/// The `mission` section: the last mission state the planner (or the test driver) published.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MissionSection {
    /// "completed", "time_limit", "no_reachable_goal" or "running" (the run stopped first).
    pub termination: String,
    pub completed: bool,
    pub phase: String,
    pub viewpoints_visited: ViewpointCounts,
    /// Targets that left the sets before the robot got there: their work was done on the way
    /// (a frontier closed, targets seen, objects verified) or a new generation replaced them.
    pub viewpoints_left_on_the_way: ViewpointCounts,
    pub viewpoints_dropped: u32,
    pub replans: ReplanCounts,
    /// Why the mission ended, in a sentence a reader can check against the figures (see
    /// [`mission_why`]).
    pub why: String,
}

impl MissionSection {
    pub fn from_state(m: &MissionState) -> Self {
        let [target_reached, set_changed, target_dropped, retry] = m.n_replans_by_trigger;
        MissionSection {
            termination: name_or_unknown(m.termination().map(Termination::name)),
            completed: m.completed != 0,
            phase: name_or_unknown(m.phase().map(MissionPhase::name)),
            viewpoints_visited: ViewpointCounts {
                exploration: m.n_reached[0],
                coverage: m.n_reached[1],
                verification: m.n_reached[2],
            },
            viewpoints_left_on_the_way: ViewpointCounts {
                exploration: m.n_left[0],
                coverage: m.n_left[1],
                verification: m.n_left[2],
            },
            viewpoints_dropped: m.n_dropped,
            replans: ReplanCounts { total: m.n_replans, target_reached, set_changed, target_dropped, retry },
            why: String::new(),
        }
    }
}

/// What a mission's end says about the building, from the figures the report holds beside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionFacts {
    /// The free floor connected to the start (ground truth), m²: tells an enclosed start.
    pub reachable_free_m2: f64,
    /// The floor the robot reaches at its planning clearance, m² (`slam.reachable_floor_m2`).
    pub robot_floor_m2: f64,
    /// The free area of the final map, m².
    pub map_free_m2: f64,
    /// The share of the robot's floor the map holds as free.
    pub explored_share: Option<f64>,
    /// Coverage targets no reachable pose could cover, and objects no viewpoint could verify.
    pub targets_uncoverable: u32,
    pub objects_unverifiable: u32,
    /// Objects no reachable pose of the camera can see (ground truth), of how many.
    pub objects_unobservable: usize,
    pub n_objects: usize,
}

/// Below this much reachable free floor the start counts as enclosed, m².
const ENCLOSED_M2: f64 = 10.0;

/// The sentence of [`MissionSection::why`]: the termination, and what it means given the facts,
/// so that neither a robot that saw nothing nor an enclosed start reads as a full success.
pub fn mission_why(termination: &str, f: &MissionFacts) -> String {
    let explored = f.explored_share.map_or("an unknown share".into(), |e| format!("{:.0}%", e * 100.0));
    let mut left_over = match (f.targets_uncoverable, f.objects_unverifiable) {
        (0, 0) => String::new(),
        (t, o) => format!(
            "; {t} coverage targets could not be covered from any reachable pose and {o} objects could not be verified \
             (coverage_2d)"
        ),
    };
    if f.objects_unobservable > 0 {
        left_over += &format!(
            "; {} of the {} objects no reachable pose of the camera can see (objects.observable_count)",
            f.objects_unobservable, f.n_objects
        );
    }
    match termination {
        "completed" if f.reachable_free_m2 < ENCLOSED_M2 => format!(
            "the start is enclosed: only {:.1} m² of free floor is reachable from it, and the map holds {explored} of \
             it; there was nothing beyond to explore{left_over}",
            f.reachable_free_m2
        ),
        "completed" => format!(
            "no frontier, coverage target or object to verify was left: the map holds {explored} of the {:.0} m² \
             the robot can reach{left_over}",
            f.robot_floor_m2
        ),
        "no_reachable_goal" if f.map_free_m2 < 1.0 => format!(
            "the map holds no free space ({:.1} m²): no laser beam returned within the laser's range, and a beam \
             without a return clears nothing (slam.no_return_clear_m), so there was nothing to plan on and nothing \
             was explored",
            f.map_free_m2
        ),
        "no_reachable_goal" => format!(
            "goals were left but none the navigator could reach: the map holds {explored} of the {:.0} m² the robot \
             can reach; the rest lies behind passages too narrow for the robot's clearance, or its goals were given \
             up{left_over}",
            f.robot_floor_m2
        ),
        "time_limit" => format!(
            "the time limit (--max-sim-time) came first, with {explored} of the {:.0} m² the robot can reach \
             explored{left_over}",
            f.robot_floor_m2
        ),
        "running" => "the run stopped before the mission ended (see the run's status and error)".into(),
        other => format!(
            "the run ended ({other}) before the mission did, with {explored} of the {:.0} m² the robot can reach \
             explored (see the run's status and error)",
            f.robot_floor_m2
        ),
    }
}

/// The `coverage_2d` section: the viewpoint generator's last count of the coverage targets (free
/// cells next to obstacles) and its completion flags.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Coverage2dSection {
    /// Coverage targets (free cells next to obstacles on the last map) the camera covered.
    pub targets_covered: u32,
    /// All the targets but the uncoverable ones.
    pub targets_coverable: u32,
    /// Targets not covered that no coverage candidate sees, or whose viewpoint the robot reached
    /// or gave up without covering them.
    pub targets_uncoverable: u32,
    /// `targets_covered / targets_coverable`; `null` without coverable targets.
    pub share_covered: Option<f64>,
    pub objects_unverifiable: u32,
    pub exploration_complete: bool,
    pub coverage_complete: bool,
    pub verification_complete: bool,
}

impl Coverage2dSection {
    pub fn from_summary(v: &ViewpointsSummary) -> Self {
        let coverable = v.n_targets_coverable;
        Coverage2dSection {
            targets_covered: v.n_targets_covered,
            targets_coverable: v.n_targets_coverable,
            targets_uncoverable: v.n_targets_uncoverable,
            share_covered: (coverable > 0).then(|| f64::from(v.n_targets_covered) / f64::from(coverable)),
            objects_unverifiable: v.n_objects_unverifiable,
            exploration_complete: v.exploration_complete,
            coverage_complete: v.coverage_complete,
            verification_complete: v.verification_complete,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use vantage_msg::{MAX_VIEWPOINTS, Viewpoint, ViewpointSets};

    #[test]
    fn the_why_of_a_mission_tells_an_enclosed_start_and_a_blind_laser_from_a_success() {
        let facts = MissionFacts {
            reachable_free_m2: 250.0,
            robot_floor_m2: 230.0,
            map_free_m2: 240.0,
            explored_share: Some(0.97),
            targets_uncoverable: 0,
            objects_unverifiable: 0,
            objects_unobservable: 0,
            n_objects: 12,
        };
        let done = mission_why("completed", &facts);
        assert!(done.starts_with("no frontier") && done.contains("97% of the 230 m² the robot can reach"), "{done}");
        assert!(!done.contains("objects"), "{done}");
        let hidden = mission_why("completed", &MissionFacts { objects_unobservable: 2, ..facts });
        assert!(hidden.contains("2 of the 12 objects no reachable pose of the camera can see"), "{hidden}");
        let enclosed = mission_why("completed", &MissionFacts { reachable_free_m2: 3.2, ..facts });
        assert!(enclosed.contains("enclosed") && enclosed.contains("3.2 m²"), "{enclosed}");
        let blind = MissionFacts { map_free_m2: 0.0, explored_share: Some(0.0), ..facts };
        let why = mission_why("no_reachable_goal", &blind);
        assert!(why.contains("no free space") && why.contains("nothing was explored"), "{why}");
        let stuck = mission_why("no_reachable_goal", &MissionFacts { objects_unverifiable: 2, ..facts });
        assert!(stuck.contains("none the navigator could reach") && stuck.contains("2 objects"), "{stuck}");
        assert!(mission_why("time_limit", &facts).contains("time limit"));
    }

    #[test]
    fn mission_section_names_the_termination_and_splits_the_counters() {
        let state = MissionState {
            phase: MissionPhase::Done.code(),
            done: 1,
            completed: 1,
            termination: Termination::Completed.code(),
            n_replans: 12,
            n_reached: [3, 5, 2, 0],
            n_dropped: 1,
            n_replans_by_trigger: [7, 3, 1, 1],
            n_left: [4, 6, 1],
            ..Default::default()
        };
        let value = serde_json::to_value(MissionSection::from_state(&state)).expect("json");
        assert_eq!(
            value,
            json!({
                "termination": "completed",
                "completed": true,
                "phase": "done",
                "viewpoints_visited": {"exploration": 3, "coverage": 5, "verification": 2},
                "viewpoints_left_on_the_way": {"exploration": 4, "coverage": 6, "verification": 1},
                "viewpoints_dropped": 1,
                "replans": {"total": 12, "target_reached": 7, "set_changed": 3, "target_dropped": 1, "retry": 1},
                "why": "",
            })
        );
        let running =
            MissionState { termination: Termination::Running.code(), phase: MissionPhase::Integrated.code(), ..state };
        let value = serde_json::to_value(MissionSection::from_state(&running)).expect("json");
        assert_eq!((&value["termination"], &value["phase"]), (&json!("running"), &json!("integrated")));
        let unknown = MissionState { termination: 9, phase: 200, ..state };
        let section = MissionSection::from_state(&unknown);
        assert_eq!((section.termination.as_str(), section.phase.as_str()), ("unknown (9)", "unknown (200)"));
    }

    #[test]
    fn coverage_2d_section_comes_from_the_last_viewpoint_sets() {
        let mut sets = Box::new(ViewpointSets {
            header: Default::default(),
            triggers: 0,
            n_viewpoints: 2,
            version: 9,
            exploration_complete: 1,
            coverage_complete: 0,
            verification_complete: 1,
            reserved: [0; 5],
            n_targets_covered: 30,
            n_targets_coverable: 40,
            n_targets_uncoverable: 5,
            n_objects_unverifiable: 1,
            viewpoints: [Viewpoint::default(); MAX_VIEWPOINTS],
        });
        sets.viewpoints[1].x_m = 2.5;
        let summary = ViewpointsSummary::from_msg(&sets);
        assert_eq!(summary.viewpoints_m, vec![[0.0, 0.0], [2.5, 0.0]]);
        let value = serde_json::to_value(Coverage2dSection::from_summary(&summary)).expect("json");
        assert_eq!(
            value,
            json!({
                "targets_covered": 30,
                "targets_coverable": 40,
                "targets_uncoverable": 5,
                "share_covered": 0.75,
                "objects_unverifiable": 1,
                "exploration_complete": true,
                "coverage_complete": false,
                "verification_complete": true,
            })
        );
        let empty = ViewpointsSummary::default();
        assert_eq!(
            serde_json::to_value(Coverage2dSection::from_summary(&empty)).expect("json")["share_covered"],
            json!(null)
        );
    }
    #[test]
    fn a_planner_count_comes_from_the_planner_stage_only_and_must_be_a_count() {
        let stage = |name: &str, value: f64| StageEntry {
            name: name.into(),
            ticks: 1,
            tick_compute: LatencySummary::default().into(),
            deadline_misses: 0,
            ticks_skipped: 0,
            input_wakes: 0,
            clock_share: None,
            compute_per_minute_ms: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            extra: [("exploration_target_max_rechosen".to_string(), value)].into_iter().collect(),
        };
        let key = "exploration_target_max_rechosen";
        assert_eq!(planner_count(&[stage("navigator", 9.0), stage("planner", 2.0)], key), Some(2));
        assert_eq!(planner_count(&[stage("navigator", 9.0)], key), None, "no planner");
        assert_eq!(planner_count(&[stage("planner", 2.0)], "other"), None, "no such figure");
        assert_eq!(planner_count(&[stage("planner", f64::NAN)], key), None, "not a count");
    }
}
