//! `vantage sweep`: a grid of configuration settings, each run as a table (see `table.rs`), and
//! a summary across the settings: per environment and strategy, time and distance for each
//! setting beside the paper's Table 2 (the coverage regeneration threshold th_f), the best
//! setting compared seed by seed with each other one, and whether the figure is U-shaped over
//! the settings (lowest at an inner value), as the paper found.
//!
//! Pure: the tables come in, Markdown and JSON go out.

use crate::missions::seeds_phrase;
use crate::stats::{self, Spread};
use crate::table::{Cell, TableDoc, opt, p_text, spread_text};
use serde::Serialize;
use std::fmt::Write as _;

/// The key of the paper's Table 2: th_f, the growth of the free area that regenerates V_c.
pub const TABLE_2_KEY: &str = "viewpoints.free_area_growth_m2";

/// The strategy of the paper's Table 2: the integrated exploration and coverage planning.
pub const TABLE_2_STRATEGY: &str = "int-geo";

/// Table 2 of the paper: (th_f in m², environment, time in minutes, distance in metres).
pub const PAPER_TABLE_2: [(f64, &str, f64, f64); 6] = [
    (50.0, "A", 11.0, 72.0),
    (50.0, "B", 9.0, 79.0),
    (100.0, "A", 7.0, 56.0),
    (100.0, "B", 3.5, 25.0),
    (150.0, "A", 9.0, 64.0),
    (150.0, "B", 5.0, 34.0),
];

/// One swept key and its values: `--set KEY=V1,V2,V3`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<String>,
}

/// Splits at the commas outside brackets, braces and quotes: `50,100` -> `50`, `100`;
/// `[1,2],[3]` -> `[1,2]`, `[3]`; `"a,b"` stays whole.
pub fn split_values(text: &str) -> Vec<String> {
    let mut parts = Vec::new();
    let (mut depth, mut quote, mut current) = (0i32, None::<char>, String::new());
    for c in text.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                parts.push(std::mem::take(&mut current));
                continue;
            }
            _ => {}
        }
        current.push(c);
    }
    parts.push(current);
    parts.into_iter().map(|p| p.trim().to_string()).collect()
}

/// Parses `PROCESS.KEY=V1,V2,...`.
pub fn parse_axis(text: &str) -> Result<Axis, String> {
    let (key, values) = text
        .split_once('=')
        .ok_or_else(|| format!("--set {text:?}: expected PROCESS.KEY=VALUE or PROCESS.KEY=V1,V2,..."))?;
    let values = split_values(values);
    if key.trim().is_empty() || values.iter().any(String::is_empty) {
        return Err(format!(
            "--set {text:?}: a key and values without empty ones expected, e.g. {TABLE_2_KEY}=50,100,150"
        ));
    }
    Ok(Axis { key: key.trim().to_string(), values })
}

/// One point of the grid: a `KEY=VALUE` per swept key.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Setting {
    pub sets: Vec<String>,
    /// The setting's folder inside the sweep's.
    pub folder: String,
}

impl Setting {
    /// How the setting reads in the tables: `free_area_growth_m2=50` (each key without its
    /// process).
    pub fn label(&self) -> String {
        self.sets.iter().map(|s| s.split_once('.').map_or(s.as_str(), |(_, k)| k)).collect::<Vec<_>>().join(", ")
    }

    /// The value of `key` in this setting.
    pub fn value(&self, key: &str) -> Option<&str> {
        self.sets.iter().find_map(|s| s.split_once('=').filter(|(k, _)| *k == key).map(|(_, v)| v))
    }
}

/// Every combination of the axes' values (the first axis slowest), each with a folder name of
/// its own.
pub fn grid(axes: &[Axis]) -> Vec<Setting> {
    let mut points: Vec<Vec<String>> = vec![Vec::new()];
    for axis in axes {
        points = points
            .iter()
            .flat_map(|p| {
                axis.values.iter().map(move |v| {
                    let mut p = p.clone();
                    p.push(format!("{}={v}", axis.key));
                    p
                })
            })
            .collect();
    }
    let mut settings: Vec<Setting> = Vec::new();
    for sets in points {
        let plain: String = sets
            .join("_")
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || "._=+-".contains(c) { c } else { '_' })
            .collect();
        let mut folder = plain.clone();
        let mut n = 2;
        while settings.iter().any(|s| s.folder == folder) {
            folder = format!("{plain}-{n}");
            n += 1;
        }
        settings.push(Setting { sets, folder });
    }
    settings
}

/// The paper's Table 2 figures for a setting, environment and strategy: only for th_f swept
/// alone with int-geo.
pub fn paper_table_2(setting: &Setting, env: &str, strategy: &str) -> Option<(f64, f64)> {
    if strategy != TABLE_2_STRATEGY || setting.sets.len() != 1 {
        return None;
    }
    let th_f: f64 = setting.value(TABLE_2_KEY)?.parse().ok()?;
    PAPER_TABLE_2.iter().find(|(t, e, _, _)| *t == th_f && *e == env).map(|&(_, _, time, dist)| (time, dist))
}

/// One environment and strategy under one setting.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SweepRow {
    pub setting: String,
    pub env: String,
    pub strategy: String,
    pub n_missions: usize,
    pub n_completed: usize,
    pub time_min: Option<Spread>,
    pub distance_m: Option<Spread>,
    /// The paper's Table 2, where it applies.
    pub paper_time_min: Option<f64>,
    pub paper_distance_m: Option<f64>,
}

/// The best setting of one figure against another, seed by seed (where both completed).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AgainstBest {
    pub setting: String,
    /// Seeds where the best setting's figure is smaller, equal, and all compared.
    pub wins: usize,
    pub ties: usize,
    pub n: usize,
    pub sign_p: Option<f64>,
    pub wilcoxon_p: Option<f64>,
}

/// How one figure of one environment and strategy goes over the settings.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Shape {
    pub env: String,
    pub strategy: String,
    /// "time" or "distance".
    pub figure: String,
    /// The setting with the lowest mean.
    pub best: String,
    /// The lowest mean is at an inner setting, below both ends (needs three settings or more).
    pub u_shaped: bool,
    pub against_best: Vec<AgainstBest>,
}

/// The summary of a sweep.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SweepDoc {
    pub seeds: String,
    pub axes: Vec<Axis>,
    /// The `--set`s with one value: in every setting.
    pub fixed: Vec<String>,
    pub settings: Vec<Setting>,
    pub rows: Vec<SweepRow>,
    pub shapes: Vec<Shape>,
}

fn row_of(setting: &Setting, cell: &Cell) -> SweepRow {
    let paper = paper_table_2(setting, &cell.env, &cell.strategy);
    SweepRow {
        setting: setting.label(),
        env: cell.env.clone(),
        strategy: cell.strategy.clone(),
        n_missions: cell.n_missions,
        n_completed: cell.n_completed,
        time_min: cell.time_min,
        distance_m: cell.distance_m,
        paper_time_min: paper.map(|p| p.0),
        paper_distance_m: paper.map(|p| p.1),
    }
}

impl SweepDoc {
    /// The summary of the settings' tables (in the grid's order).
    pub fn new(axes: Vec<Axis>, fixed: Vec<String>, tables: &[(Setting, TableDoc)]) -> SweepDoc {
        let rows: Vec<SweepRow> =
            tables.iter().flat_map(|(setting, doc)| doc.cells.iter().map(move |c| row_of(setting, c))).collect();
        let mut keys: Vec<(String, String)> = Vec::new();
        for r in &rows {
            let key = (r.env.clone(), r.strategy.clone());
            if !keys.contains(&key) {
                keys.push(key);
            }
        }
        let mut shapes = Vec::new();
        for (env, strategy) in &keys {
            for (figure, mean_of, value_of) in [
                (
                    "time",
                    (|r: &SweepRow| r.time_min) as fn(&SweepRow) -> Option<Spread>,
                    (|r: &crate::table::TableRow| r.time_min) as fn(&crate::table::TableRow) -> f64,
                ),
                ("distance", |r: &SweepRow| r.distance_m, |r: &crate::table::TableRow| r.distance_m),
            ] {
                let means: Vec<(usize, f64)> = tables
                    .iter()
                    .enumerate()
                    .filter_map(|(i, (s, _))| {
                        let r =
                            rows.iter().find(|r| r.setting == s.label() && &r.env == env && &r.strategy == strategy)?;
                        mean_of(r).map(|m| (i, m.mean))
                    })
                    .collect();
                let Some(&(best, best_mean)) = means.iter().min_by(|a, b| a.1.total_cmp(&b.1)) else { continue };
                let u_shaped = tables.len() >= 3
                    && means.len() == tables.len()
                    && best > 0
                    && best + 1 < tables.len()
                    && means.iter().all(|&(i, m)| i == best || m > best_mean);
                let seeds_of = |i: usize| -> Vec<(u64, f64)> {
                    tables[i]
                        .1
                        .missions
                        .iter()
                        .filter(|m| &m.env == env && &m.strategy == strategy && m.completed)
                        .map(|m| (m.seed, value_of(m)))
                        .collect()
                };
                let best_seeds = seeds_of(best);
                let against_best = (0..tables.len())
                    .filter(|&i| i != best)
                    .map(|i| {
                        let other = seeds_of(i);
                        let differences: Vec<f64> = best_seeds
                            .iter()
                            .filter_map(|(seed, b)| other.iter().find(|(s, _)| s == seed).map(|(_, o)| b - o))
                            .collect();
                        let sign = stats::sign_test(&differences);
                        AgainstBest {
                            setting: tables[i].0.label(),
                            wins: sign.n_negative,
                            ties: sign.n_zero,
                            n: differences.len(),
                            sign_p: sign.p_value,
                            wilcoxon_p: stats::signed_rank_test(&differences).signs.p_value,
                        }
                    })
                    .collect();
                shapes.push(Shape {
                    env: env.clone(),
                    strategy: strategy.clone(),
                    figure: figure.into(),
                    best: tables[best].0.label(),
                    u_shaped,
                    against_best,
                });
            }
        }
        let seeds = tables.first().map_or(String::new(), |(_, d)| d.seeds.clone());
        SweepDoc { seeds, axes, fixed, settings: tables.iter().map(|(s, _)| s.clone()).collect(), rows, shapes }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
    }

    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let swept: Vec<String> = self.axes.iter().map(|a| format!("{} = {}", a.key, a.values.join(", "))).collect();
        let _ = writeln!(s, "# Sweep of {}: lockstep missions, {}\n", swept.join("; "), seeds_phrase(&self.seeds));
        if !self.fixed.is_empty() {
            let _ = writeln!(s, "In every setting: `{}`.\n", self.fixed.join("`, `"));
        }
        let _ = writeln!(
            s,
            "Each setting's own table is in its folder ({}). Time and distance: mean ± sample standard \
             deviation over the completed missions; \"paper\" is the paper's Table 2 (th_f with int-geo).\n",
            self.settings.iter().map(|s| format!("`{}/`", s.folder)).collect::<Vec<_>>().join(", ")
        );
        let _ = writeln!(s, "| setting | env | strategy | completed | time (min) | paper | distance (m) | paper |");
        let _ = writeln!(s, "|---|---|---|---:|---:|---:|---:|---:|");
        let mut rows: Vec<&SweepRow> = self.rows.iter().collect();
        let order = |r: &SweepRow| {
            let setting = self.settings.iter().position(|s| s.label() == r.setting).unwrap_or(usize::MAX);
            (r.env.clone(), crate::table::strategy_rank(&r.strategy), r.strategy.clone(), setting)
        };
        rows.sort_by_key(|r| order(r));
        for r in rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {}/{} | {} | {} | {} | {} |",
                r.setting,
                r.env,
                r.strategy,
                r.n_completed,
                r.n_missions,
                spread_text(r.time_min, 1),
                opt(r.paper_time_min, 1),
                spread_text(r.distance_m, 1),
                opt(r.paper_distance_m, 1)
            );
        }
        if !self.shapes.is_empty() {
            let _ = writeln!(
                s,
                "\nThe best setting (lowest mean) of each figure against every other, seed by seed where both \
                 completed: wins of the best, two-sided exact sign and Wilcoxon signed-rank p-values; \
                 U-shaped = lowest at an inner setting, below both ends.\n"
            );
            let _ = writeln!(s, "| env | strategy | figure | best | U-shaped | against the best |");
            let _ = writeln!(s, "|---|---|---|---|---|---|");
            for sh in &self.shapes {
                let against: Vec<String> = sh
                    .against_best
                    .iter()
                    .map(|a| {
                        let ties = if a.ties > 0 { format!(" ({} equal)", a.ties) } else { String::new() };
                        format!(
                            "{}: {}/{}{ties}, p {} / {}",
                            a.setting,
                            a.wins,
                            a.n,
                            p_text(a.sign_p),
                            p_text(a.wilcoxon_p)
                        )
                    })
                    .collect();
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} | {} |",
                    sh.env,
                    sh.strategy,
                    sh.figure,
                    sh.best,
                    if sh.u_shaped { "yes" } else { "no" },
                    against.join("; ")
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::missions::{Mission, TableSettings};
    use crate::table::TableRow;

    #[test]
    fn values_split_at_top_level_commas_only() {
        assert_eq!(split_values("50,100, 150"), ["50", "100", "150"]);
        assert_eq!(split_values("[1,2],[3]"), ["[1,2]", "[3]"]);
        assert_eq!(split_values("\"a,b\",'c'"), ["\"a,b\"", "'c'"]);
        assert_eq!(split_values("7"), ["7"]);
        let axis = parse_axis("viewpoints.free_area_growth_m2=50,100,150").expect("axis");
        assert_eq!((axis.key.as_str(), axis.values.len()), (TABLE_2_KEY, 3));
        assert!(parse_axis("viewpoints.x").expect_err("no =").contains("expected PROCESS.KEY=VALUE"));
        assert!(parse_axis("viewpoints.x=1,,2").is_err());
    }

    #[test]
    fn the_grid_is_every_combination_with_distinct_folders() {
        let axes = [
            Axis { key: "viewpoints.a".into(), values: vec!["1".into(), "2".into()] },
            Axis { key: "planner.b".into(), values: vec!["[1,2]".into(), "[1;2]".into()] },
        ];
        let g = grid(&axes);
        assert_eq!(g.len(), 4);
        assert_eq!(g[0].sets, ["viewpoints.a=1", "planner.b=[1,2]"]);
        assert_eq!(g[1].sets, ["viewpoints.a=1", "planner.b=[1;2]"]);
        assert_eq!(g[0].folder, "viewpoints.a=1_planner.b=_1_2_");
        assert_eq!(g[1].folder, "viewpoints.a=1_planner.b=_1_2_-2");
        assert_eq!(g[0].label(), "a=1, b=[1,2]");
        assert_eq!(g[3].value("viewpoints.a"), Some("2"));
    }

    #[test]
    fn the_paper_table_2_applies_to_th_f_alone_with_int_geo() {
        let g = grid(&[Axis { key: TABLE_2_KEY.into(), values: vec!["50".into(), "100.0".into(), "120".into()] }]);
        assert_eq!(paper_table_2(&g[0], "A", "int-geo"), Some((11.0, 72.0)));
        assert_eq!(paper_table_2(&g[1], "B", "int-geo"), Some((3.5, 25.0)));
        assert_eq!(paper_table_2(&g[2], "A", "int-geo"), None);
        assert_eq!(paper_table_2(&g[0], "A", "int"), None);
        assert_eq!(paper_table_2(&g[0], "C", "int-geo"), None);
    }

    fn table(setting: &Setting, times: &[f64]) -> TableDoc {
        let settings = TableSettings { max_sim_time_s: 1800.0, sets: setting.sets.clone() };
        let rows = times
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let m = Mission {
                    env: "A".into(),
                    strategy: "int-geo".into(),
                    seed: i as u64 + 1,
                    settings: settings.clone(),
                };
                let report = serde_json::json!({
                    "status": "ok", "completed": true, "termination": "mission_done", "sim_time_s": t * 60.0,
                    "distance_m": 50.0, "collisions": 0,
                });
                TableRow::from_report(&m, &m.folder_name(), &report).expect("row")
            })
            .collect();
        TableDoc::new("Table 3", settings, rows, vec![])
    }

    #[test]
    fn a_sweep_finds_the_u_shape_and_compares_the_best_seed_by_seed() {
        let axis = Axis { key: TABLE_2_KEY.into(), values: vec!["50".into(), "100".into(), "150".into()] };
        let g = grid(std::slice::from_ref(&axis));
        let tables = vec![
            (g[0].clone(), table(&g[0], &[11.0, 12.0, 10.0, 12.5])),
            (g[1].clone(), table(&g[1], &[7.0, 8.0, 7.5, 12.0])),
            (g[2].clone(), table(&g[2], &[9.0, 9.5, 8.0, 9.0])),
        ];
        let doc = SweepDoc::new(vec![axis], vec![], &tables);
        let time = doc.shapes.iter().find(|s| s.figure == "time").expect("time");
        assert_eq!((time.best.as_str(), time.u_shaped), ("free_area_growth_m2=100", true));
        // 100 against 50: smaller on all four seeds (2/16); against 150: three of four.
        assert_eq!(time.against_best[0].setting, "free_area_growth_m2=50");
        assert_eq!((time.against_best[0].wins, time.against_best[0].n), (4, 4));
        assert_eq!(time.against_best[0].sign_p, Some(0.125));
        assert_eq!((time.against_best[1].wins, time.against_best[1].n), (3, 4));
        // Distance is flat: the first setting is "best" (ties), not U-shaped.
        let distance = doc.shapes.iter().find(|s| s.figure == "distance").expect("distance");
        assert!(!distance.u_shaped);
        let md = doc.markdown();
        assert!(
            md.contains("# Sweep of viewpoints.free_area_growth_m2 = 50, 100, 150: lockstep missions, seeds 1-4"),
            "{md}"
        );
        assert!(
            md.contains("| free_area_growth_m2=100 | A | int-geo | 4/4 | 8.6 ± 2.3 | 7.0 | 50.0 ± 0.0 | 56.0 |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| A | int-geo | time | free_area_growth_m2=100 | yes | free_area_growth_m2=50: 4/4, p 0.125 / 0.125;"
            ),
            "{md}"
        );
    }
}
