//! The missions of an experiment table: which there are (environments x strategies x seeds under
//! one set of settings), their folders, and what a folder holds.
//!
//! Every mission writes to its own folder, `OUT/<env>-<strategy>-s<seed>/`: `mission.json` (what
//! was asked, written before the run starts), then the run's outputs with `report.json`, the
//! source of truth for the table, and `outcome.json` (how the mission's process ended). A folder
//! is *finished* when its `report.json` is final (its status is not `running`, which the
//! checkpoints write, and the run was not interrupted), or when the mission failed before the
//! run could write one; only finished folders whose `mission.json` matches are kept when a table
//! resumes.
//!
//! This module decides; it reads folders but runs nothing (see `runner.rs`).

use crate::table::{TableRow, strategy_rank};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a mission folder records of its mission: `mission.json`.
pub const MISSION_FILE: &str = "mission.json";
/// How the mission's process ended: `outcome.json`.
pub const OUTCOME_FILE: &str = "outcome.json";
/// The run's report.
pub const REPORT_FILE: &str = "report.json";
/// The standard output and error of the mission's `vantage run`.
pub const LAUNCHER_LOG: &str = "launcher.log";

/// The settings every mission of one table shares.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TableSettings {
    /// Each mission ends at this simulated time.
    pub max_sim_time_s: f64,
    /// `PROCESS.KEY=VALUE` configuration overrides, in the order given.
    pub sets: Vec<String>,
}

/// One mission: an environment, a strategy and a seed, under the table's settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Mission {
    /// The `--env` argument: a built-in name or an environment file.
    pub env: String,
    pub strategy: String,
    pub seed: u64,
    #[serde(flatten)]
    pub settings: TableSettings,
}

/// `mission.json`: the mission and the command that runs it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MissionFile {
    #[serde(flatten)]
    pub mission: Mission,
    /// `vantage run ...` as the table started it (for the record; resuming compares the
    /// mission, not the command).
    pub command: Vec<String>,
}

/// `outcome.json`: how the mission's `vantage run` process ended.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Outcome {
    /// "exit 0", "exit 1", "signal 9", or "not started".
    pub exit: String,
    pub wall_time_s: f64,
    /// Why the mission failed, when it did and the run's report does not say.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// The short name of a built-in name or a file (`A` -> `A`, `envs/two_rooms.toml` ->
/// `two_rooms`), for folders and tables (a pipeline's file too).
pub fn env_name(name_or_path: &str) -> String {
    Path::new(name_or_path)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name_or_path.to_string())
}

impl Mission {
    pub fn env_name(&self) -> String {
        env_name(&self.env)
    }

    /// The mission's folder inside the table's: `<env>-<strategy>-s<seed>`.
    pub fn folder_name(&self) -> String {
        format!("{}-{}-s{}", self.env_name(), self.strategy, self.seed)
    }

    /// The arguments of `vantage run` for this mission, writing to `out` (without `run.mcap`
    /// unless `record`).
    pub fn run_args(&self, out: &Path, record: bool) -> Vec<String> {
        let mut args: Vec<String> = ["run", "--env", &self.env, "--pipeline", "mission", "--strategy", &self.strategy]
            .iter()
            .map(|s| s.to_string())
            .collect();
        args.extend(["--seed".into(), self.seed.to_string()]);
        args.extend(["--max-sim-time".into(), self.settings.max_sim_time_s.to_string()]);
        for set in &self.settings.sets {
            args.extend(["--set".into(), set.clone()]);
        }
        if !record {
            args.push("--no-record".into());
        }
        args.extend(["--progress".into(), "0".into(), "--out".into(), out.display().to_string()]);
        args
    }

    /// The arguments of the `vantage table` that runs this mission alone into its folder of
    /// `table_out` (and skips it when that folder already holds it, finished): the line
    /// `--emit-jobs` writes.
    pub fn job_args(&self, table_out: &Path, record: bool) -> Vec<String> {
        let mut args: Vec<String> = vec![
            "table".into(),
            "--envs".into(),
            self.env.clone(),
            "--strategies".into(),
            self.strategy.clone(),
            "--seeds".into(),
            self.seed.to_string(),
            "--max-sim-time".into(),
            self.settings.max_sim_time_s.to_string(),
        ];
        for set in &self.settings.sets {
            args.extend(["--set".into(), set.clone()]);
        }
        if !record {
            args.push("--no-record".into());
        }
        args.extend(["--out".into(), table_out.display().to_string(), "--missions-only".into()]);
        args
    }

    /// The order of a table: environment name, strategy (int, seq, int-geo, seq-geo, oracle, then any
    /// other by name), seed.
    pub fn sort_key(&self) -> (String, usize, String, u64) {
        (self.env_name(), strategy_rank(&self.strategy), self.strategy.clone(), self.seed)
    }
}

/// Every (environment, strategy, seed) of a table, in the table's order.
pub fn plan(envs: &[String], strategies: &[String], seeds: &[u64], settings: &TableSettings) -> Vec<Mission> {
    let mut missions: Vec<Mission> = envs
        .iter()
        .flat_map(|env| {
            strategies.iter().flat_map(move |strategy| {
                seeds.iter().map(move |&seed| Mission {
                    env: env.clone(),
                    strategy: strategy.clone(),
                    seed,
                    settings: settings.clone(),
                })
            })
        })
        .collect();
    missions.sort_by_key(Mission::sort_key);
    missions.dedup_by(|a, b| a.folder_name() == b.folder_name());
    missions
}

/// Parses seeds: `7`, `1-10`, `1,3,5` or a mix (`1-3,7`). Returns them sorted, each once.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    let expected = "expected a seed N, a range N-M or a comma-separated list of them, e.g. 1-10 or 1,3,5";
    let mut seeds = Vec::new();
    for part in text.split(',') {
        let part = part.trim();
        let number =
            |s: &str| s.trim().parse::<u64>().map_err(|_| format!("{s:?} in {text:?} is not a seed: {expected}"));
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (number(a)?, number(b)?);
                if a > b {
                    return Err(format!("the range {part:?} in {text:?} is empty ({a} > {b}): {expected}"));
                }
                if b - a >= 100_000 {
                    return Err(format!("the range {part:?} in {text:?} has more than 100000 seeds"));
                }
                seeds.extend(a..=b);
            }
            None => seeds.push(number(part)?),
        }
    }
    seeds.sort_unstable();
    seeds.dedup();
    Ok(seeds)
}

/// Seeds written compactly, ranges joined: `[1, 2, 3, 5]` -> `1-3,5`.
pub fn seeds_text(seeds: &[u64]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < seeds.len() {
        let mut j = i;
        while j + 1 < seeds.len() && seeds[j + 1] == seeds[j] + 1 {
            j += 1;
        }
        parts.push(if j == i { seeds[i].to_string() } else { format!("{}-{}", seeds[i], seeds[j]) });
        i = j + 1;
    }
    parts.join(",")
}

/// "seed 3" or "seeds 1-10", of [`seeds_text`].
pub fn seeds_phrase(seeds_text: &str) -> String {
    let several = seeds_text.contains(['-', ',']);
    format!("{} {seeds_text}", if several { "seeds" } else { "seed" })
}

/// A word for the shell as it is, or in single quotes.
pub fn shell_quote(word: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_./:=,+@%-".contains(c);
    if !word.is_empty() && word.chars().all(plain) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// A command line for the shell.
pub fn shell_line(program: &str, args: &[String]) -> String {
    std::iter::once(shell_quote(program)).chain(args.iter().map(|a| shell_quote(a))).collect::<Vec<_>>().join(" ")
}

/// What a mission's folder holds.
#[derive(Debug, Clone, PartialEq)]
pub enum FolderState {
    /// No folder, or an empty one.
    Absent,
    /// A folder with files but no `mission.json`: not a table's, left alone.
    Foreign,
    /// A mission with other settings: run again.
    Stale(String),
    /// Started, not finished (a checkpoint, an interrupted run, or no report): run again.
    Unfinished(String),
    /// Finished: the row for the table (its status is "ok" or "failed").
    Finished(Box<TableRow>),
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}:{}:{}: {e}", path.display(), e.line(), e.column()))
}

/// Reads `mission.json` in `dir`.
pub fn read_mission_file(dir: &Path) -> Result<MissionFile, String> {
    read_json(&dir.join(MISSION_FILE))
}

/// What `dir` holds for `mission` (`None`: whatever its `mission.json` says, as when
/// collecting).
pub fn inspect(dir: &Path, mission: Option<&Mission>) -> FolderState {
    let has_files = std::fs::read_dir(dir).is_ok_and(|mut entries| entries.next().is_some());
    if !has_files {
        return FolderState::Absent;
    }
    if !dir.join(MISSION_FILE).is_file() {
        return FolderState::Foreign;
    }
    let recorded = match read_mission_file(dir) {
        Ok(file) => file.mission,
        Err(e) => return FolderState::Stale(e),
    };
    if let Some(wanted) = mission
        && let Some(difference) = difference(&recorded, wanted)
    {
        return FolderState::Stale(difference);
    }
    let folder = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let report_path = dir.join(REPORT_FILE);
    if report_path.is_file() {
        let report: serde_json::Value = match read_json(&report_path) {
            Ok(v) => v,
            Err(e) => return FolderState::Finished(Box::new(TableRow::failed(&recorded, &folder, e))),
        };
        let field = |name: &str| report.get(name).and_then(|v| v.as_str()).unwrap_or("");
        if field("status") == "running" {
            return FolderState::Unfinished(format!("{} is a checkpoint (status running)", report_path.display()));
        }
        if field("termination") == "interrupted" {
            return FolderState::Unfinished("the run was interrupted".into());
        }
        return FolderState::Finished(Box::new(match TableRow::from_report(&recorded, &folder, &report) {
            Ok(row) => row,
            Err(e) => TableRow::failed(&recorded, &folder, format!("{}: {e}", report_path.display())),
        }));
    }
    match read_json::<Outcome>(&dir.join(OUTCOME_FILE)) {
        Ok(outcome) => {
            let reason = outcome.reason.unwrap_or_else(|| format!("{}: no {REPORT_FILE}", outcome.exit));
            FolderState::Finished(Box::new(TableRow::failed(&recorded, &folder, reason)))
        }
        Err(_) => FolderState::Unfinished(format!("no {REPORT_FILE} and no {OUTCOME_FILE}")),
    }
}

/// How `recorded` differs from `wanted`, if it does.
fn difference(recorded: &Mission, wanted: &Mission) -> Option<String> {
    let mut what = Vec::new();
    if recorded.env != wanted.env {
        what.push(format!("env {:?} instead of {:?}", recorded.env, wanted.env));
    }
    if recorded.strategy != wanted.strategy {
        what.push(format!("strategy {} instead of {}", recorded.strategy, wanted.strategy));
    }
    if recorded.seed != wanted.seed {
        what.push(format!("seed {} instead of {}", recorded.seed, wanted.seed));
    }
    if recorded.settings.max_sim_time_s != wanted.settings.max_sim_time_s {
        what.push(format!(
            "max_sim_time_s {} instead of {}",
            recorded.settings.max_sim_time_s, wanted.settings.max_sim_time_s
        ));
    }
    if recorded.settings.sets != wanted.settings.sets {
        what.push(format!("sets {:?} instead of {:?}", recorded.settings.sets, wanted.settings.sets));
    }
    (!what.is_empty()).then(|| format!("it was run with {}", what.join(", ")))
}

/// The mission folders under `dirs`: each one that holds `mission.json` itself, or else each of
/// its sub-folders that does. Sorted by path; an error names a folder with neither.
pub fn mission_folders(dirs: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut found = Vec::new();
    for dir in dirs {
        if dir.join(MISSION_FILE).is_file() {
            found.push(dir.clone());
            continue;
        }
        let entries = std::fs::read_dir(dir).map_err(|e| format!("cannot read the folder {}: {e}", dir.display()))?;
        let before = found.len();
        for entry in entries.flatten() {
            let path = entry.path();
            if path.join(MISSION_FILE).is_file() {
                found.push(path);
            }
        }
        if found.len() == before {
            return Err(format!(
                "{} holds no mission: expected a mission folder (with {MISSION_FILE}) or a folder of them",
                dir.display()
            ));
        }
    }
    found.sort();
    Ok(found)
}

/// Missions gathered from folders that ran anywhere, checked to form one table.
#[derive(Debug, Clone, PartialEq)]
pub struct Collected {
    pub settings: TableSettings,
    pub missions: Vec<(Mission, FolderState)>,
}

/// Reads every mission folder and checks that they share their settings and that no mission
/// appears twice; the missions come in the table's order.
pub fn collect(folders: &[PathBuf]) -> Result<Collected, String> {
    let mut missions: Vec<(Mission, PathBuf, FolderState)> = Vec::new();
    for dir in folders {
        let file = read_mission_file(dir)?;
        let state = inspect(dir, None);
        missions.push((file.mission, dir.clone(), state));
    }
    let Some((first, first_dir, _)) = missions.first() else {
        return Err("no mission folders to collect".into());
    };
    let (settings, first_dir) = (first.settings.clone(), first_dir.clone());
    for (m, dir, _) in &missions {
        if m.settings != settings {
            return Err(format!(
                "{} and {} belong to different tables: max_sim_time_s {} and sets {:?} against {} and {:?}",
                first_dir.display(),
                dir.display(),
                settings.max_sim_time_s,
                settings.sets,
                m.settings.max_sim_time_s,
                m.settings.sets
            ));
        }
    }
    missions.sort_by(|a, b| a.0.sort_key().cmp(&b.0.sort_key()).then_with(|| a.1.cmp(&b.1)));
    for pair in missions.windows(2) {
        if pair[0].0.folder_name() == pair[1].0.folder_name() {
            return Err(format!(
                "the mission {} is in both {} and {}: collect each once",
                pair[0].0.folder_name(),
                pair[0].1.display(),
                pair[1].1.display()
            ));
        }
    }
    Ok(Collected { settings, missions: missions.into_iter().map(|(m, _, s)| (m, s)).collect() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> TableSettings {
        TableSettings { max_sim_time_s: 600.0, sets: vec!["viewpoints.free_area_growth_m2=50".into()] }
    }

    fn mission(env: &str, strategy: &str, seed: u64) -> Mission {
        Mission { env: env.into(), strategy: strategy.into(), seed, settings: settings() }
    }

    /// A fresh folder under the system's temporary folder, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> TempDir {
            let dir = std::env::temp_dir().join(format!("vantage-missions-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).expect("temporary folder");
            TempDir(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn write(path: &Path, text: &str) {
        std::fs::create_dir_all(path.parent().expect("parent")).expect("folder");
        std::fs::write(path, text).expect("written");
    }

    fn write_mission(dir: &Path, m: &Mission) {
        let file = MissionFile { mission: m.clone(), command: m.run_args(dir, true) };
        write(&dir.join(MISSION_FILE), &serde_json::to_string_pretty(&file).expect("json"));
    }

    fn report(status: &str, termination: &str) -> String {
        serde_json::json!({
            "status": status, "termination": termination, "completed": termination == "mission_done",
            "sim_time_s": 540.0, "distance_m": 150.5, "collisions": 0, "wall_time_s": 20.0, "speedup": 27.0,
            "error": null,
        })
        .to_string()
    }

    #[test]
    fn seeds_are_single_ranges_or_lists_and_come_back_compact() {
        assert_eq!(parse_seeds("7"), Ok(vec![7]));
        assert_eq!(parse_seeds("1-4"), Ok(vec![1, 2, 3, 4]));
        assert_eq!(parse_seeds("5,1,3"), Ok(vec![1, 3, 5]));
        assert_eq!(parse_seeds("1-3, 7,2"), Ok(vec![1, 2, 3, 7]));
        assert_eq!(seeds_text(&[1, 2, 3, 5, 7, 8]), "1-3,5,7-8");
        assert_eq!(seeds_text(&[4]), "4");
        assert_eq!((seeds_phrase("4"), seeds_phrase("1-3,5")), ("seed 4".to_string(), "seeds 1-3,5".to_string()));
        let e = parse_seeds("1-x").expect_err("not a number");
        assert!(e.contains("\"x\" in \"1-x\" is not a seed") && e.contains("1-10"), "{e}");
        let e = parse_seeds("5-3").expect_err("empty range");
        assert!(e.contains("is empty (5 > 3)"), "{e}");
        assert!(parse_seeds("").is_err());
    }

    #[test]
    fn the_plan_has_every_environment_strategy_and_seed_once_in_table_order() {
        let plan = plan(
            &["B".into(), "A".into()],
            &["seq".into(), "int".into()],
            &[2, 1],
            &TableSettings { max_sim_time_s: 60.0, sets: vec![] },
        );
        let names: Vec<String> = plan.iter().map(Mission::folder_name).collect();
        assert_eq!(
            names,
            ["A-int-s1", "A-int-s2", "A-seq-s1", "A-seq-s2", "B-int-s1", "B-int-s2", "B-seq-s1", "B-seq-s2"]
        );
        assert_eq!(mission("envs/two_rooms.toml", "int-geo", 3).folder_name(), "two_rooms-int-geo-s3");
    }

    #[test]
    fn a_job_line_is_one_shell_command_that_runs_the_mission_alone() {
        let m = Mission {
            env: "my envs/it's.toml".into(),
            strategy: "int".into(),
            seed: 3,
            settings: TableSettings { max_sim_time_s: 1800.0, sets: vec!["planner.x=\"a b\"".into()] },
        };
        let line = shell_line("vantage", &m.job_args(Path::new("runs/table"), true));
        assert_eq!(
            line,
            "vantage table --envs 'my envs/it'\\''s.toml' --strategies int --seeds 3 --max-sim-time 1800 \
             --set 'planner.x=\"a b\"' --out runs/table --missions-only"
        );
        let run = m.run_args(Path::new("runs/table/it's-int-s3"), true);
        assert_eq!(run[..3], ["run", "--env", "my envs/it's.toml"]);
        assert!(run.ends_with(&["--progress".into(), "0".into(), "--out".into(), "runs/table/it's-int-s3".into()]));
        assert!(!run.contains(&"--no-record".to_string()));
        // Without the recording: the run and the job line both say so.
        assert!(m.run_args(Path::new("runs/x"), false).contains(&"--no-record".to_string()));
        let line = shell_line("vantage", &m.job_args(Path::new("runs/table"), false));
        assert!(line.ends_with("--no-record --out runs/table --missions-only"), "{line}");
    }

    #[test]
    fn a_folder_is_finished_only_with_a_final_report_of_the_same_mission() {
        let tmp = TempDir::new("states");
        let m = mission("A", "int", 1);
        let dir = tmp.0.join(m.folder_name());
        assert_eq!(inspect(&dir, Some(&m)), FolderState::Absent);
        write(&dir.join("report.json"), &report("ok", "mission_done"));
        assert_eq!(inspect(&dir, Some(&m)), FolderState::Foreign);
        write_mission(&dir, &m);
        let FolderState::Finished(row) = inspect(&dir, Some(&m)) else { panic!("finished") };
        assert_eq!((row.status.as_str(), row.completed, row.seed, row.distance_m), ("ok", true, 1, 150.5));
        assert_eq!(row.folder, "A-int-s1");
        // The same folder asked for with other settings is stale.
        let mut other = m.clone();
        other.settings.max_sim_time_s = 1800.0;
        let FolderState::Stale(why) = inspect(&dir, Some(&other)) else { panic!("stale") };
        assert!(why.contains("max_sim_time_s 600 instead of 1800"), "{why}");
        // A checkpoint and an interrupted run are unfinished.
        write(&dir.join("report.json"), &report("running", "running"));
        assert!(matches!(inspect(&dir, Some(&m)), FolderState::Unfinished(_)));
        write(&dir.join("report.json"), &report("ok", "interrupted"));
        assert!(matches!(inspect(&dir, Some(&m)), FolderState::Unfinished(_)));
        // A failed run is finished, with its error as the reason.
        let failed = report("failed", "process_failed").replace("\"error\":null", "\"error\":\"process slam died\"");
        write(&dir.join("report.json"), &failed);
        let FolderState::Finished(row) = inspect(&dir, Some(&m)) else { panic!("finished") };
        assert_eq!((row.status.as_str(), row.reason.as_deref()), ("failed", Some("process slam died")));
        // No report: unfinished, unless the outcome says why the mission failed.
        std::fs::remove_file(dir.join("report.json")).expect("removed");
        assert!(matches!(inspect(&dir, Some(&m)), FolderState::Unfinished(_)));
        let outcome = Outcome { exit: "exit 2".into(), wall_time_s: 0.1, reason: Some("bad --set".into()) };
        write(&dir.join(OUTCOME_FILE), &serde_json::to_string(&outcome).expect("json"));
        let FolderState::Finished(row) = inspect(&dir, Some(&m)) else { panic!("finished") };
        assert_eq!(row.reason.as_deref(), Some("bad --set"));
    }

    #[test]
    fn a_report_missing_a_field_fails_the_mission_naming_the_file_and_the_field() {
        let tmp = TempDir::new("badreport");
        let m = mission("A", "seq", 2);
        let dir = tmp.0.join(m.folder_name());
        write_mission(&dir, &m);
        write(
            &dir.join("report.json"),
            r#"{"status": "ok", "termination": "mission_done", "completed": true, "collisions": 0}"#,
        );
        let FolderState::Finished(row) = inspect(&dir, Some(&m)) else { panic!("finished") };
        let reason = row.reason.expect("a reason");
        assert!(reason.contains("report.json") && reason.contains("sim_time_s"), "{reason}");
        assert_eq!(row.status, "failed");
    }

    #[test]
    fn collecting_checks_the_settings_and_refuses_a_mission_twice() {
        let tmp = TempDir::new("collect");
        let (a, b) = (tmp.0.join("here"), tmp.0.join("there"));
        for (root, m) in [(&a, mission("A", "int", 1)), (&a, mission("A", "seq", 1)), (&b, mission("A", "int", 2))] {
            let dir = root.join(m.folder_name());
            write_mission(&dir, &m);
            write(&dir.join("report.json"), &report("ok", "mission_done"));
        }
        let folders = mission_folders(&[a.clone(), b.join("A-int-s2")]).expect("folders");
        assert_eq!(folders.len(), 3);
        let c = collect(&folders).expect("one table");
        let names: Vec<String> = c.missions.iter().map(|(m, _)| m.folder_name()).collect();
        assert_eq!(names, ["A-int-s1", "A-int-s2", "A-seq-s1"]);
        assert_eq!(c.settings, settings());
        // The same mission from two places.
        let twice = [folders.clone(), vec![a.join("A-int-s1")]].concat();
        assert!(collect(&twice).expect_err("twice").contains("A-int-s1 is in both"));
        // Other settings.
        let mut other = mission("B", "int", 1);
        other.settings.max_sim_time_s = 60.0;
        write_mission(&b.join("B-int-s1"), &other);
        let e = collect(&[folders, vec![b.join("B-int-s1")]].concat()).expect_err("two tables");
        assert!(e.contains("belong to different tables"), "{e}");
        let e = mission_folders(&[tmp.0.join("nowhere")]).expect_err("no folder");
        assert!(e.contains("cannot read the folder"), "{e}");
    }
}
