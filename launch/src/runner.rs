//! Runs a table's missions: up to N at once, each its own `vantage run` process (so each has its
//! own iceoryx2 prefix, chosen from its process id, and its own log), resuming what a folder
//! already holds, with a progress bar on the standard error.
//!
//! A mission whose folder holds its finished report is kept; one with other settings, a
//! checkpoint or an interrupted run is run again from an empty folder. A failed mission is
//! recorded (`outcome.json`, with the reason when the run left no report) and the others go on.
//! On Ctrl-C (SIGINT or SIGTERM) no new mission starts, the running ones are asked to stop (their
//! launchers stop the pipelines in order and write their reports, marked interrupted), and the
//! table stops once they have.

use crate::missions::{
    FolderState, LAUNCHER_LOG, MISSION_FILE, Mission, MissionFile, OUTCOME_FILE, Outcome, REPORT_FILE, inspect,
};
use anyhow::Context;
use iceoryx2_bb_posix::process::{Process, ProcessId};
use iceoryx2_bb_posix::signal::{Signal, SignalHandler};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::VecDeque;
use std::fs::File;
use std::io::Write;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};
use vantage_runtime::write_atomic;

/// How long a mission may take to stop after the table was interrupted before it is killed: its
/// launcher's own grace (10 s) and the time to write its outputs.
const STOP_GRACE: Duration = Duration::from_secs(40);

/// How the missions are run.
#[derive(Debug, Clone)]
pub struct RunnerConfig {
    /// Missions at once (at least 1).
    pub jobs: usize,
    /// The `vantage` executable the missions run (this one).
    pub program: PathBuf,
    /// Run again a mission whose folder holds a failed run.
    pub retry_failed: bool,
    /// The missions write `run.mcap` (else they run with `--no-record`).
    pub record: bool,
}

/// What a call of [`run_missions`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunSummary {
    /// Missions kept from an earlier run of the table.
    pub kept: usize,
    /// Missions run now that finished well, and that failed (or did not finish).
    pub done: usize,
    pub failed: usize,
    /// Missions not run: the table was interrupted first, or their folder is not a mission's.
    pub not_run: usize,
    pub interrupted: bool,
}

struct Running<'a> {
    mission: &'a Mission,
    dir: PathBuf,
    child: Child,
    started: Instant,
    asked_to_stop: bool,
}

fn status_text(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit {code}"),
        (None, Some(signal)) => format!("signal {signal}"),
        _ => "unknown".into(),
    }
}

/// The last line of the mission's log that is not empty: the launcher's error, when the run
/// failed before it could write a report.
fn last_log_line(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(LAUNCHER_LOG)).ok()?;
    text.lines().rev().find(|l| !l.trim().is_empty()).map(|l| l.trim().to_string())
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(value)? + "\n";
    write_atomic(path, |w| w.write_all(json.as_bytes()))?;
    Ok(())
}

/// Empties (or makes) the mission's folder, writes `mission.json` and starts its run.
fn start(mission: &Mission, dir: &Path, program: &Path, record: bool) -> anyhow::Result<Child> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).with_context(|| format!("cannot empty {}", dir.display()))?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let args = mission.run_args(dir, record);
    let command = std::iter::once("vantage".to_string()).chain(args.iter().cloned()).collect();
    write_json(&dir.join(MISSION_FILE), &MissionFile { mission: mission.clone(), command })?;
    let log_path = dir.join(LAUNCHER_LOG);
    let log = File::create(&log_path).with_context(|| format!("cannot create {}", log_path.display()))?;
    let err = log.try_clone()?;
    Command::new(program)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err)
        .spawn()
        .with_context(|| format!("cannot start {}", program.display()))
}

/// Records how a mission's process ended, and what its folder now holds.
fn finish(run: &Running, status: Option<ExitStatus>) -> FolderState {
    let exit = status.map_or_else(|| "unknown".to_string(), status_text);
    let reason = (!run.dir.join(REPORT_FILE).is_file()).then(|| {
        let line = last_log_line(&run.dir).unwrap_or_else(|| "no output".into());
        format!("{exit} without a {REPORT_FILE}: {line}")
    });
    let outcome = Outcome { exit, wall_time_s: run.started.elapsed().as_secs_f64(), reason };
    if let Err(e) = write_json(&run.dir.join(OUTCOME_FILE), &outcome) {
        eprintln!("[vantage] {e:#}");
    }
    inspect(&run.dir, Some(run.mission))
}

fn duration_text(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s}s"),
        60..3600 => format!("{}m {:02}s", s / 60, s % 60),
        _ => format!("{}h {:02}m", s / 3600, (s % 3600) / 60),
    }
}

/// The remaining wall time, from the mean wall time of the missions finished so far: the
/// queued missions' and what the running ones have left, shared by the jobs.
pub fn eta_s(finished_wall_s: &[f64], queued: usize, running_elapsed_s: &[f64], jobs: usize) -> Option<f64> {
    if finished_wall_s.is_empty() {
        return None;
    }
    let mean = finished_wall_s.iter().sum::<f64>() / finished_wall_s.len() as f64;
    let left: f64 = running_elapsed_s.iter().map(|e| (mean - e).max(0.0)).sum();
    Some((queued as f64 * mean + left) / jobs.max(1) as f64)
}

/// One mission to run and its folder.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionJob {
    pub mission: Mission,
    pub dir: PathBuf,
}

/// Runs the missions of `jobs` whose folders do not hold them finished yet, `config.jobs` at
/// once (`place` names where they are, for the messages). `after_each` is called after every
/// mission that ends (to rewrite the tables).
pub fn run_missions(
    place: &Path,
    missions: &[MissionJob],
    config: &RunnerConfig,
    mut after_each: impl FnMut(),
) -> anyhow::Result<RunSummary> {
    // Catch SIGINT and SIGTERM from here on (iceoryx2's handler; the missions' launchers install
    // their own), so that the table can stop its missions in order.
    let _ = SignalHandler::termination_requested();
    let mut summary = RunSummary::default();
    let mut queue: VecDeque<&MissionJob> = VecDeque::new();
    let mut notes: Vec<String> = Vec::new();
    for job in missions {
        let (m, dir) = (&job.mission, &job.dir);
        match inspect(dir, Some(m)) {
            FolderState::Finished(row) if row.status == "ok" || !config.retry_failed => summary.kept += 1,
            FolderState::Finished(_) => queue.push_back(job),
            FolderState::Absent => queue.push_back(job),
            FolderState::Stale(why) | FolderState::Unfinished(why) => {
                notes.push(format!("{}: {why}: run again", dir.display()));
                queue.push_back(job);
            }
            FolderState::Foreign => {
                notes.push(format!(
                    "{}: holds files but no {MISSION_FILE}, so it is not this table's: left alone, not run",
                    dir.display()
                ));
                summary.not_run += 1;
            }
        }
    }
    // A mission's name in the messages: its folder below `place`.
    let label = |dir: &Path| dir.strip_prefix(place).unwrap_or(dir).display().to_string();
    let total = queue.len();
    eprintln!(
        "[vantage] table: {} missions, {} already finished in {}, {total} to run, {} at once",
        missions.len(),
        summary.kept,
        place.display(),
        config.jobs
    );
    for n in &notes {
        eprintln!("[vantage] table: {n}");
    }
    if total == 0 {
        return Ok(summary);
    }
    let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("[vantage] table [{bar:30}] {pos}/{len} missions  {msg}")
            .context("the progress bar's template")?
            .progress_chars("=> "),
    );
    let mut running: Vec<Running> = Vec::new();
    let mut finished_wall_s: Vec<f64> = Vec::new();
    let mut interrupted_at: Option<Instant> = None;
    loop {
        if interrupted_at.is_none() && SignalHandler::termination_requested() {
            interrupted_at = Some(Instant::now());
            bar.suspend(|| {
                eprintln!(
                    "[vantage] table: interrupted: stopping the {} running missions, starting no other",
                    running.len()
                )
            });
        }
        if let Some(at) = interrupted_at {
            for r in running.iter_mut() {
                if !r.asked_to_stop {
                    let _ = Process::from_pid(ProcessId::new(r.child.id() as i32)).send_signal(Signal::Interrupt);
                    r.asked_to_stop = true;
                }
                if at.elapsed() > STOP_GRACE {
                    let _ = r.child.kill();
                }
            }
        }
        while interrupted_at.is_none() && running.len() < config.jobs.max(1) {
            let Some(MissionJob { mission: m, dir }) = queue.pop_front() else { break };
            let dir = dir.clone();
            match start(m, &dir, &config.program, config.record) {
                Ok(child) => {
                    running.push(Running { mission: m, dir, child, started: Instant::now(), asked_to_stop: false })
                }
                Err(e) => {
                    let reason = format!("{e:#}");
                    let outcome =
                        Outcome { exit: "not started".into(), wall_time_s: 0.0, reason: Some(reason.clone()) };
                    if dir.join(MISSION_FILE).is_file() {
                        let _ = write_json(&dir.join(OUTCOME_FILE), &outcome);
                    }
                    bar.suspend(|| eprintln!("[vantage] table: {}: failed: {reason}", label(&dir)));
                    summary.failed += 1;
                    bar.inc(1);
                    after_each();
                }
            }
        }
        let mut i = 0;
        while i < running.len() {
            let status = match running[i].child.try_wait() {
                Ok(None) => {
                    i += 1;
                    continue;
                }
                Ok(Some(status)) => Some(status),
                Err(_) => running[i].child.wait().ok(),
            };
            let run = running.swap_remove(i);
            let state = finish(&run, status);
            let name = label(&run.dir);
            let wall_s = run.started.elapsed().as_secs_f64();
            let line = match &state {
                FolderState::Finished(row) if row.status == "ok" => {
                    summary.done += 1;
                    finished_wall_s.push(wall_s);
                    format!(
                        "{name}: {} ({}) {:.1} min, {:.1} m, {} collisions ({} wall)",
                        if row.completed { "completed" } else { "not completed" },
                        row.termination,
                        row.time_min,
                        row.distance_m,
                        row.collisions,
                        duration_text(wall_s)
                    )
                }
                FolderState::Finished(row) => {
                    summary.failed += 1;
                    finished_wall_s.push(wall_s);
                    format!(
                        "{name}: failed: {} (see {})",
                        row.reason.as_deref().unwrap_or("no reason given"),
                        run.dir.join(LAUNCHER_LOG).display()
                    )
                }
                FolderState::Unfinished(why) if interrupted_at.is_some() => {
                    summary.not_run += 1;
                    format!("{name}: stopped ({why}); it runs again when the table resumes")
                }
                other => {
                    summary.failed += 1;
                    let why = match other {
                        FolderState::Unfinished(why) | FolderState::Stale(why) => why.clone(),
                        _ => "no mission folder".into(),
                    };
                    format!("{name}: did not finish: {why} (see {})", run.dir.join(LAUNCHER_LOG).display())
                }
            };
            bar.suspend(|| eprintln!("[vantage] table: {line}"));
            bar.inc(1);
            after_each();
        }
        let elapsed: Vec<f64> = running.iter().map(|r| r.started.elapsed().as_secs_f64()).collect();
        let eta = eta_s(&finished_wall_s, queue.len(), &elapsed, config.jobs);
        bar.set_message(format!(
            "done {}, running {}, failed {}, ETA {}",
            summary.done,
            running.len(),
            summary.failed,
            eta.map_or("-".to_string(), duration_text)
        ));
        if running.is_empty() && (queue.is_empty() || interrupted_at.is_some()) {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    bar.finish_and_clear();
    summary.not_run += queue.len();
    summary.interrupted = interrupted_at.is_some();
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eta_shares_the_mean_mission_among_the_jobs() {
        assert_eq!(eta_s(&[], 5, &[], 2), None);
        // Mean 30 s: 4 queued (120 s) and a running one 10 s in (20 s left), over 2 jobs.
        assert_eq!(eta_s(&[20.0, 40.0], 4, &[10.0], 2), Some(70.0));
        // A running mission past the mean has nothing left.
        assert_eq!(eta_s(&[30.0], 0, &[45.0], 1), Some(0.0));
        assert_eq!(duration_text(59.4), "59s");
        assert_eq!(duration_text(125.0), "2m 05s");
        assert_eq!(duration_text(7260.0), "2h 01m");
    }
}
