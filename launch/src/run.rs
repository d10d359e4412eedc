//! `vantage run`: start a pipeline's processes, wait until all are ready, run the clock,
//! supervise, tear down, and write the run's outputs.

use crate::eval;
use crate::launchfile::{LaunchFile, resolve_program};
use crate::recorder::{self, Progress, RecorderConfig, Recording};
use crate::report::mission_png::MissionPicture;
use crate::report::{
    Coverage2dSection, MissionSection, OutputFile, ProcessEntry, RunReport, StageEntry, message_counts,
};
use crate::stall::{Stall, StallWatch};
use crate::surfaces::{SurfaceCoverage, ViewLimits};
use crate::timeline::Timeline;
use crate::usage::ProcessUsage;
use anyhow::Context;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vantage_msg::{LAUNCHER_STAGE_ID, StopReason};
use vantage_runtime::{CleanReport, RunControl, StageArgs, clean_run, cleanup_run, write_atomic};
use vantage_world::{Environment, GroundTruthGrid};

/// The ground-truth raster the maps are scored against: the grid's resolution, at the laser's
/// height (`robot.lrf.height_m`).
const GROUND_TRUTH_RESOLUTION_M: f64 = 0.05;

/// How long the processes have to stop in order after a Ctrl-C.
const INTERRUPT_GRACE_S: f64 = 10.0;

/// Everything `vantage run` needs.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// A built-in environment name or an environment file.
    pub env: String,
    /// A built-in pipeline name or a launch file.
    pub pipeline: String,
    /// The planner's strategy, set into the planner's configuration.
    pub strategy: Option<String>,
    pub max_sim_time_s: f64,
    pub seed: u64,
    pub out: PathBuf,
    /// `None` for lockstep, `Some(rtf)` for real time.
    pub realtime: Option<f64>,
    pub swaps: Vec<String>,
    /// `PROCESS.KEY=VALUE` configuration overrides, applied after `strategy`.
    pub sets: Vec<String>,
    /// How long processes may take to become ready.
    pub ready_timeout_s: f64,
    /// Print a progress line every this many wall seconds (0: never).
    pub progress_every_s: f64,
    /// `trace.json` holds the last this many seconds of simulated time.
    pub trace_window_s: f64,
    /// In lockstep, stop the run when no tick has completed for this many wall seconds.
    pub stall_timeout_s: f64,
    /// The run's iceoryx2 prefix; `None` picks one no other run uses.
    pub run_prefix: Option<String>,
    /// Keep the pipeline's `recorder` process (`run.mcap`); false leaves it out.
    pub record: bool,
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub report: RunReport,
    pub out: PathBuf,
}

impl RunOutcome {
    pub fn succeeded(&self) -> bool {
        self.report.status == "ok"
    }
}

struct Proc {
    name: String,
    stage_id: u32,
    command: Vec<String>,
    child: Child,
    status: Option<ExitStatus>,
    log: PathBuf,
    usage: ProcessUsage,
    /// Usage samples taken (the peak memory is read on every fifth).
    samples: u32,
    /// The resident set size at each checkpoint, mebibytes.
    rss_per_minute_mib: Vec<f64>,
}

impl Proc {
    /// Samples the CPU time (and on every fifth call the peak memory): call it before every
    /// `try_wait`, so that the last sample is taken from the exited process before it is reaped.
    fn sample_usage(&mut self) {
        let dir = Path::new("/proc").join(self.child.id().to_string());
        self.usage.update(&dir, self.samples.is_multiple_of(5));
        self.samples += 1;
    }
}

fn status_text(status: Option<ExitStatus>) -> String {
    match status {
        None => "running".into(),
        Some(s) => match (s.code(), s.signal()) {
            (Some(code), _) => format!("exit {code}"),
            (None, Some(sig)) => format!("signal {sig}"),
            _ => "unknown".into(),
        },
    }
}

/// Cleans the runs whose launcher process is gone (and `extra`, if given and no node of it is
/// alive): see [`vantage_runtime::clean_run`]. Runs of a live launcher are left alone.
pub fn clean_dead_runs(extra: Option<&str>) -> anyhow::Result<Vec<CleanReport>> {
    let mut prefixes: Vec<String> = vantage_runtime::launcher_run_prefixes()
        .into_iter()
        .filter(|(_, pid)| !Path::new("/proc").join(pid.to_string()).exists())
        .map(|(prefix, _)| prefix)
        .collect();
    prefixes.extend(extra.map(str::to_string));
    let reports: anyhow::Result<Vec<CleanReport>> = prefixes.iter().map(|p| clean_run(p)).collect();
    Ok(reports?.into_iter().filter(|r| r.dead_nodes + r.files > 0 || r.alive_nodes > 0).collect())
}

/// One line on what was cleaned of a run.
pub fn clean_line(r: &CleanReport) -> String {
    if r.alive_nodes > 0 {
        return format!("{}: {} nodes still alive, left alone", r.prefix, r.alive_nodes);
    }
    format!("{}: removed the resources of {} dead nodes and {} files", r.prefix, r.dead_nodes, r.files)
}

/// A prefix no other run on this machine uses: the process id and the monotonic clock.
fn unique_prefix() -> String {
    format!("vtg{}_{}_", std::process::id(), vantage_runtime::monotonic_ns() % 1_000_000_000_000)
}

/// Writes each process's configuration table to `OUT/config/NAME.toml`.
fn write_config(dir: &Path, name: &str, table: &toml::Table) -> anyhow::Result<PathBuf> {
    let path = dir.join(format!("{name}.toml"));
    let text = toml::to_string(table).with_context(|| format!("cannot serialise the configuration of {name}"))?;
    write_text(&path, &text)?;
    Ok(path)
}

/// Each `--flag value` pair of the common flags as its environment variable (`--run-prefix P`:
/// `VANTAGE_RUN_PREFIX=P`), for programs that read the environment rather than flags.
fn flag_variables(common: &[String]) -> Vec<(String, String)> {
    let name = |flag: &str| format!("VANTAGE_{}", flag.trim_start_matches("--").replace('-', "_").to_ascii_uppercase());
    common.chunks_exact(2).map(|pair| (name(&pair[0]), pair[1].clone())).collect()
}

fn spawn(spec_name: &str, command: &[String], stage_id: u32, common: &[String], log: &Path) -> anyhow::Result<Child> {
    let log_file = File::create(log).with_context(|| format!("cannot create log {}", log.display()))?;
    let err_file = log_file.try_clone()?;
    let program = resolve_program(&command[0]);
    let mut cmd = Command::new(&program);
    cmd.envs(flag_variables(common));
    cmd.args(&command[1..])
        .args(common)
        .env("VANTAGE_STAGE_ID", stage_id.to_string())
        .stdin(Stdio::null())
        .stdout(log_file)
        .stderr(err_file)
        // Its own process group: a Ctrl-C reaches only the launcher, which stops the run in order.
        .process_group(0);
    cmd.spawn().with_context(|| {
        format!(
            "cannot start process {spec_name}: {} (command {:?}); was the workspace built?",
            program.display(),
            command
        )
    })
}

/// The map files' thresholds: the robot description's occupancy thresholds.
fn map_thresholds(robot: &vantage_robot::RobotDescription) -> vantage_slam::MapThresholds {
    vantage_slam::MapThresholds {
        free_at: robot.occupancy.free_at,
        occupied_at: robot.occupancy.occupied_at,
        ..vantage_slam::MapThresholds::default()
    }
}

/// Runs a pipeline to its end and writes its outputs.
pub fn run(opts: &RunOptions) -> anyhow::Result<RunOutcome> {
    // Catch SIGINT and SIGTERM from the first moment (iceoryx2's handler, which the launcher's
    // waits read): a Ctrl-C while the processes start must stop the run in order, not kill the
    // launcher and leave its children to find out.
    let _ = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
    let wall_start = Instant::now();
    let env = Environment::resolve(&opts.env).map_err(|e| {
        // A missing file has no line to point at: say only what is wrong.
        if Path::new(&opts.env).exists() { anyhow::anyhow!("{e}") } else { anyhow::anyhow!("{}", e.message) }
    })?;
    let mut launch = LaunchFile::load(&opts.pipeline)?;
    if !opts.record {
        launch.processes.retain(|p| p.name != RECORDER_PROCESS);
    }
    for swap in &opts.swaps {
        launch.swap(swap)?;
    }
    if let Some(strategy) = &opts.strategy {
        launch.set_config("planner", "strategy", toml::Value::String(strategy.clone()))?;
    }
    for set in &opts.sets {
        launch.set_from_arg(set)?;
    }
    // Every configuration is checked before any process starts: a bad value fails here, at once.
    let robot = launch.check_configs()?;
    let prefix = match &opts.run_prefix {
        Some(prefix) => {
            vantage_runtime::iox_config(prefix).context("--run-prefix")?;
            prefix.clone()
        }
        None => unique_prefix(),
    };
    // What runs of dead launchers left behind (a `kill -9`) goes first; a failure to clean is
    // reported and does not stop this run.
    match clean_dead_runs(None) {
        Ok(reports) => reports.iter().for_each(|r| eprintln!("[vantage] cleaned {}", clean_line(r))),
        Err(e) => eprintln!("[vantage] cannot clean the leftovers of earlier runs: {e:#}"),
    }
    std::fs::create_dir_all(opts.out.join("logs"))
        .with_context(|| format!("cannot create output folder {}", opts.out.display()))?;
    std::fs::create_dir_all(opts.out.join("config"))?;
    let robot_path = opts.out.join("config").join("robot.toml");
    let robot_text = toml::to_string(&robot).context("cannot serialise the robot description")?;
    write_text(&robot_path, &robot_text)?;

    let mut control = RunControl::new(&prefix)?;

    // The recorder joins first, so that it never misses the first tick.
    let recorder_args = StageArgs {
        run_prefix: prefix.clone(),
        stage_id: LAUNCHER_STAGE_ID,
        stage_name: "launcher".into(),
        seed: opts.seed,
        env: opts.env.clone(),
        config: None,
        robot: None,
        out_dir: Some(opts.out.clone()),
        start_timeout_s: opts.ready_timeout_s.max(60.0),
    };
    let progress = Arc::new(Mutex::new(Progress::default()));
    let abort = Arc::new(AtomicBool::new(false));
    // The ground truth the run is scored against: the surfaces to cover and, at the end, the map.
    let truth = GroundTruthGrid::rasterize(&env, GROUND_TRUTH_RESOLUTION_M, robot.lrf.height_m);
    // The one exception to "only the evaluator reads ground truth": the oracle's known map.
    if let Some(path) = crate::oracle::prepare(&mut launch, &opts.out, &truth, &map_thresholds(&robot))? {
        eprintln!("[vantage] strategy oracle: SLAM starts from the known map {}", path.display());
    }
    let recorder = {
        let (progress, abort) = (progress.clone(), abort.clone());
        let config = RecorderConfig {
            max_sim_time_s: opts.max_sim_time_s,
            n_objects: env.objects.len(),
            surfaces: SurfaceCoverage::sample(&env, &truth, ViewLimits::of_camera(&robot.camera)),
            timeline: Timeline::new(opts.trace_window_s, crate::contract::subscribers_by_service(&launch)),
            checkpoint_dir: Some(opts.out.clone()),
            map_thresholds: map_thresholds(&robot),
        };
        std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || recorder::run(&recorder_args, config, &progress, &abort))?
    };

    let ids = launch.stage_ids();
    let mut procs: Vec<Proc> = Vec::new();
    let mut failure: Option<String> = None;
    for (spec, &stage_id) in launch.processes.iter().zip(&ids) {
        let config_path = write_config(&opts.out.join("config"), &spec.name, &spec.config)?;
        let common: Vec<String> = vec![
            "--run-prefix".into(),
            prefix.clone(),
            "--stage-id".into(),
            stage_id.to_string(),
            "--stage-name".into(),
            spec.name.clone(),
            "--seed".into(),
            opts.seed.to_string(),
            "--env".into(),
            opts.env.clone(),
            "--config".into(),
            config_path.display().to_string(),
            "--robot".into(),
            robot_path.display().to_string(),
            "--out-dir".into(),
            opts.out.display().to_string(),
        ];
        let log = opts.out.join("logs").join(format!("{}.log", spec.name));
        match spawn(&spec.name, &spec.command, stage_id, &common, &log) {
            Ok(child) => procs.push(Proc {
                name: spec.name.clone(),
                stage_id,
                command: spec.command.clone(),
                child,
                status: None,
                log,
                usage: ProcessUsage::default(),
                rss_per_minute_mib: Vec::new(),
                samples: 0,
            }),
            Err(e) => {
                failure = Some(format!("{e:#}"));
                break;
            }
        }
    }

    let mut all_ids: Vec<u32> = ids.clone();
    all_ids.push(LAUNCHER_STAGE_ID);
    let mut interrupted_at: Option<Instant> = None;

    // Wait until every process (and the recorder) is ready.
    if failure.is_none() {
        let deadline = Instant::now() + Duration::from_secs_f64(opts.ready_timeout_s);
        loop {
            if let Err(e) = control.poll() {
                failure = Some(format!("the launcher's control services failed: {e}"));
                break;
            }
            if let Some(f) = reap(&mut procs, &mut control, false) {
                failure = Some(f);
                break;
            }
            if control.all_ready(&all_ids) {
                break;
            }
            if Instant::now() > deadline {
                let waiting: Vec<&str> =
                    procs.iter().filter(|p| !control.all_ready(&[p.stage_id])).map(|p| p.name.as_str()).collect();
                failure = Some(format!("not ready after {:.0} s: {}", opts.ready_timeout_s, waiting.join(", ")));
                break;
            }
            if control.pause(Duration::from_millis(5)).is_err() {
                eprintln!("[vantage] interrupted before the run started: stopping the processes");
                interrupted_at = Some(Instant::now());
                break;
            }
        }
    }

    let participants: Vec<u32> = ids.iter().copied().filter(|id| *id != 0).chain([LAUNCHER_STAGE_ID]).collect();
    // Interrupted before the start: nothing ran, so nothing is lost; the processes are stopped.
    let interrupted_before_start = interrupted_at.is_some();
    if failure.is_none()
        && !interrupted_before_start
        && let Err(e) = control.start(&participants, opts.realtime.is_none(), opts.realtime.unwrap_or(1.0))
    {
        failure = Some(format!("cannot start the clock: {e}"));
    }
    if failure.is_none() && !interrupted_before_start {
        let mut last_progress = Instant::now();
        // In lockstep the launcher names a stage that stops acknowledging; in real time nobody
        // acknowledges, and a slow stage counts deadline misses instead.
        let stall_timeout = Duration::from_secs_f64(opts.stall_timeout_s.max(0.1));
        let mut next_checkpoint_s = recorder::CHECKPOINT_EVERY_S;
        let mut stalls = opts.realtime.is_none().then(|| StallWatch::new(&participants, stall_timeout, Instant::now()));
        loop {
            if let Err(e) = control.poll() {
                failure = Some(format!("the launcher's control services failed: {e}"));
                break;
            }
            if let Some(f) = reap(&mut procs, &mut control, true) {
                failure = Some(f);
                break;
            }
            let now = progress.lock().map(|p| *p).unwrap_or_default();
            if now.sim_time_s >= next_checkpoint_s {
                next_checkpoint_s += recorder::CHECKPOINT_EVERY_S;
                for p in procs.iter_mut().filter(|p| p.status.is_none()) {
                    let dir = Path::new("/proc").join(p.child.id().to_string());
                    p.rss_per_minute_mib.push(crate::usage::rss_mib(&dir).unwrap_or(0.0));
                }
                write_checkpoint(opts, &env, &launch, &procs, now, wall_start, &prefix);
            }
            if let Some(watch) = &mut stalls
                && interrupted_at.is_none()
            {
                let last_done =
                    participants.iter().map(|id| (*id, control.seen.get(id).and_then(|s| s.last_tick_done)));
                if let Some(stall) = watch.check(&last_done.collect(), Instant::now()) {
                    failure = Some(stall_message(&stall, &procs, opts.stall_timeout_s));
                    break;
                }
            }
            if procs.iter().all(|p| p.status.is_some()) {
                break;
            }
            // After a Ctrl-C the termination flag stays set, so the pause becomes a plain sleep.
            let paused = if interrupted_at.is_some() {
                std::thread::sleep(Duration::from_millis(20));
                Ok(())
            } else {
                control.pause(Duration::from_millis(20))
            };
            if paused.is_err() {
                eprintln!(
                    "[vantage] interrupted: stopping the run (processes still running in {INTERRUPT_GRACE_S} s are killed)"
                );
                interrupted_at = Some(Instant::now());
                if let Err(e) = control.stop(StopReason::Interrupted.code()) {
                    failure = Some(format!("cannot stop the run after the interrupt: {e}"));
                    break;
                }
            }
            if interrupted_at.is_some_and(|t| t.elapsed().as_secs_f64() > INTERRUPT_GRACE_S) {
                failure = Some(format!(
                    "the run did not stop within {INTERRUPT_GRACE_S} s of the interrupt: processes killed"
                ));
                break;
            }
            if opts.progress_every_s > 0.0 && last_progress.elapsed().as_secs_f64() >= opts.progress_every_s {
                last_progress = Instant::now();
                if let Ok(p) = progress.lock() {
                    let wall = wall_start.elapsed().as_secs_f64();
                    eprintln!(
                        "[vantage] sim {:7.1} s  ({:5.1}x real time)  distance {:6.1} m  collisions {}",
                        p.sim_time_s,
                        p.sim_time_s / wall.max(1e-9),
                        p.distance_m,
                        p.collisions
                    );
                }
            }
        }
    }

    if failure.is_some() || interrupted_before_start {
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            let _ = p.child.kill();
        }
        abort.store(true, Ordering::Relaxed);
    }
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        p.sample_usage();
        p.status = wait_with_timeout(&mut p.child, Duration::from_secs(5));
        if p.status.is_none() {
            let _ = p.child.kill();
            p.status = p.child.wait().ok();
        }
    }
    // A process killed while it wrote leaves its temporary file (`.NAME.PID.tmp`, see
    // `write_atomic`): the folder keeps only whole files.
    for p in &procs {
        remove_temporaries(&opts.out, p.child.id());
    }
    let recording = match recorder.join() {
        Ok(Ok(rec)) => Some(rec),
        Ok(Err(e)) => {
            // Stopped before the clock started, the recorder may fail on services the killed
            // processes left half made: that is the interrupt's doing, not a failure.
            if failure.is_none() && !interrupted_before_start {
                failure = Some(format!("the launcher's recorder failed: {e:#}"));
            }
            None
        }
        Err(_) => {
            failure.get_or_insert_with(|| "the launcher's recorder panicked".into());
            None
        }
    };
    if let Err(e) = control.poll() {
        failure.get_or_insert_with(|| format!("the launcher's control services failed: {e}"));
    }
    let reports: Vec<_> = control.seen.values().filter_map(|s| s.report.clone()).collect();
    drop(control);
    cleanup_run(&prefix);

    let interrupted = interrupted_at.is_some();
    let mut report = build_report(
        opts,
        &env,
        &launch,
        &procs,
        recording.as_ref(),
        &reports,
        failure,
        interrupted,
        wall_start,
        &prefix,
    );
    let semantic = recording.as_ref().and_then(|rec| rec.objects.as_deref()).map(eval::semantic_objects);
    if let Some(timeline) = recording.as_ref().and_then(|rec| rec.timeline.as_ref()) {
        add_clock_shares(&mut report, timeline);
    }
    if let Some(rec) = &recording {
        add_sections(&mut report, rec, &env, &truth, &robot, semantic.as_deref());
    }
    write_outputs(&opts.out, &mut report, recording.as_ref(), semantic.as_deref(), &robot);
    Ok(RunOutcome { report, out: opts.out.clone() })
}

/// `report.json` while the run goes: status and termination `running`, the figures reached so
/// far, the processes; the final report replaces it.
fn write_checkpoint(
    opts: &RunOptions,
    env: &Environment,
    launch: &LaunchFile,
    procs: &[Proc],
    now: Progress,
    wall_start: Instant,
    prefix: &str,
) {
    let mut report = build_report(opts, env, launch, procs, None, &[], None, false, wall_start, prefix);
    report.status = "running".into();
    report.termination = "running".into();
    report.sim_time_s = now.sim_time_s;
    report.speedup = now.sim_time_s / report.wall_time_s.max(1e-9);
    report.ticks = now.tick;
    report.distance_m = now.distance_m;
    report.collisions = now.collisions;
    report.missing_stage_reports.clear();
    let written = serde_json::to_string_pretty(&report)
        .map_err(anyhow::Error::from)
        .and_then(|json| Ok(write_text(&opts.out.join(REPORT_FILE), &(json + "\n"))?));
    if let Err(e) = written {
        eprintln!("[vantage] checkpoint: cannot write {REPORT_FILE}: {e:#}");
    }
}

/// Names the stalled stages with their pids: "lockstep stalled at tick 812: no acknowledgement
/// from slam (pid 4242) for 10.0 s ...".
fn stall_message(stall: &Stall, procs: &[Proc], timeout_s: f64) -> String {
    let who: Vec<String> = stall
        .waiting_for
        .iter()
        .map(|id| match procs.iter().find(|p| p.stage_id == *id) {
            Some(p) => format!("{} (pid {})", p.name, p.child.id()),
            None => "the launcher's recorder".to_string(),
        })
        .collect();
    let what = if stall.waiting_for == [vantage_msg::SIM_STAGE_ID] {
        "the next tick never came from"
    } else {
        "no acknowledgement from"
    };
    format!(
        "lockstep stalled at tick {}: {what} {} for {:.1} s (--stall-timeout {timeout_s}); the run was stopped",
        stall.tick,
        who.join(", "),
        stall.waited.as_secs_f64()
    )
}

/// The stage ids of the run's processes (and the launcher's recorder) with their names.
fn stage_names(report: &RunReport) -> BTreeMap<u32, String> {
    let mut names: BTreeMap<u32, String> = report.processes.iter().map(|p| (p.stage_id, p.name.clone())).collect();
    names.insert(LAUNCHER_STAGE_ID, "launcher".into());
    names
}

/// Each stage's share of the run's wall time during which the clock waited for it (lockstep).
fn add_clock_shares(report: &mut RunReport, timeline: &Timeline) {
    let names = stage_names(report);
    let wall_ns = report.wall_time_s * 1e9;
    for (id, held) in timeline.held_ns() {
        let Some(name) = names.get(id) else { continue };
        if let Some(stage) = report.stages.iter_mut().find(|s| &s.name == name) {
            stage.clock_share = Some(*held as f64 / wall_ns.max(1.0));
        }
    }
    for (id, minutes) in timeline.compute_per_minute_ms() {
        let Some(name) = names.get(&id) else { continue };
        if let Some(stage) = report.stages.iter_mut().find(|s| &s.name == name) {
            stage.compute_per_minute_ms = minutes;
        }
    }
}

/// Adds the sections computed from the recording: SLAM's scores, the 3D coverage, the object
/// scores, the planner's last mission state and the viewpoint generator's last counts.
fn add_sections(
    report: &mut RunReport,
    rec: &Recording,
    env: &Environment,
    truth: &GroundTruthGrid,
    robot: &vantage_robot::RobotDescription,
    semantic: Option<&[vantage_detector::SemanticObject]>,
) {
    let run_termination = report.termination.clone();
    let mut insert = |name: &str, value: Result<serde_json::Value, serde_json::Error>| match value {
        Ok(value) => {
            report.sections.insert(name.into(), value);
        }
        Err(e) => eprintln!("[vantage] cannot make the {name} section of report.json: {e}"),
    };
    // Which camera the run had: the observable denominators below depend on it.
    let camera = serde_json::json!({ "head": robot.camera.head.enabled, "mount": robot.camera.mount_name() });
    insert("camera", Ok(camera));
    // The honest denominators: the floor this robot reaches, what its camera could see from it.
    let reach = crate::observable::Reach::new(truth, env, robot.clearance_m());
    let world = vantage_world::World::build(env);
    let oracle = crate::observable::Oracle::new(&world, &reach, robot);
    if let Some(slam) =
        eval::slam_section(&rec.rows, rec.grid.as_ref(), truth, &reach, &robot.occupancy, rec.pose_source)
    {
        insert("slam", serde_json::to_value(slam));
    }
    if let Some(surfaces) = &rec.surfaces {
        let observable = oracle.surfaces(&surfaces.points);
        insert("coverage_3d", serde_json::to_value(surfaces.summary(Some(&observable))));
    }
    let observable_objects = oracle.objects(env);
    if let Some(objects) = semantic {
        insert(
            "objects",
            serde_json::to_value(eval::objects_section(objects, env, &rec.seen_by_camera, &observable_objects)),
        );
    }
    let coverage_2d = rec.viewpoints.as_ref().map(Coverage2dSection::from_summary);
    if let Some(mission) = &rec.mission {
        let mut section = MissionSection::from_state(mission);
        let cell_m2 = truth.resolution_m * truth.resolution_m;
        let facts = crate::report::MissionFacts {
            reachable_free_m2: truth.reachable.iter().filter(|r| **r).count() as f64 * cell_m2,
            robot_floor_m2: reach.floor_m2(),
            map_free_m2: rec.grid.as_ref().map_or(0.0, |g| g.free_area_m2),
            explored_share: rec.grid.as_ref().and_then(|g| eval::explored_share_reachable(g, &reach, &robot.occupancy)),
            targets_uncoverable: coverage_2d.as_ref().map_or(0, |c| c.targets_uncoverable),
            objects_unverifiable: coverage_2d.as_ref().map_or(0, |c| c.objects_unverifiable),
            objects_unobservable: observable_objects.iter().filter(|o| !**o).count(),
            n_objects: env.objects.len(),
        };
        // A run that the launcher ended (its time limit, Ctrl-C, a failure) leaves the planner's
        // termination at running: the run's own says why.
        let termination =
            if section.termination == "running" { run_termination.as_str() } else { section.termination.as_str() };
        section.why = crate::report::mission_why(termination, &facts);
        insert("mission", serde_json::to_value(section));
    }
    if let Some(c) = coverage_2d {
        insert("coverage_2d", serde_json::to_value(c));
    }
}

/// One output file (or two written together) and how to write it into the output folder.
type OutputWriter<'a> = (&'static [&'static str], Box<dyn FnOnce(&Path) -> anyhow::Result<()> + 'a>);

/// Writes `report.json` first, then every other output on its own: a failure is logged and
/// recorded in the report's `output_files` (and makes the run's status `failed`), and does not
/// stop the others. Then `report.json` again, with how each output went.
fn write_outputs(
    out: &Path,
    report: &mut RunReport,
    rec: Option<&Recording>,
    semantic: Option<&[vantage_detector::SemanticObject]>,
    robot: &vantage_robot::RobotDescription,
) {
    let thresholds = map_thresholds(robot);
    let mut writers: Vec<OutputWriter> = Vec::new();
    if let Some(rec) = rec {
        writers.push((
            &["trajectory.csv"],
            Box::new(|out| Ok(write_text(&out.join("trajectory.csv"), &recorder::trajectory_csv(&rec.rows))?)),
        ));
        if let Some(g) = &rec.grid {
            writers.push((
                &["map.pgm", "map.yaml"],
                Box::new(move |out| {
                    vantage_slam::write_map_yaml_pgm(&g.to_grid(), &out.join("map"), &thresholds)?;
                    Ok(())
                }),
            ));
        }
        if let Some(objects) = semantic {
            writers.push((
                &["semantic_map.json"],
                Box::new(move |out| {
                    let json = serde_json::to_string_pretty(&vantage_detector::semantic_map_json(objects))? + "\n";
                    Ok(write_text(&out.join("semantic_map.json"), &json)?)
                }),
            ));
        }
        if let Some(timeline) = &rec.timeline {
            let names = stage_names(report);
            writers.push((
                &["trace.json"],
                Box::new(move |out| {
                    let json = serde_json::to_string(&timeline.trace_events(&names))? + "\n";
                    Ok(write_text(&out.join("trace.json"), &json)?)
                }),
            ));
        }
        if let Some(picture) = MissionPicture::from_recording(rec) {
            writers.push((&["mission.png"], Box::new(move |out| picture.write_png(&out.join("mission.png")))));
        }
    }
    report.output_files = std::iter::once(OutputFile::written(REPORT_FILE))
        .chain(writers.iter().flat_map(|(files, _)| files.iter().map(|f| OutputFile::pending(f))))
        .collect();
    // The recorder process wrote its file before it exited.
    if report.processes.iter().any(|p| p.name == RECORDER_PROCESS) {
        let mcap = vantage_recorder::FILE_NAME;
        report.output_files.push(if out.join(mcap).is_file() {
            OutputFile::written(mcap)
        } else {
            OutputFile::failed(mcap, "the recorder process wrote no file (see logs/recorder.log)".into())
        });
    }
    let first = write_report(out, report);
    let mut failed = Vec::new();
    if let Err(e) = &first {
        eprintln!("[vantage] {e:#}");
        failed.push(REPORT_FILE);
    }
    for (files, write) in writers {
        let result = write(out);
        if let Err(e) = &result {
            eprintln!("[vantage] {e:#}");
            failed.extend_from_slice(files);
        }
        for entry in report.output_files.iter_mut().filter(|o| files.contains(&o.file.as_str())) {
            *entry = match &result {
                Ok(()) => OutputFile::written(&entry.file),
                Err(e) => OutputFile::failed(&entry.file, format!("{e:#}")),
            };
        }
    }
    if let Err(e) = first {
        report.output_files[0] = OutputFile::failed(REPORT_FILE, format!("{e:#}"));
    }
    if !failed.is_empty() {
        report.status = "failed".into();
        report.error.get_or_insert_with(|| format!("cannot write {} (see output_files)", failed.join(", ")));
    }
    if let Err(e) = write_report(out, report) {
        eprintln!("[vantage] {e:#}");
    }
}

const REPORT_FILE: &str = "report.json";

/// The process that writes `run.mcap` (`vantage_recorder::FILE_NAME`) itself.
const RECORDER_PROCESS: &str = "recorder";

fn write_report(out: &Path, report: &RunReport) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(report)? + "\n";
    Ok(write_text(&out.join(REPORT_FILE), &json)?)
}

fn write_text(path: &Path, text: &str) -> Result<(), vantage_runtime::WriteError> {
    write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// Notes every process that exited. Returns a failure message for the first one that exited
/// uncleanly: before the run started, or during it with a non-zero status, by a signal, or
/// without having said it was exiting after the last tick.
fn reap(procs: &mut [Proc], control: &mut RunControl, running: bool) -> Option<String> {
    let mut failure = None;
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        p.sample_usage();
        let Ok(Some(status)) = p.child.try_wait() else { continue };
        p.status = Some(status);
        let mut said_goodbye = control.seen.get(&p.stage_id).is_some_and(|s| s.exiting);
        if !said_goodbye && status.success() {
            // A stage says goodbye, then exits: its goodbye may have arrived after the last
            // poll. It is waiting in the subscriber's buffer now.
            let _ = control.poll();
            said_goodbye = control.seen.get(&p.stage_id).is_some_and(|s| s.exiting);
        }
        let clean = running && status.success() && said_goodbye;
        if !clean && failure.is_none() {
            let when = if running { "died" } else { "exited before the run started" };
            failure = Some(format!(
                "process {} (pid {}) {when}: {}; the run was stopped (see {})",
                p.name,
                p.child.id(),
                status_text(Some(status)),
                p.log.display()
            ));
        }
    }
    failure
}

/// Removes the temporary files of process `pid` in `dir`.
fn remove_temporaries(dir: &Path, pid: u32) {
    let suffix = format!(".{pid}.tmp");
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.ends_with(&suffix) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

fn wait_with_timeout(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        if Instant::now() > deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[allow(clippy::too_many_arguments)]
fn build_report(
    opts: &RunOptions,
    env: &Environment,
    launch: &LaunchFile,
    procs: &[Proc],
    rec: Option<&Recording>,
    reports: &[vantage_msg::StageReport],
    failure: Option<String>,
    interrupted: bool,
    wall_start: Instant,
    prefix: &str,
) -> RunReport {
    let termination = if failure.is_some() {
        StopReason::ProcessFailed.name()
    } else if interrupted {
        StopReason::Interrupted.name()
    } else {
        match rec.and_then(|r| r.stop_reason) {
            Some(reason @ (StopReason::MissionDone | StopReason::TimeLimit)) => reason.name(),
            _ => "unknown",
        }
    };
    let completed = rec.and_then(|r| r.mission).is_some_and(|m| m.completed != 0) && failure.is_none();
    let sim_time_s = rec.map_or(0.0, |r| r.sim_time_s);
    let wall_time_s = wall_start.elapsed().as_secs_f64();
    let mut stages: Vec<StageEntry> = reports.iter().map(StageEntry::from).collect();
    stages.sort_by_key(|s| launch.processes.iter().position(|p| p.name == s.name).unwrap_or(usize::MAX));
    let missing_stage_reports =
        procs.iter().filter(|p| !reports.iter().any(|r| r.stage_id == p.stage_id)).map(|p| p.name.clone()).collect();
    RunReport {
        environment: opts.env.clone(),
        environment_name: env.name.clone(),
        pipeline: launch.origin.clone(),
        strategy: launch
            .processes
            .iter()
            .find(|p| p.name == "planner")
            .and_then(|p| p.config.get("strategy"))
            .and_then(|v| v.as_str())
            .map(str::to_string),
        seed: opts.seed,
        clock: if opts.realtime.is_some() { "realtime".into() } else { "lockstep".into() },
        run_prefix: prefix.to_string(),
        real_time_factor: opts.realtime,
        status: if failure.is_none() { "ok".into() } else { "failed".into() },
        error: failure,
        termination: termination.into(),
        completed,
        sim_time_s,
        wall_time_s,
        speedup: sim_time_s / wall_time_s.max(1e-9),
        ticks: rec.map_or(0, |r| r.last_tick),
        distance_m: rec.map_or(0.0, |r| r.distance_m),
        collisions: rec.map_or(0, |r| r.collisions),
        exploration_target_max_rechosen: crate::report::planner_count(&stages, "exploration_target_max_rechosen"),
        processes: procs
            .iter()
            .map(|p| ProcessEntry {
                name: p.name.clone(),
                stage_id: p.stage_id,
                command: p.command.clone(),
                pid: p.child.id(),
                exit_status: status_text(p.status),
                cpu_time_s: p.usage.cpu_time_s,
                user_time_s: p.usage.user_time_s,
                peak_rss_mib: p.usage.peak_rss_mib,
                rss_per_minute_mib: p.rss_per_minute_mib.clone(),
                log: p.log.strip_prefix(&opts.out).unwrap_or(&p.log).display().to_string(),
            })
            .collect(),
        messages: message_counts(reports),
        stages,
        missing_stage_reports,
        output_files: Vec::new(),
        sections: Default::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_common_flag_is_also_an_environment_variable() {
        let common: Vec<String> = ["--run-prefix", "p_", "--stage-name", "planner", "--out-dir", "runs/x"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let vars = flag_variables(&common);
        let expected = [("VANTAGE_RUN_PREFIX", "p_"), ("VANTAGE_STAGE_NAME", "planner"), ("VANTAGE_OUT_DIR", "runs/x")];
        assert_eq!(vars, expected.map(|(k, v)| (k.to_string(), v.to_string())));
    }

    #[test]
    fn a_bad_set_is_rejected_before_any_process_starts() {
        let out = std::env::temp_dir().join(format!("vantage-bad-set-{}", std::process::id()));
        let opts = RunOptions {
            env: "A".into(),
            pipeline: "mission".into(),
            strategy: None,
            max_sim_time_s: 1.0,
            seed: 1,
            out: out.clone(),
            realtime: None,
            swaps: Vec::new(),
            sets: vec!["robot.lrf.n_beams=0".into()],
            ready_timeout_s: 1.0,
            progress_every_s: 0.0,
            trace_window_s: 60.0,
            stall_timeout_s: 10.0,
            run_prefix: None,
            record: true,
        };
        let err = run(&opts).expect_err("n_beams = 0 cannot run");
        assert!(err.to_string().contains("robot.lrf.n_beams = 0"), "{err}");
        // Nothing was started: not even the output folder, where the process logs go, exists.
        assert!(!out.exists(), "{} was created", out.display());
    }

    #[test]
    fn a_run_prefix_that_is_no_file_name_is_rejected_before_any_process_starts() {
        let out = std::env::temp_dir().join(format!("vantage-bad-prefix-{}", std::process::id()));
        let opts = RunOptions {
            env: "A".into(),
            pipeline: "drive".into(),
            strategy: None,
            max_sim_time_s: 1.0,
            seed: 1,
            out: out.clone(),
            realtime: None,
            swaps: Vec::new(),
            sets: Vec::new(),
            ready_timeout_s: 1.0,
            progress_every_s: 0.0,
            trace_window_s: 60.0,
            stall_timeout_s: 10.0,
            run_prefix: Some("a/b_".into()),
            record: true,
        };
        let err = run(&opts).expect_err("a prefix with a slash names no file");
        assert!(format!("{err:#}").contains("--run-prefix"), "{err:#}");
        assert!(!out.exists(), "{} was created", out.display());
    }
}
