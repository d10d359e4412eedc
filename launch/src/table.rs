//! The paper's experiment (Table 3): every strategy on every environment over several seeds,
//! summarised per cell (environment, strategy) as the mean and spread of Time and Distance next
//! to the paper's figures, and per pair (an integrated strategy against its sequential one, per
//! environment) as win counts and paired tests over the seeds.
//!
//! Pure: rows come from the missions' `report.json` (see `missions.rs`); this module computes the
//! statistics and writes them as Markdown and JSON. Nothing here depends on the wall clock, so
//! the same reports give the same `table.md`, byte for byte (the wall-clock figures, speed-up and
//! wall time, are only in `table.json`'s missions).

use crate::missions::{Mission, TableSettings, seeds_phrase, seeds_text};
use crate::stats::{self, SignedRank, Spread};
use serde::Serialize;
use serde_json::Value;
use std::fmt::Write as _;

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

/// The paper's strategies in the table's order (the default of `--strategies`).
pub const STRATEGIES: [&str; 4] = ["int", "seq", "int-geo", "seq-geo"];

/// The limit every strategy is measured against: the map known from the start.
pub const ORACLE: &str = "oracle";

/// Every strategy `--strategies` accepts, in the table's order.
pub const ALL_STRATEGIES: [&str; 5] = ["int", "seq", "int-geo", "seq-geo", ORACLE];

/// The comparisons the paper draws: each integrated strategy against its sequential one.
pub const PAIRS: [(&str, &str); 2] = [("int", "seq"), ("int-geo", "seq-geo")];

/// A strategy's place in the table's order (unknown ones after the oracle).
pub fn strategy_rank(strategy: &str) -> usize {
    ALL_STRATEGIES.iter().position(|s| *s == strategy).unwrap_or(ALL_STRATEGIES.len())
}

/// The paper's (time in minutes, distance in metres) for a built-in environment and strategy.
pub fn paper_figures(env: &str, strategy: &str) -> Option<(f64, f64)> {
    PAPER_TABLE_3.iter().find(|(e, s, _, _)| *e == env && *s == strategy).map(|&(_, _, t, d)| (t, d))
}

/// One finished mission of the table.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TableRow {
    /// The environment's short name (`A`, or a file's stem).
    pub env: String,
    pub strategy: String,
    pub seed: u64,
    /// The mission's folder inside the table's.
    pub folder: String,
    /// "ok", or "failed" (the run failed, or the mission never ran: see `reason`).
    pub status: String,
    /// Why the mission failed.
    pub reason: Option<String>,
    pub completed: bool,
    /// The planner's termination (completed, time_limit, no_reachable_goal), or the run's.
    pub termination: String,
    /// The paper's Time.
    pub time_min: f64,
    /// The paper's Distance.
    pub distance_m: f64,
    pub collisions: u64,
    /// `coverage_2d.share_covered`.
    pub coverage_2d: Option<f64>,
    /// `coverage_3d.share_of_observable_seen` (over the surface some reachable pose sees; reports
    /// of older builds: `share_seen`, over all of it).
    pub coverage_3d: Option<f64>,
    /// `slam.explored_share_reachable` (older reports: `explored_share`): how much of the floor
    /// the robot can reach the final map holds. A mission that declared exploration complete too
    /// early shows here.
    pub explored: Option<f64>,
    /// `objects.recall` and `objects.verified_recall`: ground-truth objects found, and found and
    /// verified, over all of them (`report.json` has them over the observable ones too).
    pub recall: Option<f64>,
    pub verified_recall: Option<f64>,
    /// `objects.precision`.
    pub precision: Option<f64>,
    /// Simulated seconds per wall second, and the wall time (not in `table.md`).
    pub speedup: Option<f64>,
    pub wall_time_s: Option<f64>,
}

impl TableRow {
    /// The row of a finished run's `report.json`. An error names the field that is missing or
    /// of the wrong type.
    pub fn from_report(mission: &Mission, folder: &str, report: &Value) -> Result<TableRow, String> {
        let get = |name: &str| report.get(name).ok_or_else(|| format!("field `{name}` is missing"));
        let text = |name: &str| get(name)?.as_str().ok_or_else(|| format!("field `{name}`: expected a string"));
        let number = |name: &str| get(name)?.as_f64().ok_or_else(|| format!("field `{name}`: expected a number"));
        let section = |name: &str, field: &str| report.get(name).and_then(|s| s.get(field));
        let share = |name: &str, field: &str| section(name, field).and_then(Value::as_f64);
        let status = text("status")?.to_string();
        let completed = get("completed")?.as_bool().ok_or("field `completed`: expected true or false")?;
        // The planner's termination, unless the run stopped it first (it is then "running").
        let termination = match section("mission", "termination").and_then(Value::as_str) {
            Some(t) if t != "running" => t.to_string(),
            _ => text("termination")?.to_string(),
        };
        let collisions = get("collisions")?.as_u64().ok_or("field `collisions`: expected a count")?;
        let error = report.get("error").and_then(Value::as_str).map(str::to_string);
        Ok(TableRow {
            env: mission.env_name(),
            strategy: mission.strategy.clone(),
            seed: mission.seed,
            folder: folder.to_string(),
            reason: if status == "ok" { None } else { Some(error.unwrap_or_else(|| format!("status {status}"))) },
            status,
            completed,
            termination,
            time_min: number("sim_time_s")? / 60.0,
            distance_m: number("distance_m")?,
            collisions,
            coverage_2d: share("coverage_2d", "share_covered"),
            coverage_3d: share("coverage_3d", "share_of_observable_seen")
                .or_else(|| share("coverage_3d", "share_seen")),
            explored: share("slam", "explored_share_reachable").or_else(|| share("slam", "explored_share")),
            recall: share("objects", "recall"),
            verified_recall: share("objects", "verified_recall"),
            precision: share("objects", "precision"),
            speedup: report.get("speedup").and_then(Value::as_f64),
            wall_time_s: report.get("wall_time_s").and_then(Value::as_f64),
        })
    }

    /// The row of a mission that failed without a usable report.
    pub fn failed(mission: &Mission, folder: &str, reason: String) -> TableRow {
        TableRow {
            env: mission.env_name(),
            strategy: mission.strategy.clone(),
            seed: mission.seed,
            folder: folder.to_string(),
            status: "failed".into(),
            reason: Some(reason),
            completed: false,
            termination: "failed".into(),
            time_min: 0.0,
            distance_m: 0.0,
            collisions: 0,
            coverage_2d: None,
            coverage_3d: None,
            explored: None,
            recall: None,
            verified_recall: None,
            precision: None,
            speedup: None,
            wall_time_s: None,
        }
    }
}

/// One environment and strategy over its seeds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Cell {
    pub env: String,
    pub strategy: String,
    /// Missions finished (whatever their status), failed, and completed.
    pub n_missions: usize,
    pub n_failed: usize,
    pub n_completed: usize,
    /// Over the completed missions.
    pub time_min: Option<Spread>,
    pub distance_m: Option<Spread>,
    /// Over the missions that ran (status ok): collisions in all, and missions with any.
    pub collisions: u64,
    pub n_with_collisions: usize,
    /// Over the missions that ran (status ok), where the report has the figure.
    pub coverage_2d: Option<Spread>,
    pub coverage_3d: Option<Spread>,
    pub explored: Option<Spread>,
    pub recall: Option<Spread>,
    pub verified_recall: Option<Spread>,
    pub paper_time_min: Option<f64>,
    pub paper_distance_m: Option<f64>,
    /// The mean over the paper's figure.
    pub time_over_paper: Option<f64>,
    pub distance_over_paper: Option<f64>,
}

fn spread_of(rows: &[&TableRow], f: impl Fn(&TableRow) -> Option<f64>) -> Option<Spread> {
    stats::spread(&rows.iter().filter_map(|r| f(r)).collect::<Vec<f64>>())
}

impl Cell {
    fn of(env: &str, strategy: &str, rows: &[&TableRow]) -> Cell {
        let ran: Vec<&TableRow> = rows.iter().copied().filter(|r| r.status == "ok").collect();
        let completed: Vec<&TableRow> = rows.iter().copied().filter(|r| r.completed).collect();
        let time_min = spread_of(&completed, |r| Some(r.time_min));
        let distance_m = spread_of(&completed, |r| Some(r.distance_m));
        let paper = paper_figures(env, strategy);
        let over = |s: Option<Spread>, p: Option<f64>| s.zip(p).map(|(s, p)| s.mean / p);
        Cell {
            env: env.to_string(),
            strategy: strategy.to_string(),
            n_missions: rows.len(),
            n_failed: rows.len() - ran.len(),
            n_completed: completed.len(),
            time_min,
            distance_m,
            collisions: ran.iter().map(|r| r.collisions).sum(),
            n_with_collisions: ran.iter().filter(|r| r.collisions > 0).count(),
            coverage_2d: spread_of(&ran, |r| r.coverage_2d),
            coverage_3d: spread_of(&ran, |r| r.coverage_3d),
            explored: spread_of(&ran, |r| r.explored),
            recall: spread_of(&ran, |r| r.recall),
            verified_recall: spread_of(&ran, |r| r.verified_recall),
            paper_time_min: paper.map(|p| p.0),
            paper_distance_m: paper.map(|p| p.1),
            time_over_paper: over(time_min, paper.map(|p| p.0)),
            distance_over_paper: over(distance_m, paper.map(|p| p.1)),
        }
    }
}

/// One figure (time or distance) of a pair over the seeds where both missions completed.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PairFigure {
    /// Seeds where the integrated strategy's figure is smaller, larger, equal.
    pub wins: usize,
    pub losses: usize,
    pub ties: usize,
    pub mean_integrated: Option<f64>,
    pub mean_sequential: Option<f64>,
    /// Mean over mean (integrated / sequential), and the paper's.
    pub ratio: Option<f64>,
    pub paper_ratio: Option<f64>,
    /// The exact two-sided sign test on the differences.
    pub sign_p: Option<f64>,
    /// The exact two-sided Wilcoxon signed-rank test on the differences.
    pub wilcoxon: SignedRank,
}

impl PairFigure {
    /// `pairs` of (integrated, sequential) values; the tests run on `differences` (the
    /// per-environment differences, or the relative ones when pooling environments).
    fn of(pairs: &[(f64, f64)], differences: &[f64], paper_ratio: Option<f64>) -> PairFigure {
        let sign = stats::sign_test(differences);
        let mean = |f: fn(&(f64, f64)) -> f64| stats::spread(&pairs.iter().map(f).collect::<Vec<_>>()).map(|s| s.mean);
        let (mean_integrated, mean_sequential) = (mean(|p| p.0), mean(|p| p.1));
        PairFigure {
            wins: sign.n_negative,
            losses: sign.n_positive,
            ties: sign.n_zero,
            mean_integrated,
            mean_sequential,
            ratio: mean_integrated.zip(mean_sequential).map(|(a, b)| a / b),
            paper_ratio,
            sign_p: sign.p_value,
            wilcoxon: stats::signed_rank_test(differences),
        }
    }
}

/// An integrated strategy against its sequential one on one environment (or, with `env` "all",
/// on every environment's seeds together).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Pair {
    pub env: String,
    pub integrated: String,
    pub sequential: String,
    /// The (environment and) seeds where both missions completed: the pairs compared.
    pub paired: Vec<String>,
    pub time: PairFigure,
    pub distance: PairFigure,
}

/// The pairs of every environment that has both strategies of a pair, then the pooled ones.
///
/// Per environment the tests run on the differences integrated minus sequential; pooled over
/// environments, on the relative differences (integrated - sequential) / sequential, so that a
/// large building does not outweigh a small one.
pub fn pairs(rows: &[TableRow]) -> Vec<Pair> {
    let envs = envs_of(rows);
    let mut out = Vec::new();
    for (int, seq) in PAIRS {
        let mut pooled: Vec<(String, TableRow, TableRow)> = Vec::new();
        for env in &envs {
            let find = |s: &'static str| rows.iter().filter(move |r| &r.env == env && r.strategy == s);
            if find(int).next().is_none() || find(seq).next().is_none() {
                continue;
            }
            let matched: Vec<(&TableRow, &TableRow)> = find(int)
                .filter(|a| a.completed)
                .filter_map(|a| find(seq).find(|b| b.seed == a.seed && b.completed).map(|b| (a, b)))
                .collect();
            let paper = |i: usize| {
                let (a, b) = (paper_figures(env, int)?, paper_figures(env, seq)?);
                Some(if i == 0 { a.0 / b.0 } else { a.1 / b.1 })
            };
            let figure = |i: usize, f: fn(&TableRow) -> f64| {
                let values: Vec<(f64, f64)> = matched.iter().map(|(a, b)| (f(a), f(b))).collect();
                let differences: Vec<f64> = values.iter().map(|(a, b)| a - b).collect();
                PairFigure::of(&values, &differences, paper(i))
            };
            out.push(Pair {
                env: env.clone(),
                integrated: int.into(),
                sequential: seq.into(),
                paired: matched.iter().map(|(a, _)| a.seed.to_string()).collect(),
                time: figure(0, |r| r.time_min),
                distance: figure(1, |r| r.distance_m),
            });
            pooled.extend(matched.iter().map(|(a, b)| (env.clone(), (*a).clone(), (*b).clone())));
        }
        let n_envs = pooled.iter().map(|(e, _, _)| e).collect::<std::collections::BTreeSet<_>>().len();
        if n_envs > 1 {
            let figure = |f: fn(&TableRow) -> f64| {
                let values: Vec<(f64, f64)> = pooled.iter().map(|(_, a, b)| (f(a), f(b))).collect();
                let differences: Vec<f64> = values.iter().map(|(a, b)| (a - b) / b).collect();
                PairFigure::of(&values, &differences, None)
            };
            out.push(Pair {
                env: "all".into(),
                integrated: int.into(),
                sequential: seq.into(),
                paired: pooled.iter().map(|(e, a, _)| format!("{e}{}", a.seed)).collect(),
                time: figure(|r| r.time_min),
                distance: figure(|r| r.distance_m),
            });
        }
    }
    out
}

/// A strategy on one environment against the oracle there: what exploring the unknown costs.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OverOracle {
    pub env: String,
    pub strategy: String,
    /// The strategy's completed missions, and the oracle's.
    pub n_completed: usize,
    pub n_oracle_completed: usize,
    /// Means over the completed missions.
    pub time_min: Option<f64>,
    pub oracle_time_min: Option<f64>,
    pub distance_m: Option<f64>,
    pub oracle_distance_m: Option<f64>,
    /// Mean over the oracle's mean.
    pub time_ratio: Option<f64>,
    pub distance_ratio: Option<f64>,
}

/// Every other strategy's cell over the oracle's cell of the same environment (environments
/// without an oracle cell have none).
pub fn over_oracle(cells: &[Cell]) -> Vec<OverOracle> {
    let mean = |s: Option<Spread>| s.map(|s| s.mean);
    let ratio = |a: Option<f64>, b: Option<f64>| a.zip(b).filter(|(_, b)| *b > 0.0).map(|(a, b)| a / b);
    let mut out = Vec::new();
    for oracle in cells.iter().filter(|c| c.strategy == ORACLE) {
        for c in cells.iter().filter(|c| c.env == oracle.env && c.strategy != ORACLE) {
            let (t, ot) = (mean(c.time_min), mean(oracle.time_min));
            let (d, od) = (mean(c.distance_m), mean(oracle.distance_m));
            out.push(OverOracle {
                env: c.env.clone(),
                strategy: c.strategy.clone(),
                n_completed: c.n_completed,
                n_oracle_completed: oracle.n_completed,
                time_min: t,
                oracle_time_min: ot,
                distance_m: d,
                oracle_distance_m: od,
                time_ratio: ratio(t, ot),
                distance_ratio: ratio(d, od),
            });
        }
    }
    out
}

/// The environments of `rows`, in the rows' order, each once.
fn envs_of(rows: &[TableRow]) -> Vec<String> {
    let mut envs: Vec<String> = Vec::new();
    for r in rows {
        if !envs.contains(&r.env) {
            envs.push(r.env.clone());
        }
    }
    envs
}

/// A mission of the table that has no finished folder, and why.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Missing {
    pub folder: String,
    pub why: String,
}

/// The whole table: `table.json`, and what `table.md` and `table.svg` show.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TableDoc {
    pub title: String,
    pub seeds: String,
    pub settings: TableSettings,
    pub cells: Vec<Cell>,
    pub pairs: Vec<Pair>,
    /// Each strategy over the oracle, per environment (when the table has the oracle).
    pub over_oracle: Vec<OverOracle>,
    pub missions: Vec<TableRow>,
    /// Missions of the table that are not finished (not run yet, interrupted, or found
    /// unfinished when collecting).
    pub missing: Vec<Missing>,
}

impl TableDoc {
    /// The table of `rows` (sorted into the table's order here).
    pub fn new(title: &str, settings: TableSettings, mut rows: Vec<TableRow>, missing: Vec<Missing>) -> TableDoc {
        rows.sort_by(|a, b| {
            (&a.env, strategy_rank(&a.strategy), &a.strategy, a.seed).cmp(&(
                &b.env,
                strategy_rank(&b.strategy),
                &b.strategy,
                b.seed,
            ))
        });
        let mut seeds: Vec<u64> = rows.iter().map(|r| r.seed).collect();
        seeds.sort_unstable();
        seeds.dedup();
        let mut cells = Vec::new();
        for env in envs_of(&rows) {
            let mut strategies: Vec<&str> = rows.iter().filter(|r| r.env == env).map(|r| r.strategy.as_str()).collect();
            strategies.dedup();
            for strategy in strategies {
                let of: Vec<&TableRow> = rows.iter().filter(|r| r.env == env && r.strategy == strategy).collect();
                cells.push(Cell::of(&env, strategy, &of));
            }
        }
        TableDoc {
            title: title.to_string(),
            seeds: seeds_text(&seeds),
            settings,
            over_oracle: over_oracle(&cells),
            cells,
            pairs: pairs(&rows),
            missions: rows,
            missing,
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
    }

    /// The table as Markdown: the cells beside the paper's figures, the pairs, every mission,
    /// and what is missing.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# {}: lockstep missions, {}\n", self.title, seeds_phrase(&self.seeds));
        let _ = writeln!(s, "Each mission ends at {} s of simulated time.", self.settings.max_sim_time_s);
        if !self.settings.sets.is_empty() {
            let _ = writeln!(s, "Configuration overrides: `{}`.", self.settings.sets.join("`, `"));
        }
        let _ = writeln!(
            s,
            "\nTime and distance: mean ± sample standard deviation over the completed missions; \
             \"/ paper\" is the mean over the paper's Table 3. Coverage, explored share and recall: \
             over the missions that ran; 3D coverage over the surface some reachable pose of the camera \
             sees, the explored share over the floor the robot reaches at its clearance, recall over all \
             objects.\n"
        );
        let _ = writeln!(
            s,
            "| env | strategy | completed | time (min) | paper | / paper | distance (m) | paper | / paper | collisions (missions) | 2D coverage | 3D coverage | explored | recall | verified recall |"
        );
        let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for c in &self.cells {
            let failed = if c.n_failed > 0 { format!(" ({} failed)", c.n_failed) } else { String::new() };
            let _ = writeln!(
                s,
                "| {} | {} | {}/{}{failed} | {} | {} | {} | {} | {} | {} | {} ({}) | {} | {} | {} | {} | {} |",
                c.env,
                c.strategy,
                c.n_completed,
                c.n_missions,
                spread_text(c.time_min, 1),
                opt(c.paper_time_min, 1),
                opt(c.time_over_paper, 2),
                spread_text(c.distance_m, 1),
                opt(c.paper_distance_m, 1),
                opt(c.distance_over_paper, 2),
                c.collisions,
                c.n_with_collisions,
                spread_text(c.coverage_2d, 3),
                spread_text(c.coverage_3d, 3),
                spread_text(c.explored, 3),
                spread_text(c.recall, 3),
                spread_text(c.verified_recall, 3),
            );
        }
        if !self.pairs.is_empty() {
            let _ = writeln!(
                s,
                "\nIntegrated against sequential over the seeds where both completed: wins = seeds where the \
                 integrated strategy is smaller; ratio = mean over mean, beside the paper's; two-sided exact \
                 sign and Wilcoxon signed-rank tests on the per-seed differences (pooled over environments, \
                 \"all\": on the relative differences).\n"
            );
            let _ = writeln!(
                s,
                "| env | pair | pairs | time: wins | ratio | paper | sign p | Wilcoxon p | distance: wins | ratio | paper | sign p | Wilcoxon p |"
            );
            let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
            for p in &self.pairs {
                let fig = |f: &PairFigure| {
                    format!(
                        "{}/{} | {} | {} | {} | {}",
                        f.wins,
                        f.wins + f.losses + f.ties,
                        opt(f.ratio, 2),
                        opt(f.paper_ratio, 2),
                        p_text(f.sign_p),
                        p_text(f.wilcoxon.signs.p_value)
                    )
                };
                let _ = writeln!(
                    s,
                    "| {} | {} vs {} | {} | {} | {} |",
                    p.env,
                    p.integrated,
                    p.sequential,
                    p.paired.len(),
                    fig(&p.time),
                    fig(&p.distance)
                );
            }
        }
        if !self.over_oracle.is_empty() {
            let _ = writeln!(
                s,
                "\nOver the oracle (the map known from the start, one tour over V_c and V_v): each strategy's \
                 mean time and distance over its completed missions, divided by the oracle's on the same \
                 environment. Above 1: what exploring the unknown costs.\n"
            );
            let _ = writeln!(
                s,
                "| env | strategy | completed | time (min) | oracle | time / oracle | distance (m) | oracle | distance / oracle |"
            );
            let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|");
            for o in &self.over_oracle {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} (oracle {}) | {} | {} | {} | {} | {} | {} |",
                    o.env,
                    o.strategy,
                    o.n_completed,
                    o.n_oracle_completed,
                    opt(o.time_min, 1),
                    opt(o.oracle_time_min, 1),
                    opt(o.time_ratio, 2),
                    opt(o.distance_m, 1),
                    opt(o.oracle_distance_m, 1),
                    opt(o.distance_ratio, 2),
                );
            }
        }
        let _ = writeln!(s, "\n## Missions\n");
        let _ = writeln!(
            s,
            "| mission | status | termination | time (min) | distance (m) | collisions | 2D coverage | 3D coverage | explored | recall | reason |"
        );
        let _ = writeln!(s, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|");
        for r in &self.missions {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.1} | {:.1} | {} | {} | {} | {} | {} | {} |",
                r.folder,
                r.status,
                r.termination,
                r.time_min,
                r.distance_m,
                r.collisions,
                opt(r.coverage_2d, 3),
                opt(r.coverage_3d, 3),
                opt(r.explored, 3),
                opt(r.recall, 3),
                r.reason.as_deref().map_or(String::new(), |t| t.replace('|', "\\|").replace('\n', " ")),
            );
        }
        if !self.missing.is_empty() {
            let _ = writeln!(s, "\nNot finished ({}):\n", self.missing.len());
            for m in &self.missing {
                let _ = writeln!(s, "- {}: {}", m.folder, m.why);
            }
        }
        s
    }
}

pub(crate) fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.digits$}"))
}

/// `mean ± std`, `mean` for one value, `-` for none.
pub(crate) fn spread_text(s: Option<Spread>, digits: usize) -> String {
    match s {
        None => "-".into(),
        Some(Spread { mean, std: None, .. }) => format!("{mean:.digits$}"),
        Some(Spread { mean, std: Some(std), .. }) => format!("{mean:.digits$} ± {std:.digits$}"),
    }
}

/// A p-value: three decimals, or two significant digits below 0.001.
pub(crate) fn p_text(p: Option<f64>) -> String {
    match p {
        None => "-".into(),
        Some(p) if p < 0.001 => format!("{p:.1e}"),
        Some(p) => format!("{p:.3}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(env: &str, strategy: &str, seed: u64, time_min: f64, distance_m: f64, completed: bool) -> TableRow {
        let m = Mission {
            env: env.into(),
            strategy: strategy.into(),
            seed,
            settings: TableSettings { max_sim_time_s: 1800.0, sets: vec![] },
        };
        let report = serde_json::json!({
            "status": "ok", "completed": completed, "termination": "mission_done", "error": null,
            "sim_time_s": time_min * 60.0, "distance_m": distance_m, "collisions": u64::from(seed == 3),
            "speedup": 25.0, "wall_time_s": 30.0,
            "mission": {"termination": if completed { "completed" } else { "time_limit" }},
            "coverage_2d": {"share_covered": 0.99}, "coverage_3d": {"share_seen": 0.7},
            "slam": {"explored_share": 0.98}, "objects": {"recall": 0.9, "verified_recall": 0.8},
        });
        TableRow::from_report(&m, &m.folder_name(), &report).expect("row")
    }

    #[test]
    fn the_paper_table_has_every_environment_and_strategy_once() {
        for env in ["A", "B", "C", "D"] {
            for s in STRATEGIES {
                assert_eq!(PAPER_TABLE_3.iter().filter(|(e, st, _, _)| *e == env && *st == s).count(), 1);
            }
        }
        assert_eq!(paper_figures("A", "int"), Some((13.0, 64.2)));
        assert_eq!(paper_figures("E", "int"), None);
    }

    #[test]
    fn a_cell_has_the_spread_over_completed_missions_and_the_paper_beside_it() {
        let rows = vec![
            row("A", "int", 1, 10.0, 100.0, true),
            row("A", "int", 2, 12.0, 110.0, true),
            row("A", "int", 3, 30.0, 300.0, false),
            TableRow::failed(
                &Mission {
                    env: "A".into(),
                    strategy: "int".into(),
                    seed: 4,
                    settings: TableSettings { max_sim_time_s: 1800.0, sets: vec![] },
                },
                "A-int-s4",
                "process slam died".into(),
            ),
        ];
        let doc = TableDoc::new("Table 3", TableSettings { max_sim_time_s: 1800.0, sets: vec![] }, rows, vec![]);
        let c = &doc.cells[0];
        assert_eq!((c.n_missions, c.n_failed, c.n_completed), (4, 1, 2));
        let t = c.time_min.expect("time");
        assert_eq!((t.n, t.mean), (2, 11.0));
        assert!((t.std.expect("std") - 2f64.sqrt()).abs() < 1e-12);
        assert!((c.time_over_paper.expect("paper") - 11.0 / 13.0).abs() < 1e-12);
        // Seed 3 ran into one collision; coverage is over the three that ran.
        assert_eq!((c.collisions, c.n_with_collisions), (1, 1));
        assert_eq!(c.coverage_2d.expect("coverage").n, 3);
        let md = doc.markdown();
        assert!(md.contains("# Table 3: lockstep missions, seeds 1-4"), "{md}");
        assert!(
            md.contains(
                "| A | int | 2/4 (1 failed) | 11.0 ± 1.4 | 13.0 | 0.85 | 105.0 ± 7.1 | 64.2 | 1.64 | 1 (1) | 0.990 ± 0.000 |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| A-int-s4 | failed | failed | 0.0 | 0.0 | 0 | - | - | - | - | process slam died |"),
            "{md}"
        );
    }

    #[test]
    fn pairs_count_wins_over_seeds_where_both_completed_and_test_the_differences() {
        let mut rows = Vec::new();
        // int faster than seq on seeds 1-5 but seed 5's seq did not complete; seed 4 is a loss.
        for (seed, int_t, seq_t, seq_done) in [
            (1, 10.0, 20.0, true),
            (2, 11.0, 19.0, true),
            (3, 9.0, 25.0, true),
            (4, 14.0, 13.0, true),
            (5, 8.0, 30.0, false),
        ] {
            rows.push(row("A", "int", seed, int_t, 60.0, true));
            rows.push(row("A", "seq", seed, seq_t, 120.0, seq_done));
        }
        let ps = pairs(&rows);
        assert_eq!(ps.len(), 1, "only int vs seq on A: no pooled row for one environment");
        let p = &ps[0];
        assert_eq!(p.paired, ["1", "2", "3", "4"]);
        assert_eq!((p.time.wins, p.time.losses, p.time.ties), (3, 1, 0));
        // Sign test, 3 of 4: 2 * (1 + 4) / 16.
        assert_eq!(p.time.sign_p, Some(10.0 / 16.0));
        // Differences -10, -8, -16, +1: the +1 has rank 1, W+ = 1; sums 0 or 1 and 9 or 10 of
        // the 16 subsets of {1..4}: 4/16.
        assert_eq!(p.time.wilcoxon.w_plus, 1.0);
        assert_eq!(p.time.wilcoxon.signs.p_value, Some(4.0 / 16.0));
        assert_eq!((p.distance.wins, p.distance.ties), (4, 0));
        assert!((p.time.ratio.expect("ratio") - 11.0 / 19.25).abs() < 1e-12);
        assert!((p.time.paper_ratio.expect("paper") - 13.0 / 32.0).abs() < 1e-12);
        // A second environment adds the pooled row.
        rows.push(row("B", "int", 1, 5.0, 40.0, true));
        rows.push(row("B", "seq", 1, 10.0, 50.0, true));
        let ps = pairs(&rows);
        assert_eq!(ps.iter().map(|p| p.env.as_str()).collect::<Vec<_>>(), ["A", "B", "all"]);
        assert_eq!(ps[2].paired, ["A1", "A2", "A3", "A4", "B1"]);
        assert_eq!(ps[2].time.wins, 4);
        let md =
            TableDoc::new("Table 3", TableSettings { max_sim_time_s: 1800.0, sets: vec![] }, rows, vec![]).markdown();
        assert!(
            md.contains(
                "| A | int vs seq | 4 | 3/4 | 0.57 | 0.41 | 0.625 | 0.250 | 4/4 | 0.50 | 0.56 | 0.125 | 0.125 |"
            ),
            "{md}"
        );
    }

    #[test]
    fn the_markdown_depends_only_on_the_reports_not_on_their_order_or_wall_times() {
        let rows = vec![row("B", "seq", 1, 10.0, 50.0, true), row("A", "int", 2, 9.0, 40.0, true)];
        let mut other = rows.clone();
        other.reverse();
        other[0].wall_time_s = Some(99.0);
        other[1].speedup = Some(3.0);
        let settings = TableSettings { max_sim_time_s: 600.0, sets: vec!["viewpoints.free_area_growth_m2=50".into()] };
        let a = TableDoc::new("Table 3", settings.clone(), rows, vec![]).markdown();
        let b = TableDoc::new("Table 3", settings, other, vec![]).markdown();
        assert_eq!(a, b);
        assert!(a.contains("Configuration overrides: `viewpoints.free_area_growth_m2=50`."), "{a}");
        assert!(a.find("| A-int-s2 |") < a.find("| B-seq-s1 |"), "{a}");
    }

    #[test]
    fn every_strategy_is_divided_by_the_oracle_of_its_environment() {
        let rows = vec![
            row("A", "int", 1, 12.0, 90.0, true),
            row("A", "int", 2, 14.0, 110.0, true),
            row("A", "seq", 1, 20.0, 150.0, true),
            row("A", "seq", 2, 40.0, 300.0, false),
            row("A", "oracle", 1, 8.0, 60.0, true),
            row("A", "oracle", 2, 12.0, 40.0, true),
            // B has no oracle: no ratios for it.
            row("B", "int", 1, 5.0, 40.0, true),
        ];
        let doc = TableDoc::new("Table 3", TableSettings { max_sim_time_s: 1800.0, sets: vec![] }, rows, vec![]);
        let o = &doc.over_oracle;
        assert_eq!(
            o.iter().map(|o| (o.env.as_str(), o.strategy.as_str())).collect::<Vec<_>>(),
            [("A", "int"), ("A", "seq")]
        );
        // Means over the completed missions: int 13 min, 100 m; seq 20 min, 150 m; oracle 10 min, 50 m.
        assert_eq!((o[0].time_ratio, o[0].distance_ratio), (Some(1.3), Some(2.0)));
        assert_eq!((o[1].n_completed, o[1].n_oracle_completed), (1, 2));
        assert_eq!((o[1].time_ratio, o[1].distance_ratio), (Some(2.0), Some(3.0)));
        // The oracle sorts after the paper's strategies, and its own cell is in the table.
        assert_eq!(doc.cells.iter().map(|c| c.strategy.as_str()).collect::<Vec<_>>(), ["int", "seq", "oracle", "int"]);
        let md = doc.markdown();
        assert!(md.contains("| A | int | 2 (oracle 2) | 13.0 | 10.0 | 1.30 | 100.0 | 50.0 | 2.00 |"), "{md}");
        assert!(md.contains("| A | seq | 1 (oracle 2) | 20.0 | 10.0 | 2.00 | 150.0 | 50.0 | 3.00 |"), "{md}");
        // An oracle that never completed leaves the ratios empty rather than dividing by nothing.
        let rows = vec![row("A", "int", 1, 12.0, 90.0, true), row("A", "oracle", 1, 30.0, 200.0, false)];
        let doc = TableDoc::new("Table 3", TableSettings { max_sim_time_s: 1800.0, sets: vec![] }, rows, vec![]);
        assert_eq!((doc.over_oracle[0].time_ratio, doc.over_oracle[0].n_oracle_completed), (None, 0));
        assert!(doc.markdown().contains("| A | int | 1 (oracle 0) | 12.0 | - | - | 90.0 | - | - |"));
        // Without an oracle the section is not there.
        let rows = vec![row("A", "int", 1, 12.0, 90.0, true)];
        let doc = TableDoc::new("Table 3", TableSettings { max_sim_time_s: 1800.0, sets: vec![] }, rows, vec![]);
        assert!(doc.over_oracle.is_empty() && !doc.markdown().contains("Over the oracle"));
    }
}
