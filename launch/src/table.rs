//! The paper's experiment (Table 3): every strategy on every environment, one lockstep mission
//! each, summarised as Time and Distance next to the paper's figures, with the comparisons the
//! paper draws (the integrated strategies against the sequential ones).

use crate::report::RunReport;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Table 3 of the paper: (environment, strategy, time in minutes, distance in metres).
pub const PAPER_TABLE_3: [(&str, &str, f64, f64); 16] = [
    ("A", "seq", 32.0, 113.8),
    ("B", "seq", 22.0, 70.7),
    ("C", "seq", 16.0, 80.9),
    ("D", "seq", 26.0, 146.6),
    ("A", "int", 13.0, 64.2),
    ("B", "int", 10.0, 45.1),
    ("C", "int", 9.0, 50.9),
    ("D", "int", 20.0, 105.5),
    ("A", "seq-geo", 14.0, 77.4),
    ("B", "seq-geo", 8.0, 47.3),
    ("C", "seq-geo", 13.0, 88.4),
    ("D", "seq-geo", 15.0, 121.8),
    ("A", "int-geo", 7.0, 56.0),
    ("B", "int-geo", 3.5, 25.0),
    ("C", "int-geo", 7.0, 50.5),
    ("D", "int-geo", 9.5, 98.4),
];

/// The paper's (time in minutes, distance in metres) for a built-in environment and strategy.
pub fn paper_figures(env: &str, strategy: &str) -> Option<(f64, f64)> {
    PAPER_TABLE_3.iter().find(|(e, s, _, _)| *e == env && *s == strategy).map(|&(_, _, t, d)| (t, d))
}

/// One mission of the table.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TableRow {
    pub env: String,
    pub strategy: String,
    /// The run's status ("ok" or "failed").
    pub status: String,
    pub completed: bool,
    /// The planner's termination (completed, time_limit, no_reachable_goal), or the run's.
    pub termination: String,
    /// The paper's Time.
    pub time_min: f64,
    /// The paper's Distance.
    pub distance_m: f64,
    pub collisions: u32,
    /// `coverage_2d.share_covered`.
    pub coverage_2d: Option<f64>,
    /// `coverage_3d.share_seen`.
    pub coverage_3d: Option<f64>,
    /// `slam.explored_share`: how much of the building's free space the final map holds. A
    /// mission that declared exploration complete too early shows here.
    pub explored: Option<f64>,
    /// Low-confidence and verified objects (`objects`).
    pub low_confidence: Option<u64>,
    pub verified: Option<u64>,
    /// Simulated seconds per wall second.
    pub speedup: f64,
    /// The paper's Time and Distance for the same environment and strategy, if any.
    pub paper_time_min: Option<f64>,
    pub paper_distance_m: Option<f64>,
    /// The run's output folder.
    pub out: PathBuf,
}

impl TableRow {
    pub fn from_report(env: &str, strategy: &str, report: &RunReport, out: PathBuf) -> TableRow {
        let section = |name: &str, field: &str| report.sections.get(name).and_then(|s| s.get(field)).cloned();
        let termination = section("mission", "termination")
            .and_then(|t| t.as_str().map(str::to_string))
            .unwrap_or_else(|| report.termination.clone());
        let paper = paper_figures(env, strategy);
        TableRow {
            env: env.to_string(),
            strategy: strategy.to_string(),
            status: report.status.clone(),
            completed: report.completed,
            termination,
            time_min: report.sim_time_s / 60.0,
            distance_m: report.distance_m,
            collisions: report.collisions,
            coverage_2d: section("coverage_2d", "share_covered").and_then(|v| v.as_f64()),
            coverage_3d: section("coverage_3d", "share_seen").and_then(|v| v.as_f64()),
            explored: section("slam", "explored_share").and_then(|v| v.as_f64()),
            low_confidence: section("objects", "low_confidence").and_then(|v| v.as_u64()),
            verified: section("objects", "verified").and_then(|v| v.as_u64()),
            speedup: report.speedup,
            paper_time_min: paper.map(|p| p.0),
            paper_distance_m: paper.map(|p| p.1),
            out,
        }
    }
}

/// The comparisons of the paper for one environment: does the integrated strategy beat the
/// sequential one in both time and distance? `None` when either mission is missing or did not
/// complete.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Comparison {
    pub env: String,
    pub integrated: String,
    pub sequential: String,
    pub faster: Option<bool>,
    pub shorter: Option<bool>,
}

pub fn comparisons(rows: &[TableRow]) -> Vec<Comparison> {
    let mut envs: Vec<&str> = rows.iter().map(|r| r.env.as_str()).collect();
    envs.dedup();
    let mut out = Vec::new();
    for env in envs {
        for (int, seq) in [("int", "seq"), ("int-geo", "seq-geo")] {
            let find = |s: &str| rows.iter().find(|r| r.env == env && r.strategy == s && r.completed);
            let (a, b) = (find(int), find(seq));
            if rows.iter().any(|r| r.env == env && r.strategy == int)
                || rows.iter().any(|r| r.env == env && r.strategy == seq)
            {
                out.push(Comparison {
                    env: env.to_string(),
                    integrated: int.to_string(),
                    sequential: seq.to_string(),
                    faster: a.zip(b).map(|(a, b)| a.time_min < b.time_min),
                    shorter: a.zip(b).map(|(a, b)| a.distance_m < b.distance_m),
                });
            }
        }
    }
    out
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.digits$}"))
}

/// The table as Markdown: every mission with the paper's figures beside it, then the
/// comparisons.
pub fn markdown(rows: &[TableRow], seed: u64, sets: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Table 3: lockstep missions, seed {seed}\n");
    if !sets.is_empty() {
        let _ = writeln!(s, "Configuration overrides: `{}`\n", sets.join("`, `"));
    }
    let _ = writeln!(
        s,
        "| env | strategy | completed | termination | time (min) | paper | distance (m) | paper | collisions | 2D coverage | 3D coverage | explored | verified / low-conf. | speed-up |"
    );
    let _ = writeln!(s, "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let objects = match (r.verified, r.low_confidence) {
            (Some(v), Some(l)) => format!("{v} / {l}"),
            _ => "-".to_string(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.1} | {} | {:.1} | {} | {} | {} | {} | {} | {} | {:.1}x |",
            r.env,
            r.strategy,
            if r.completed { "yes" } else { "no" },
            r.termination,
            r.time_min,
            opt(r.paper_time_min, 1),
            r.distance_m,
            opt(r.paper_distance_m, 1),
            r.collisions,
            opt(r.coverage_2d, 3),
            opt(r.coverage_3d, 3),
            opt(r.explored, 3),
            objects,
            r.speedup
        );
    }
    let comps = comparisons(rows);
    if !comps.is_empty() {
        let _ = writeln!(s, "\n| env | integrated vs sequential | faster | shorter |");
        let _ = writeln!(s, "|---|---|---|---|");
        let word = |b: Option<bool>| match b {
            Some(true) => "yes",
            Some(false) => "no",
            None => "-",
        };
        for c in &comps {
            let _ = writeln!(
                s,
                "| {} | {} vs {} | {} | {} |",
                c.env,
                c.integrated,
                c.sequential,
                word(c.faster),
                word(c.shorter)
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(env: &str, strategy: &str, time_min: f64, distance_m: f64, completed: bool) -> TableRow {
        let paper = paper_figures(env, strategy);
        TableRow {
            env: env.into(),
            strategy: strategy.into(),
            status: "ok".into(),
            completed,
            termination: if completed { "completed" } else { "time_limit" }.into(),
            time_min,
            distance_m,
            collisions: 0,
            coverage_2d: Some(0.99),
            coverage_3d: Some(0.7),
            explored: Some(0.98),
            low_confidence: Some(10),
            verified: Some(10),
            speedup: 20.0,
            paper_time_min: paper.map(|p| p.0),
            paper_distance_m: paper.map(|p| p.1),
            out: PathBuf::from("runs/x"),
        }
    }

    #[test]
    fn the_paper_table_has_every_environment_and_strategy_once() {
        for env in ["A", "B", "C", "D"] {
            for s in ["int", "seq", "int-geo", "seq-geo"] {
                assert_eq!(PAPER_TABLE_3.iter().filter(|(e, st, _, _)| *e == env && *st == s).count(), 1);
            }
        }
        assert_eq!(paper_figures("A", "int"), Some((13.0, 64.2)));
        assert_eq!(paper_figures("E", "int"), None);
    }

    #[test]
    fn comparisons_need_both_missions_completed() {
        let rows = [
            row("A", "int", 10.0, 100.0, true),
            row("A", "seq", 12.0, 90.0, true),
            row("A", "int-geo", 8.0, 80.0, true),
            row("A", "seq-geo", 9.0, 85.0, false),
        ];
        let c = comparisons(&rows);
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].faster, c[0].shorter), (Some(true), Some(false)));
        assert_eq!((c[1].faster, c[1].shorter), (None, None));
        let md = markdown(&rows, 1, &["viewpoints.free_area_growth_m2=50".to_string()]);
        assert!(md.contains("Configuration overrides: `viewpoints.free_area_growth_m2=50`"), "{md}");
        assert!(
            md.contains(
                "| A | int | yes | completed | 10.0 | 13.0 | 100.0 | 64.2 | 0 | 0.990 | 0.700 | 0.980 | 10 / 10 | 20.0x |"
            ),
            "{md}"
        );
        assert!(md.contains("| A | int vs seq | yes | no |"), "{md}");
        assert!(md.contains("| A | int-geo vs seq-geo | - | - |"), "{md}");
    }
}
