//! The launcher `vantage`: runs pipelines of processes described by launch files, lists and
//! checks environments.
//!
//! Architecture invariant: the launcher is the evaluator. It may read ground truth (the
//! environment and the simulator's ground-truth pose) to score a run, but it never feeds
//! anything back into the pipeline except the clock's start and stop commands.

pub mod checkpoint;
pub mod contract;
pub mod eval;
pub mod import;
pub mod launchfile;
pub mod missions;
pub mod observable;
pub mod oracle;
pub mod plot;
pub mod profile;
pub mod python_contract;
pub mod recorder;
pub mod report;
pub mod run;
pub mod runner;
pub mod stall;
pub mod stats;
pub mod surfaces;
pub mod sweep;
pub mod table;
pub mod table_cmd;
pub mod timeline;
pub mod usage;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::PathBuf;
use vantage_runtime::write_atomic;
use vantage_world::{Environment, GroundTruthGrid};

#[derive(Debug, Parser)]
#[command(
    name = "vantage",
    version,
    about = "Indoor semantic mapping by a mobile robot: run pipelines, list environments"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Cmd,
}

#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// Run a pipeline on an environment and write its outputs to a folder.
    Run(RunArgs),
    /// List the built-in environments: A-D and the imported real plans.
    Envs {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Print the contract a replacement process follows: every service with its settings and who
    /// publishes and subscribes it in each built-in pipeline, every message's layout (offsets,
    /// types, units), the codes, and the lockstep protocol (the same as shared/msg/contract.md).
    Contract {
        /// Print JSON (as in shared/msg/contract.json) instead of Markdown.
        #[arg(long, conflicts_with = "python")]
        json: bool,
        /// Print a Python module of ctypes structures (as in python/vantage_stage/messages.py).
        #[arg(long)]
        python: bool,
    },
    /// Where a run's time went, from its report.json: per stage tick compute, CPU time, peak
    /// memory, share of the clock and deadline misses; compute per output; hop latency per input;
    /// and the laser and camera chains end to end.
    Profile {
        /// A run's output folder (or its report.json).
        run_dir: PathBuf,
    },
    /// Remove the iceoryx2 resources of runs whose launcher is gone (iceoryx2's dead-node
    /// cleanup, then the run's remaining files), and say what was removed. `vantage run` does the
    /// same before it starts.
    Clean {
        /// Clean this prefix (for example one given to `vantage run --run-prefix`) even when it
        /// is not a launcher's, provided none of its nodes is alive.
        #[arg(long)]
        prefix: Option<String>,
    },
    /// Check an environment file and summarise it.
    CheckEnv { file: PathBuf },
    /// Import a real floor plan as an environment file: walls, the robot's start and, with
    /// `--furnish SEED`, seeded furniture and objects where the robot reaches them.
    Import {
        #[command(subcommand)]
        source: import::ImportCmd,
    },
    /// Run the SLAM library on a CARMEN log (FLASER and ODOM lines) and score it against the
    /// log's poses; writes slam_eval.json and map.pgm + map.yaml.
    SlamLog {
        file: PathBuf,
        /// Odometry noise as a fraction of each step's translation and rotation (0 for none).
        #[arg(long, default_value_t = 0.05)]
        odom_noise: f64,
        /// Give SLAM no odometry at all.
        #[arg(long)]
        scans_only: bool,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder [default: runs/slam-log-FILE].
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Compute the viewpoint sets on a saved map and draw them (frontiers, informative band,
    /// skeleton, candidates, V_c with what they cover, V_e, V_v with their disks).
    Viewpoints {
        /// The map's YAML (ROS map_server format), e.g. a run's map.yaml.
        #[arg(long)]
        map: PathBuf,
        /// A run's semantic_map.json: its unverified low-confidence objects get V_v.
        #[arg(long)]
        objects: Option<PathBuf>,
        /// The robot's position, `X,Y` in metres.
        #[arg(long, value_parser = parse_xy)]
        pose: [f64; 2],
        #[arg(long)]
        out: PathBuf,
        /// Pixels per cell in the drawing.
        #[arg(long, default_value_t = 2)]
        scale: usize,
    },
    /// The paper's experiment (Table 3): a lockstep mission of every strategy on every
    /// environment and seed, N at once, resuming what the output folder holds; writes each
    /// mission's folder, then table.md, table.json and table.svg (mean and spread per cell, win
    /// counts and paired tests per pair, beside the paper's figures). Or writes the missions as
    /// job lines for a batch system (--emit-jobs), or the table of folders that ran elsewhere
    /// (--collect).
    Table(table_cmd::TableArgs),
    /// A grid of configuration settings (`--set KEY=V1,V2,...`), each a table of lockstep
    /// missions in its own folder, and sweep.md, sweep.json and sweep.svg across them (the
    /// paper's Table 2 beside th_f = viewpoints.free_area_growth_m2 with int-geo).
    Sweep(table_cmd::SweepArgs),
    /// Solve a TSPLIB instance (EUC_2D, closed tour) with the planner's solver; print its length.
    Tsp {
        file: PathBuf,
        /// Also compare with an optimal tour file (TSPLIB .opt.tour).
        #[arg(long)]
        opt_tour: Option<PathBuf>,
        /// Nearest-neighbour starts of the heuristic.
        #[arg(long, default_value_t = 10)]
        starts: usize,
    },
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A built-in environment (A, B, C, D, houseexpo-0000, kth-52, kth-53) or an environment file.
    #[arg(long, default_value = "A")]
    pub env: String,
    /// A built-in pipeline (drive, slam, semantic, mission) or a launch file [default: mission with --strategy,
    /// else drive].
    #[arg(long)]
    pub pipeline: Option<String>,
    /// The planner's strategy: int, seq, int-geo, seq-geo or oracle (the map known from the start; implies the mission pipeline).
    #[arg(long, value_parser = ["int", "seq", "int-geo", "seq-geo", "oracle"])]
    pub strategy: Option<String>,
    /// End the run at this simulated time, seconds (the paper's slowest mission took 32 min).
    #[arg(long, default_value_t = 1800.0)]
    pub max_sim_time: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder [default: runs/ENV-PIPELINE-sSEED].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Clock mode: lockstep (deterministic, as fast as the stages allow) or realtime.
    #[arg(long, value_enum, default_value_t = ClockArg::Lockstep)]
    pub clock: ClockArg,
    /// Real-time factor in realtime mode (2.0 runs twice as fast as the wall clock).
    #[arg(long, default_value_t = 1.0)]
    pub rtf: f64,
    /// Replace one process of the pipeline: NAME=COMMAND (may be repeated).
    #[arg(long = "swap", value_name = "NAME=COMMAND")]
    pub swaps: Vec<String>,
    /// Set one key of one process's configuration, e.g. `viewpoints.free_area_growth_m2=50`
    /// (may be repeated; the value is TOML).
    #[arg(long = "set", value_name = "PROCESS.KEY=VALUE")]
    pub sets: Vec<String>,
    /// Seconds the processes may take to become ready.
    #[arg(long, default_value_t = 60.0)]
    pub ready_timeout: f64,
    /// Print a progress line every this many wall seconds (0 for none).
    #[arg(long, default_value_t = 5.0)]
    pub progress: f64,
    /// trace.json covers the last this many seconds of simulated time.
    #[arg(long, default_value_t = 60.0)]
    pub trace_window: f64,
    /// In lockstep, stop the run and name the stage when no tick has completed for this many
    /// seconds of wall time.
    #[arg(long, default_value_t = 10.0)]
    pub stall_timeout: f64,
    /// The run's iceoryx2 prefix [default: one no other run uses]. For a process that joins from
    /// outside, such as the iceoryx2 tunnel of a stage on another host (`scripts/tunnel`); the
    /// caller keeps it unique, and the run removes its files at the end as usual.
    #[arg(long, value_name = "PREFIX")]
    pub run_prefix: Option<String>,
    /// Leave out the pipeline's `recorder` process (no run.mcap).
    #[arg(long, conflicts_with = "foxglove")]
    pub no_record: bool,
    /// Serve the recording live over the Foxglove WebSocket protocol on this port [default
    /// port: 8765], for Foxglove's "Open connection"; best with `--clock realtime`.
    #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "8765")]
    pub foxglove: Option<u16>,
    /// The address the live view listens on: this machine only by default; 0.0.0.0 for a
    /// viewer on another machine.
    #[arg(long, value_name = "ADDRESS", default_value = "127.0.0.1", requires = "foxglove")]
    pub foxglove_host: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClockArg {
    Lockstep,
    Realtime,
}

/// Runs the command line; returns the process exit code.
pub fn main_with(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Cmd::Run(args) => run_command(args),
        Cmd::Envs { json } => {
            print!("{}", envs_listing(json)?);
            Ok(0)
        }
        Cmd::Clean { prefix } => {
            let reports = run::clean_dead_runs(prefix.as_deref())?;
            for r in &reports {
                println!("{}", run::clean_line(r));
            }
            if reports.is_empty() {
                println!("nothing to clean");
            }
            Ok(0)
        }
        Cmd::Profile { run_dir } => {
            let path = if run_dir.is_dir() { run_dir.join("report.json") } else { run_dir };
            let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
            let report: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a report (JSON expected)", path.display()))?;
            print!("{}", profile::profile_text(&report));
            Ok(0)
        }
        Cmd::Contract { json, python } => {
            let doc = contract::document()?;
            let text = match (json, python) {
                (true, _) => contract::to_json(&doc)?,
                (_, true) => python_contract::to_python(&doc),
                _ => contract::to_markdown(&doc),
            };
            print!("{text}");
            Ok(0)
        }
        Cmd::SlamLog { file, odom_noise, scans_only, seed, out } => {
            slam_log_command(&file, odom_noise, scans_only, seed, out)
        }
        Cmd::Viewpoints { map, objects, pose, out, scale } => {
            viewpoints_command(&map, objects.as_deref(), pose, &out, scale)
        }
        Cmd::Tsp { file, opt_tour, starts } => tsp_command(&file, opt_tour.as_deref(), starts),
        Cmd::Table(args) => table_cmd::table_command(args),
        Cmd::Sweep(args) => table_cmd::sweep_command(args),
        Cmd::Import { source } => import::run(source),
        Cmd::CheckEnv { file } => match Environment::load(&file) {
            Ok(env) => {
                println!("{}: ok: {}", file.display(), summary_line(&env));
                Ok(0)
            }
            Err(e) => {
                eprintln!("{e}");
                Ok(1)
            }
        },
    }
}

fn parse_xy(s: &str) -> Result<[f64; 2], String> {
    let (x, y) = s.split_once(',').ok_or_else(|| format!("expected X,Y, got {s:?}"))?;
    let parse = |v: &str| v.trim().parse::<f64>().map_err(|e| format!("{v:?} in {s:?}: {e}"));
    Ok([parse(x)?, parse(y)?])
}

fn slam_log_command(
    file: &std::path::Path,
    noise: f64,
    scans_only: bool,
    seed: u64,
    out: Option<PathBuf>,
) -> anyhow::Result<i32> {
    anyhow::ensure!(noise.is_finite() && noise >= 0.0, "--odom-noise must be a non-negative number, got {noise}");
    let stem = file.file_name().map(|n| n.to_string_lossy().replace(".gz", "").replace(".log", "")).unwrap_or_default();
    let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/slam-log-{stem}")));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let log = vantage_slam::carmen::read_carmen_file(file)?;
    let config =
        vantage_slam::eval::LogRunConfig { odom_noise_fraction: noise, scans_only, seed, ..Default::default() };
    let run = vantage_slam::eval::run_log(&log, &config)?;
    let json = serde_json::to_string_pretty(&run.eval)? + "\n";
    write_atomic(&out.join("slam_eval.json"), |w| w.write_all(json.as_bytes()))?;
    vantage_slam::write_map_yaml_pgm(&run.slam.occupancy(), &out.join("map"), &vantage_slam::MapThresholds::default())?;
    println!("{json}");
    eprintln!("[vantage] slam_eval.json, map.pgm and map.yaml in {}", out.display());
    Ok(0)
}

fn viewpoints_command(
    map: &std::path::Path,
    objects: Option<&std::path::Path>,
    pose: [f64; 2],
    out: &std::path::Path,
    scale: usize,
) -> anyhow::Result<i32> {
    let grid = vantage_slam::read_map_yaml(map)?;
    let classes = vantage_detector::ClassTable::builtin()?;
    let reports = match objects {
        None => Vec::new(),
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            let file: vantage_detector::SemanticMapFile = serde_json::from_str(&text)
                .map_err(|e| anyhow::anyhow!("{}:{}:{}: {e}", path.display(), e.line(), e.column()))?;
            file.objects
                .iter()
                .map(|o| vantage_viewpoints::ObjectReport {
                    id: o.id,
                    position: [o.x, o.y],
                    height_m: o.z,
                    low_confidence: o.low_confidence,
                    verified: o.verified,
                    verify_distance_m: classes.d_verify_m(o.class_id),
                    seen_from_rad: None,
                })
                .collect()
        }
    };
    let cfg = vantage_viewpoints::ViewpointConfig::default();
    let layers = vantage_viewpoints::inspect(&grid, &reports, pose, &cfg)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let png = out.join("viewpoints.png");
    vantage_viewpoints::draw_png(&png, &layers, scale.max(1))?;
    use vantage_viewpoints::ViewpointKind;
    let ve = layers.viewpoints(ViewpointKind::Exploration).next();
    let sets = &layers.sets;
    let solver = layers.coverage.as_ref().map_or("no V_c generation".to_string(), |c| {
        format!("greedy {}, exact {}", c.greedy_count, c.exact_count.map_or("-".to_string(), |n| n.to_string()))
    });
    println!(
        "V_e: {}; V_c: {} viewpoints ({solver}), targets {} (covered {}, coverable {}, uncoverable {}); V_v: {} viewpoints, {} unverifiable; drawn to {}",
        ve.map_or("none (exploration complete)".to_string(), |v| format!("({:.2}, {:.2})", v.pos[0], v.pos[1])),
        layers.viewpoints(ViewpointKind::Coverage).count(),
        layers.targets.len(),
        sets.n_targets_covered,
        sets.n_targets_coverable,
        sets.n_targets_uncoverable,
        layers.viewpoints(ViewpointKind::Verification).count(),
        sets.n_objects_unverifiable,
        png.display()
    );
    Ok(0)
}

fn tsp_command(file: &std::path::Path, opt_tour: Option<&std::path::Path>, starts: usize) -> anyhow::Result<i32> {
    use vantage_planner::tsplib;
    let config = vantage_planner::tsp::ClosedConfig { n_starts: starts.max(1), ..Default::default() };
    let solved = tsplib::solve_file(file, &config)?;
    println!("{}: {} cities, tour length {}", solved.instance.name, solved.instance.coords.len(), solved.tour.length);
    if let Some(opt) = opt_tour {
        let order = tsplib::read_tour(opt, solved.instance.coords.len())?;
        let optimum = solved.instance.distance_matrix().tour_length(&order, false);
        println!(
            "optimal tour {}: length {optimum}, gap {:.2}%",
            opt.display(),
            100.0 * (solved.tour.length - optimum) / optimum
        );
    }
    Ok(0)
}

fn run_command(args: RunArgs) -> anyhow::Result<i32> {
    if args.max_sim_time.is_nan() || args.max_sim_time <= 0.0 {
        bail!("--max-sim-time must be positive, got {}", args.max_sim_time);
    }
    if args.clock == ClockArg::Realtime && (args.rtf.is_nan() || args.rtf <= 0.0) {
        bail!("--rtf must be positive, got {}", args.rtf);
    }
    let pipeline =
        args.pipeline.clone().unwrap_or_else(|| if args.strategy.is_some() { "mission" } else { "drive" }.into());
    let pipeline_name = match &args.strategy {
        Some(strategy) => strategy.clone(),
        None => missions::env_name(&pipeline),
    };
    let env_name = missions::env_name(&args.env);
    let mut sets = args.sets;
    if let Some(port) = args.foxglove {
        // The recorder serves the stream; it says so in logs/recorder.log once it listens.
        sets.push(format!("recorder.live_port={port}"));
        sets.push(format!("recorder.live_host={:?}", args.foxglove_host));
        eprintln!(
            "[vantage] Foxglove live view: ws://{}:{port} (in Foxglove: Open connection, Foxglove WebSocket)",
            args.foxglove_host
        );
    }
    let out = args.out.unwrap_or_else(|| PathBuf::from(format!("runs/{env_name}-{pipeline_name}-s{}", args.seed)));
    let opts = run::RunOptions {
        env: args.env,
        pipeline,
        strategy: args.strategy,
        max_sim_time_s: args.max_sim_time,
        seed: args.seed,
        out,
        realtime: (args.clock == ClockArg::Realtime).then_some(args.rtf),
        swaps: args.swaps,
        sets,
        ready_timeout_s: args.ready_timeout,
        progress_every_s: args.progress,
        trace_window_s: args.trace_window,
        stall_timeout_s: args.stall_timeout,
        run_prefix: args.run_prefix,
        record: !args.no_record,
    };
    let outcome = run::run(&opts)?;
    let r = &outcome.report;
    if let Ok(value) = serde_json::to_value(r) {
        for line in profile::summary_lines(&value) {
            eprintln!("[vantage] {line}");
        }
    }
    eprintln!(
        "[vantage] {}: {} after {:.1} s simulated in {:.1} s wall ({:.1}x), distance {:.1} m, collisions {}; outputs in {}",
        r.status,
        r.termination,
        r.sim_time_s,
        r.wall_time_s,
        r.speedup,
        r.distance_m,
        r.collisions,
        outcome.out.display()
    );
    if let Some(why) = r.sections.get("mission").and_then(|m| m.get("why")).and_then(|w| w.as_str()) {
        eprintln!("[vantage] mission: {why}");
    }
    if let Some(e) = &r.error {
        eprintln!("[vantage] error: {e}");
    }
    // 130 is the shell's code for a run ended by Ctrl-C.
    Ok(match (outcome.succeeded(), r.termination.as_str()) {
        (true, "interrupted") => 130,
        (true, _) => 0,
        (false, _) => 1,
    })
}

fn summary_line(env: &Environment) -> String {
    let mut classes: Vec<u16> = env.objects.iter().map(|o| o.class_id).collect();
    classes.sort_unstable();
    classes.dedup();
    format!(
        "{} ({} m x {} m): {} walls, {} furniture, {} objects of {} classes",
        env.name,
        env.width_m,
        env.height_m,
        env.walls.len(),
        env.furniture.len(),
        env.objects.len(),
        classes.len()
    )
}

/// The `envs` listing: a table, or JSON.
pub fn envs_listing(json: bool) -> anyhow::Result<String> {
    let names = Environment::builtin_names().iter().chain(Environment::benchmark_names());
    let envs: Vec<(&str, Environment)> = names.filter_map(|n| Some((*n, Environment::builtin(n)?))).collect();
    if json {
        let list: Vec<serde_json::Value> = envs
            .iter()
            .map(|(name, e)| {
                serde_json::json!({
                    "name": name,
                    "title": e.name,
                    "width_m": e.width_m,
                    "height_m": e.height_m,
                    "n_objects": e.objects.len(),
                    "n_furniture": e.furniture.len(),
                })
            })
            .collect();
        return Ok(serde_json::to_string_pretty(&list)? + "\n");
    }
    let mut out = format!(
        "{:<14} {:>8} {:>9} {:>10} {:>8} {:>8} {:>13}  {}\n",
        "name", "width_m", "height_m", "furniture", "objects", "classes", "free_area_m2", "title"
    );
    for (name, e) in &envs {
        let mut classes: Vec<u16> = e.objects.iter().map(|o| o.class_id).collect();
        classes.sort_unstable();
        classes.dedup();
        let free = GroundTruthGrid::rasterize(e, 0.05, 0.3).free_area_m2();
        out.push_str(&format!(
            "{:<14} {:>8.1} {:>9.1} {:>10} {:>8} {:>8} {:>13.1}  {}\n",
            name,
            e.width_m,
            e.height_m,
            e.furniture.len(),
            e.objects.len(),
            classes.len(),
            free,
            e.name
        ));
    }
    Ok(out)
}
