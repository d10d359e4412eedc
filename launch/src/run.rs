//! `vantage run`: start a pipeline's processes, wait until all are ready, run the clock,
//! supervise, tear down, and write the run's outputs.

use crate::eval;
use crate::launchfile::{LaunchFile, resolve_program};
use crate::recorder::{self, Progress, RecorderConfig, Recording};
use crate::report::mission_png::MissionPicture;
use crate::report::{
    Coverage2dSection, MissionSection, ProcessEntry, RunReport, StageEntry, message_counts, write_atomic,
};
use crate::surfaces::{SurfaceCoverage, ViewLimits};
use anyhow::Context;
use std::fs::File;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vantage_msg::{LAUNCHER_STAGE_ID, stop_reason};
use vantage_runtime::{RunControl, StageArgs, cleanup_run};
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

/// A prefix no other run on this machine uses: the process id and the monotonic clock.
fn unique_prefix() -> String {
    format!("vtg{}_{}_", std::process::id(), vantage_runtime::monotonic_ns() % 1_000_000_000_000)
}

/// Writes each process's configuration table to `OUT/config/NAME.toml`.
fn write_config(dir: &Path, name: &str, table: &toml::Table) -> anyhow::Result<PathBuf> {
    let path = dir.join(format!("{name}.toml"));
    let text = toml::to_string(table).with_context(|| format!("cannot serialise the configuration of {name}"))?;
    write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

fn spawn(spec_name: &str, command: &[String], stage_id: u32, common: &[String], log: &Path) -> anyhow::Result<Child> {
    let log_file = File::create(log).with_context(|| format!("cannot create log {}", log.display()))?;
    let err_file = log_file.try_clone()?;
    let program = resolve_program(&command[0]);
    let mut cmd = Command::new(&program);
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
    let wall_start = Instant::now();
    let env = Environment::resolve(&opts.env).map_err(|e| {
        // A missing file has no line to point at: say only what is wrong.
        if Path::new(&opts.env).exists() { anyhow::anyhow!("{e}") } else { anyhow::anyhow!("{}", e.message) }
    })?;
    let mut launch = LaunchFile::load(&opts.pipeline)?;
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
    std::fs::create_dir_all(opts.out.join("logs"))
        .with_context(|| format!("cannot create output folder {}", opts.out.display()))?;
    std::fs::create_dir_all(opts.out.join("config"))?;
    let robot_path = opts.out.join("config").join("robot.toml");
    let robot_text = toml::to_string(&robot).context("cannot serialise the robot description")?;
    write_atomic(&robot_path, robot_text.as_bytes())?;

    let prefix = unique_prefix();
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
    let recorder = {
        let (progress, abort) = (progress.clone(), abort.clone());
        let config = RecorderConfig {
            max_sim_time_s: opts.max_sim_time_s,
            n_objects: env.objects.len(),
            surfaces: SurfaceCoverage::sample(&env, &truth, ViewLimits::of_camera(&robot.camera)),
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
            control.poll()?;
            if let Some(f) = reap(&mut procs, &control, false) {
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
                failure = Some("interrupted before the run started".into());
                break;
            }
        }
    }

    if failure.is_none() {
        let participants: Vec<u32> = ids.iter().copied().filter(|id| *id != 0).chain([LAUNCHER_STAGE_ID]).collect();
        control.start(&participants, opts.realtime.is_none(), opts.realtime.unwrap_or(1.0))?;
        let mut last_progress = Instant::now();
        loop {
            control.poll()?;
            if let Some(f) = reap(&mut procs, &control, true) {
                failure = Some(f);
                break;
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
                control.stop(stop_reason::INTERRUPTED)?;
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

    if failure.is_some() {
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            let _ = p.child.kill();
        }
        abort.store(true, Ordering::Relaxed);
    }
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        p.status = wait_with_timeout(&mut p.child, Duration::from_secs(5));
        if p.status.is_none() {
            let _ = p.child.kill();
            p.status = p.child.wait().ok();
        }
    }
    let recording = match recorder.join() {
        Ok(Ok(rec)) => Some(rec),
        Ok(Err(e)) => {
            if failure.is_none() {
                failure = Some(format!("the launcher's recorder failed: {e:#}"));
            }
            None
        }
        Err(_) => {
            failure.get_or_insert_with(|| "the launcher's recorder panicked".into());
            None
        }
    };
    control.poll()?;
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
    if let Some(rec) = &recording {
        write_atomic(&opts.out.join("trajectory.csv"), recorder::trajectory_csv(&rec.rows).as_bytes())?;
        if let Some(slam) = eval::slam_section(&rec.rows, rec.grid.as_ref(), &truth, &robot.occupancy, rec.pose_source)
        {
            report.sections.insert("slam".into(), serde_json::to_value(slam)?);
        }
        if let Some(g) = &rec.grid {
            let grid = vantage_grid::Grid {
                geometry: vantage_grid::GridGeometry::new(g.resolution_m, g.origin, g.width, g.height),
                cells: g.cells.clone(),
            };
            vantage_slam::write_map_yaml_pgm(&grid, &opts.out.join("map"), &map_thresholds(&robot))
                .with_context(|| format!("cannot write the map to {}", opts.out.display()))?;
        }
        if let Some(surfaces) = &rec.surfaces {
            report.sections.insert("coverage_3d".into(), serde_json::to_value(surfaces.summary())?);
        }
        if let Some(objects) = &rec.objects {
            let objects = eval::semantic_objects(objects);
            let json = serde_json::to_string_pretty(&vantage_detector::semantic_map_json(&objects))? + "\n";
            write_atomic(&opts.out.join("semantic_map.json"), json.as_bytes())?;
            let section = eval::objects_section(&objects, &env, &rec.seen_by_camera);
            report.sections.insert("objects".into(), serde_json::to_value(section)?);
        }
        if let Some(mission) = &rec.mission {
            report.sections.insert("mission".into(), serde_json::to_value(MissionSection::from_state(mission))?);
        }
        if let Some(sets) = &rec.viewpoints {
            report.sections.insert("coverage_2d".into(), serde_json::to_value(Coverage2dSection::from_summary(sets))?);
        }
        if let Some(picture) = MissionPicture::from_recording(rec) {
            picture.write_png(&opts.out.join("mission.png"))?;
        }
    }
    let json = serde_json::to_string_pretty(&report)? + "\n";
    write_atomic(&opts.out.join("report.json"), json.as_bytes())?;
    Ok(RunOutcome { report, out: opts.out.clone() })
}

/// Notes every process that exited. Returns a failure message for the first one that exited
/// uncleanly: before the run started, or during it with a non-zero status, by a signal, or
/// without having said it was exiting after the last tick.
fn reap(procs: &mut [Proc], control: &RunControl, running: bool) -> Option<String> {
    let mut failure = None;
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        let Ok(Some(status)) = p.child.try_wait() else { continue };
        p.status = Some(status);
        let said_goodbye = control.seen.get(&p.stage_id).is_some_and(|s| s.exiting);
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
        "process_failed"
    } else if interrupted {
        "interrupted"
    } else {
        match rec.and_then(|r| r.stop_reason) {
            Some(stop_reason::MISSION_DONE) => "mission_done",
            Some(stop_reason::TIME_LIMIT) => "time_limit",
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
        processes: procs
            .iter()
            .map(|p| ProcessEntry {
                name: p.name.clone(),
                stage_id: p.stage_id,
                command: p.command.clone(),
                pid: p.child.id(),
                exit_status: status_text(p.status),
                log: p.log.strip_prefix(&opts.out).unwrap_or(&p.log).display().to_string(),
            })
            .collect(),
        messages: message_counts(reports),
        stages,
        missing_stage_reports,
        sections: Default::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        };
        let err = run(&opts).expect_err("n_beams = 0 cannot run");
        assert!(err.to_string().contains("robot.lrf.n_beams = 0"), "{err}");
        // Nothing was started: not even the output folder, where the process logs go, exists.
        assert!(!out.exists(), "{} was created", out.display());
    }
}
