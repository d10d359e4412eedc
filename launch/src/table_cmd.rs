//! `vantage table` and `vantage sweep`: their arguments, and the glue between the missions
//! (`missions.rs`), the runner (`runner.rs`), the statistics (`table.rs`, `sweep.rs`) and the
//! plots (`plot.rs`).

use crate::launchfile::LaunchFile;
use crate::missions::{self, FolderState, Mission, TableSettings};
use crate::runner::{self, MissionJob, RunnerConfig};
use crate::sweep::{self, SweepDoc};
use crate::table::{ALL_STRATEGIES, Missing, TableDoc};
use anyhow::{Context, bail};
use std::io::Write;
use std::path::{Path, PathBuf};
use vantage_runtime::write_atomic;

/// Seeds as given to `--seeds`: sorted, each once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(pub Vec<u64>);

fn parse_seeds_arg(text: &str) -> Result<Seeds, String> {
    missions::parse_seeds(text).map(Seeds)
}

/// The missions of a table or of each setting of a sweep: every environment x strategy x seed.
#[derive(Debug, Clone, clap::Args)]
pub struct MissionArgs {
    /// Environments, comma-separated (built-in names or files).
    #[arg(long, value_delimiter = ',', default_value = "A,B,C,D")]
    pub envs: Vec<String>,
    /// Strategies, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "int,seq,int-geo,seq-geo", value_parser = ALL_STRATEGIES)]
    pub strategies: Vec<String>,
    /// Seeds: one (`3`), a range (`1-10`), a list (`1,3,5`) or a mix (`1-4,9`) [default: 1].
    #[arg(long, value_parser = parse_seeds_arg, conflicts_with = "seed")]
    pub seeds: Option<Seeds>,
    /// One seed: the same as `--seeds N`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Each mission ends at this simulated time, seconds.
    #[arg(long, default_value_t = 1800.0)]
    pub max_sim_time: f64,
    /// The missions write no run.mcap (their recorder stage is left out, about 17 MB a mission
    /// less). Lockstep results do not depend on it, so a resumed table keeps missions either way.
    #[arg(long)]
    pub no_record: bool,
}

#[derive(Debug, Clone, clap::Args)]
pub struct TableArgs {
    #[command(flatten)]
    pub missions: MissionArgs,
    /// Output folder: one folder per mission (ENV-STRATEGY-sSEED) and the table [default:
    /// runs/table-sSEEDS, or runs/table-collected with --collect].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Set one key of one process's configuration in every mission, e.g.
    /// `viewpoints.free_area_growth_m2=50` (may be repeated).
    #[arg(long = "set", value_name = "PROCESS.KEY=VALUE")]
    pub sets: Vec<String>,
    /// Missions run at once, each its own `vantage run` (its own processes and iceoryx2 prefix).
    /// Lockstep results do not depend on it.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Run again the missions whose folder holds a failed run (by default every finished
    /// mission is kept, failed or not).
    #[arg(long)]
    pub retry_failed: bool,
    /// Run nothing: write one shell command per mission to FILE (for a Slurm array job, GNU
    /// parallel or any batch system; see scripts/slurm/table-array.sh). Each line runs its
    /// mission into its own folder of --out, from the folder the table was asked in, with
    /// `vantage` on PATH.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["collect", "missions_only"])]
    pub emit_jobs: Option<PathBuf>,
    /// Run nothing: make the table (table.md, table.json, table.svg in --out) from mission
    /// folders that ran anywhere: each DIR a mission folder or a folder of them.
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["missions_only", "seeds", "seed", "envs", "strategies", "sets"])]
    pub collect: Vec<PathBuf>,
    /// Run the missions into their folders but write no table: what each line of --emit-jobs
    /// runs. A mission already finished in its folder is not run again.
    #[arg(long)]
    pub missions_only: bool,
}

/// The table's title, in its Markdown, JSON and plot.
const TITLE: &str = "Table 3";

/// Runs `vantage table`; returns the exit code: 0 when every mission ran, 1 when any failed,
/// 130 when the table was interrupted.
pub fn table_command(args: TableArgs) -> anyhow::Result<i32> {
    if !args.collect.is_empty() {
        let out = args.out.unwrap_or_else(|| PathBuf::from("runs/table-collected"));
        return collect_command(&args.collect, &out);
    }
    let common =
        Common::check(args.missions.max_sim_time, args.jobs, args.missions.seeds.as_ref(), args.missions.seed)?;
    let settings = TableSettings { max_sim_time_s: args.missions.max_sim_time, sets: args.sets.clone() };
    check_missions(&args.missions.envs, &args.missions.strategies, &settings.sets)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/table-s{}", common.seeds_folder())));
    let group = Group {
        plan: missions::plan(&args.missions.envs, &args.missions.strategies, &common.seeds, &settings),
        out: out.clone(),
        settings,
    };
    let groups = [group];
    if let Some(file) = &args.emit_jobs {
        let then = format!("vantage table --collect {0} --out {0}", out.display());
        return emit_jobs(&groups, file, &then, !args.missions.no_record);
    }
    let write = |quiet: bool| -> anyhow::Result<()> {
        if args.missions_only {
            return Ok(());
        }
        let doc = groups[0].table();
        write_table(&groups[0].out, &doc)?;
        if !quiet {
            print!("{}", doc.markdown());
            eprintln!("[vantage] table.md, table.json and table.svg in {}", out.display());
        }
        Ok(())
    };
    execute(&out, &groups, args.jobs, args.retry_failed, !args.missions.no_record, write)
}

/// The arguments every table and sweep checks.
struct Common {
    seeds: Vec<u64>,
}

impl Common {
    fn check(max_sim_time: f64, jobs: usize, seeds: Option<&Seeds>, seed: Option<u64>) -> anyhow::Result<Common> {
        if max_sim_time.is_nan() || max_sim_time <= 0.0 {
            bail!("--max-sim-time must be positive, got {max_sim_time}");
        }
        if jobs == 0 {
            bail!("--jobs must be at least 1");
        }
        let seeds = match (seeds, seed) {
            (Some(Seeds(seeds)), _) => seeds.clone(),
            (None, Some(seed)) => vec![seed],
            (None, None) => vec![1],
        };
        Ok(Common { seeds })
    }

    /// The seeds in a folder name: `1-10`, `1_3_5`.
    fn seeds_folder(&self) -> String {
        missions::seeds_text(&self.seeds).replace(',', "_")
    }
}

/// One table's missions, folder and settings.
struct Group {
    plan: Vec<Mission>,
    out: PathBuf,
    settings: TableSettings,
}

impl Group {
    /// The table of what the folder holds of the plan's missions.
    fn table(&self) -> TableDoc {
        table_of(&self.plan, &self.out, &self.settings)
    }
}

/// Runs the groups' missions in one pool of `jobs`, calling `write` after each mission (quiet)
/// and at the end; returns the exit code.
fn execute(
    place: &Path,
    groups: &[Group],
    jobs: usize,
    retry_failed: bool,
    record: bool,
    write: impl Fn(bool) -> anyhow::Result<()>,
) -> anyhow::Result<i32> {
    for g in groups {
        std::fs::create_dir_all(&g.out).with_context(|| format!("cannot create {}", g.out.display()))?;
    }
    let config = RunnerConfig {
        jobs,
        program: std::env::current_exe().context("cannot find the vantage executable")?,
        retry_failed,
        record,
    };
    let all: Vec<MissionJob> = groups
        .iter()
        .flat_map(|g| g.plan.iter().map(|m| MissionJob { mission: m.clone(), dir: g.out.join(m.folder_name()) }))
        .collect();
    let summary = runner::run_missions(place, &all, &config, || {
        if let Err(e) = write(true) {
            eprintln!("[vantage] {e:#}");
        }
    })?;
    write(false)?;
    eprintln!(
        "[vantage] table: {} kept, {} run, {} failed, {} not run{}",
        summary.kept,
        summary.done,
        summary.failed,
        summary.not_run,
        if summary.interrupted { " (interrupted: run the same command again to resume)" } else { "" }
    );
    let any_failed = groups.iter().any(|g| table_failed(&g.plan, &g.out));
    Ok(if summary.interrupted {
        130
    } else if summary.failed > 0 || summary.not_run > 0 || any_failed {
        1
    } else {
        0
    })
}

/// Every environment resolves and every strategy's configuration with the overrides is valid:
/// checked once, before any mission starts, so that a typo does not fail every mission.
fn check_missions(envs: &[String], strategies: &[String], sets: &[String]) -> anyhow::Result<()> {
    for env in envs {
        vantage_world::Environment::resolve(env).map_err(|e| anyhow::anyhow!("--envs {env}: {}", e.message))?;
    }
    for strategy in strategies {
        let mut launch = LaunchFile::load("mission")?;
        launch.set_config("planner", "strategy", toml::Value::String(strategy.clone()))?;
        for set in sets {
            launch.set_from_arg(set).with_context(|| format!("--set {set}"))?;
        }
        launch.check_configs().with_context(|| format!("the mission pipeline with --strategy {strategy}"))?;
    }
    Ok(())
}

/// Whether a kept mission of the plan failed.
fn table_failed(plan: &[Mission], out: &Path) -> bool {
    plan.iter().any(|m| match missions::inspect(&out.join(m.folder_name()), Some(m)) {
        FolderState::Finished(row) => row.status != "ok",
        _ => true,
    })
}

/// The table of what `out` holds of the plan's missions.
fn table_of(plan: &[Mission], out: &Path, settings: &TableSettings) -> TableDoc {
    let mut rows = Vec::new();
    let mut missing = Vec::new();
    for m in plan {
        let folder = m.folder_name();
        match missions::inspect(&out.join(&folder), Some(m)) {
            FolderState::Finished(row) => rows.push(*row),
            state => missing.push(Missing { folder, why: why_missing(&state) }),
        }
    }
    TableDoc::new(TITLE, settings.clone(), rows, missing)
}

fn why_missing(state: &FolderState) -> String {
    match state {
        FolderState::Absent => "not run".into(),
        FolderState::Foreign => "its folder holds files that are not a mission's".into(),
        FolderState::Stale(why) => format!("not run with these settings ({why})"),
        FolderState::Unfinished(why) => format!("not finished ({why})"),
        FolderState::Finished(_) => "finished".into(),
    }
}

/// Writes table.md, table.json and table.svg into `out`.
pub fn write_table(out: &Path, doc: &TableDoc) -> anyhow::Result<()> {
    write_atomic(&out.join("table.md"), |w| w.write_all(doc.markdown().as_bytes()))?;
    write_atomic(&out.join("table.json"), |w| w.write_all(doc.to_json().as_bytes()))?;
    let svg = crate::plot::table_svg(doc).map_err(|e| anyhow::anyhow!("cannot draw table.svg: {e}"))?;
    write_atomic(&out.join("table.svg"), |w| w.write_all(svg.as_bytes()))?;
    Ok(())
}

/// `--emit-jobs FILE`: one line per mission.
fn emit_jobs(groups: &[Group], file: &Path, then: &str, record: bool) -> anyhow::Result<i32> {
    let lines: Vec<String> = groups
        .iter()
        .flat_map(|g| g.plan.iter().map(|m| missions::shell_line("vantage", &m.job_args(&g.out, record))))
        .collect();
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    write_atomic(file, |w| w.write_all(text.as_bytes()))?;
    eprintln!(
        "[vantage] {} missions, one command a line, in {}; run them from this folder with vantage on PATH \
         (e.g. sbatch --array=1-{} scripts/slurm/table-array.sh {}), then {then}",
        lines.len(),
        file.display(),
        lines.len(),
        file.display(),
    );
    Ok(0)
}

/// `--collect DIR...`: the table of mission folders that ran anywhere.
fn collect_command(dirs: &[PathBuf], out: &Path) -> anyhow::Result<i32> {
    let folders = missions::mission_folders(dirs).map_err(anyhow::Error::msg)?;
    let collected = missions::collect(&folders).map_err(anyhow::Error::msg)?;
    let mut rows = Vec::new();
    let mut missing = Vec::new();
    for (m, state) in collected.missions {
        match state {
            FolderState::Finished(row) => rows.push(*row),
            state => missing.push(Missing { folder: m.folder_name(), why: why_missing(&state) }),
        }
    }
    let failed = missing.len() + rows.iter().filter(|r| r.status != "ok").count();
    let doc = TableDoc::new(TITLE, collected.settings, rows, missing);
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    write_table(out, &doc)?;
    print!("{}", doc.markdown());
    eprintln!(
        "[vantage] {} mission folders collected ({} not finished or failed); table.md, table.json and table.svg in {}",
        folders.len(),
        failed,
        out.display()
    );
    Ok(if failed > 0 { 1 } else { 0 })
}

#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// A configuration key and its values, `PROCESS.KEY=V1,V2,...` (commas inside brackets or
    /// quotes belong to the value). May be repeated: the settings are every combination of the
    /// keys with several values; a key with one value is set in every setting.
    #[arg(long = "set", value_name = "PROCESS.KEY=V1,V2,...", required = true)]
    pub sets: Vec<String>,
    #[command(flatten)]
    pub missions: MissionArgs,
    /// Output folder: a table folder per setting, and sweep.md, sweep.json, sweep.svg
    /// [default: runs/sweep-sSEEDS].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Missions run at once, over all the settings.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Run again the missions whose folder holds a failed run.
    #[arg(long)]
    pub retry_failed: bool,
    /// Run nothing: write one shell command per mission of every setting to FILE (see `vantage
    /// table --emit-jobs`); run the same sweep again afterwards to write the tables.
    #[arg(long, value_name = "FILE")]
    pub emit_jobs: Option<PathBuf>,
}

/// Runs `vantage sweep`: a table per setting, then the summary across them.
pub fn sweep_command(args: SweepArgs) -> anyhow::Result<i32> {
    let common =
        Common::check(args.missions.max_sim_time, args.jobs, args.missions.seeds.as_ref(), args.missions.seed)?;
    let mut axes = Vec::new();
    let mut fixed = Vec::new();
    for set in &args.sets {
        let axis = sweep::parse_axis(set).map_err(anyhow::Error::msg)?;
        match axis.values.as_slice() {
            [one] => fixed.push(format!("{}={one}", axis.key)),
            _ => axes.push(axis),
        }
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/sweep-s{}", common.seeds_folder())));
    let settings = sweep::grid(&axes);
    let mut groups = Vec::new();
    for setting in &settings {
        let sets: Vec<String> = fixed.iter().chain(&setting.sets).cloned().collect();
        check_missions(&args.missions.envs, &args.missions.strategies, &sets)
            .with_context(|| format!("the setting {}", setting.label()))?;
        let table_settings = TableSettings { max_sim_time_s: args.missions.max_sim_time, sets };
        groups.push(Group {
            plan: missions::plan(&args.missions.envs, &args.missions.strategies, &common.seeds, &table_settings),
            out: out.join(&setting.folder),
            settings: table_settings,
        });
    }
    eprintln!(
        "[vantage] sweep: {} settings ({}) in {}",
        settings.len(),
        settings.iter().map(|s| s.label()).collect::<Vec<_>>().join("; "),
        out.display()
    );
    if let Some(file) = &args.emit_jobs {
        return emit_jobs(
            &groups,
            file,
            "run this sweep again (it runs only what is not finished) to write its tables",
            !args.missions.no_record,
        );
    }
    let write = |quiet: bool| -> anyhow::Result<()> {
        let tables: Vec<(sweep::Setting, TableDoc)> =
            settings.iter().zip(&groups).map(|(s, g)| (s.clone(), g.table())).collect();
        for ((_, doc), g) in tables.iter().zip(&groups) {
            write_table(&g.out, doc)?;
        }
        let doc = SweepDoc::new(axes.clone(), fixed.clone(), &tables);
        write_atomic(&out.join("sweep.md"), |w| w.write_all(doc.markdown().as_bytes()))?;
        write_atomic(&out.join("sweep.json"), |w| w.write_all(doc.to_json().as_bytes()))?;
        let svg = crate::plot::sweep_svg(&doc).map_err(|e| anyhow::anyhow!("cannot draw sweep.svg: {e}"))?;
        write_atomic(&out.join("sweep.svg"), |w| w.write_all(svg.as_bytes()))?;
        if !quiet {
            print!("{}", doc.markdown());
            eprintln!(
                "[vantage] sweep.md, sweep.json and sweep.svg in {}, a table in each setting's folder",
                out.display()
            );
        }
        Ok(())
    };
    execute(&out, &groups, args.jobs, args.retry_failed, !args.missions.no_record, write)
}
