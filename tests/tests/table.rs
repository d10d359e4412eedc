//! `vantage table` end to end: the same missions with one job and with two, after an interrupt
//! and a failed mission, and from job lines run by a plain loop and collected; each time the
//! same `table.md`, byte for byte, as the reference table with one job.
//!
//! Every table here is the two-room test environment, `int` and `seq`, seed 1, to completion
//! (about 20 s of wall time a mission). The tests take turns (a lock), so that no more than two
//! missions share the machine.
#![allow(clippy::unwrap_used)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant, SystemTime};

/// The folder holding the workspace's binaries: the profile folder above `deps/`.
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap().to_path_buf();
    for name in ["vantage", "sim", "lrf", "planner"] {
        assert!(
            dir.join(name).is_file(),
            "{} is missing: build the binaries first (cargo build --release --workspace --bins)",
            dir.join(name).display()
        );
    }
    dir
}

fn base_dir() -> PathBuf {
    std::env::temp_dir().join(format!("vantage-table-{}", std::process::id()))
}

fn fresh(name: &str) -> PathBuf {
    let dir = base_dir().join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn env_file() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("envs/two_rooms.toml").to_str().unwrap().to_string()
}

/// The table's arguments but `--out` and `--jobs`.
fn table_args() -> Vec<String> {
    ["table", "--envs", &env_file(), "--strategies", "int,seq", "--seeds", "1", "--max-sim-time", "300"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

const MISSIONS: [&str; 2] = ["two_rooms-int-s1", "two_rooms-seq-s1"];

fn vantage(args: &[String], cwd: &Path) -> Output {
    std::fs::create_dir_all(cwd).unwrap();
    Command::new(bin_dir().join("vantage")).args(args).current_dir(cwd).output().unwrap()
}

fn table(out: &Path, jobs: usize, extra: &[&str]) -> Output {
    let mut args = table_args();
    args.extend(["--jobs".into(), jobs.to_string(), "--out".into(), out.to_str().unwrap().into()]);
    args.extend(extra.iter().map(|s| s.to_string()));
    vantage(&args, &base_dir())
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn report(dir: &Path) -> Value {
    serde_json::from_str(&read(&dir.join("report.json"))).unwrap()
}

fn modified(path: &Path) -> SystemTime {
    std::fs::metadata(path).unwrap().modified().unwrap()
}

/// One test's turn on the machine.
fn turn() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The reference: the table with one job, made once.
fn reference() -> &'static PathBuf {
    static REFERENCE: OnceLock<PathBuf> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let out = fresh("jobs1");
        let o = table(&out, 1, &[]);
        assert!(o.status.success(), "the reference table failed: {}", stderr(&o));
        for m in MISSIONS {
            let r = report(&out.join(m));
            assert_eq!((&r["status"], &r["completed"]), (&Value::from("ok"), &Value::from(true)), "{m}: {r}");
        }
        out
    })
}

fn wait_for(what: &str, timeout: Duration, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !done() {
        assert!(Instant::now() < deadline, "{what}: not within {timeout:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn two_jobs_give_the_same_missions_and_table_as_one_and_a_second_call_runs_nothing() {
    let _turn = turn();
    let one = reference();
    let two = fresh("jobs2");
    let o = table(&two, 2, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 to run, 2 at once"), "{}", stderr(&o));
    let md = read(&two.join("table.md"));
    assert_eq!(read(&one.join("table.md")), md, "table.md differs between --jobs 1 and --jobs 2");
    assert!(md.contains("| two_rooms | int vs seq | 1 |"), "{md}");
    // Each mission ran under its own prefix, and its trajectory is the same byte for byte.
    let prefixes: Vec<Value> = MISSIONS.iter().map(|m| report(&two.join(m))["run_prefix"].clone()).collect();
    assert_ne!(prefixes[0], prefixes[1]);
    for m in MISSIONS {
        let (a, b) = (
            std::fs::read(one.join(m).join("trajectory.csv")).unwrap(),
            std::fs::read(two.join(m).join("trajectory.csv")).unwrap(),
        );
        assert!(a == b, "{m}: the trajectories differ between --jobs 1 and --jobs 2");
        let mission: Value = serde_json::from_str(&read(&two.join(m).join("mission.json"))).unwrap();
        assert_eq!(mission["seed"], 1);
        assert_eq!(mission["command"][0], "vantage");
    }
    let table_json: Value = serde_json::from_str(&read(&two.join("table.json"))).unwrap();
    assert_eq!(table_json["missions"].as_array().unwrap().len(), 2);
    assert!(read(&two.join("table.svg")).contains("Distance (m)"));
    // Again: both missions are kept, nothing runs, the reports stay as they were.
    let before = modified(&two.join(MISSIONS[0]).join("report.json"));
    let o = table(&two, 2, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 already finished") && stderr(&o).contains("0 to run"), "{}", stderr(&o));
    assert_eq!(before, modified(&two.join(MISSIONS[0]).join("report.json")));
    assert_eq!(md, read(&two.join("table.md")));
}

#[test]
fn a_failed_mission_is_recorded_an_interrupted_table_resumes_and_retrying_gives_the_reference() {
    let _turn = turn();
    let one = reference();
    let out = fresh("resume");
    let mut args = table_args();
    args.extend(["--jobs".into(), "1".into(), "--out".into(), out.to_str().unwrap().into()]);
    let mut child = Command::new(bin_dir().join("vantage"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Kill the first mission's laser: the run fails and the table goes on with the second.
    let first = out.join(MISSIONS[0]);
    let lrf_config = first.join("config").join("lrf.toml").to_str().unwrap().to_string();
    wait_for("the first mission's lrf", Duration::from_secs(60), || !vantage_tests::pids_with(&lrf_config).is_empty());
    std::thread::sleep(Duration::from_millis(1500));
    for pid in vantage_tests::pids_with(&lrf_config) {
        assert!(Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap().success());
    }
    // Interrupt the table (only its own process: it stops the running mission itself) once the
    // second mission is under way.
    let second = out.join(MISSIONS[1]);
    let second_lrf = second.join("config").join("lrf.toml").to_str().unwrap().to_string();
    wait_for("the second mission's lrf", Duration::from_secs(60), || !vantage_tests::pids_with(&second_lrf).is_empty());
    std::thread::sleep(Duration::from_millis(1500));
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "the table did not stop within 60 s of the interrupt");
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("two_rooms-int-s1: failed: process lrf"), "{err}");
    assert!(vantage_tests::pids_with(out.to_str().unwrap()).is_empty(), "processes of the table are still alive");
    let md = read(&out.join("table.md"));
    assert!(md.contains("| two_rooms-int-s1 | failed |") && md.contains("process lrf"), "{md}");
    assert!(md.contains("- two_rooms-seq-s1: not finished (the run was interrupted)"), "{md}");
    // Resuming runs the interrupted mission and keeps the failed one.
    let failed_at = modified(&first.join("report.json"));
    let o = table(&out, 1, &[]);
    assert_eq!(o.status.code(), Some(1), "a failed mission makes the table fail: {}", stderr(&o));
    assert!(stderr(&o).contains("1 already finished") && stderr(&o).contains("1 to run"), "{}", stderr(&o));
    assert_eq!(failed_at, modified(&first.join("report.json")));
    assert_eq!(report(&second)["completed"], true);
    // --retry-failed runs the failed one again, and the table is the reference's.
    let o = table(&out, 1, &["--retry-failed"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 to run"), "{}", stderr(&o));
    assert_eq!(read(&one.join("table.md")), read(&out.join("table.md")));
}

#[test]
fn job_lines_run_by_a_plain_loop_collect_into_the_reference_table() {
    let _turn = turn();
    let one = reference();
    let work = fresh("emit");
    // Emitted with a relative --out: each line writes below the folder it runs in.
    let mut args = table_args();
    args.extend(["--out".into(), "t".into(), "--emit-jobs".into(), "jobs.txt".into()]);
    let o = vantage(&args, &work);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<String> = read(&work.join("jobs.txt")).lines().map(str::to_string).collect();
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(
        lines.iter().all(|l| l.starts_with("vantage table ") && l.ends_with(" --out t --missions-only")),
        "{lines:?}"
    );
    // Run each line as a batch system would: a shell, vantage on PATH.
    let path = format!("{}:{}", bin_dir().display(), std::env::var("PATH").unwrap_or_default());
    for line in &lines {
        let o = Command::new("sh").args(["-c", line]).current_dir(&work).env("PATH", &path).output().unwrap();
        assert!(o.status.success(), "{line}: {}", stderr(&o));
        assert!(!work.join("t").join("table.md").exists(), "a job line wrote a table");
    }
    // A line run again finds its mission finished.
    let o = Command::new("sh").args(["-c", &lines[0]]).current_dir(&work).env("PATH", &path).output().unwrap();
    assert!(o.status.success() && stderr(&o).contains("1 already finished"), "{}", stderr(&o));
    // Collect from the two mission folders (as if they came from two machines).
    let collect: Vec<String> = ["table", "--collect", "t/two_rooms-int-s1", "t/two_rooms-seq-s1", "--out", "collected"]
        .map(String::from)
        .to_vec();
    let o = vantage(&collect, &work);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read(&one.join("table.md")), read(&work.join("collected").join("table.md")));
    assert!(work.join("collected").join("table.svg").is_file());
}

#[test]
fn a_sweep_runs_a_table_per_setting_with_its_value_in_the_process_configuration() {
    let _turn = turn();
    let out = fresh("sweep");
    let mut args: Vec<String> =
        ["sweep", "--set", "viewpoints.free_area_growth_m2=10,20", "--set", "planner.strategy=int-geo"]
            .map(String::from)
            .to_vec();
    args.extend(["--envs".into(), env_file(), "--strategies".into(), "int-geo".into(), "--seeds".into(), "1".into()]);
    args.extend(["--max-sim-time".into(), "300".into(), "--jobs".into(), "2".into()]);
    args.extend(["--out".into(), out.to_str().unwrap().into()]);
    // The job lines first: one per mission and setting, each with its setting.
    let mut emit = args.clone();
    emit.extend(["--emit-jobs".into(), "sweep-jobs.txt".into()]);
    let o = vantage(&emit, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines = read(&out.join("sweep-jobs.txt"));
    assert_eq!(lines.lines().count(), 2, "{lines}");
    assert!(lines.contains("--set planner.strategy=int-geo --set viewpoints.free_area_growth_m2=10 --out"), "{lines}");
    let o = vantage(&args, &base_dir());
    assert!(o.status.success(), "{}", stderr(&o));
    for value in ["10", "20"] {
        let setting = out.join(format!("viewpoints.free_area_growth_m2={value}"));
        let mission = setting.join("two_rooms-int-geo-s1");
        let config = read(&mission.join("config").join("viewpoints.toml"));
        assert!(config.contains(&format!("free_area_growth_m2 = {value}")), "{config}");
        let md = read(&setting.join("table.md"));
        assert!(md.contains(&format!("`viewpoints.free_area_growth_m2={value}`")), "{md}");
        assert_eq!(report(&mission)["completed"], true);
    }
    let sweep = read(&out.join("sweep.md"));
    assert!(sweep.contains("# Sweep of viewpoints.free_area_growth_m2 = 10, 20: lockstep missions, seed 1"), "{sweep}");
    assert!(sweep.contains("In every setting: `planner.strategy=int-geo`."), "{sweep}");
    assert!(sweep.contains("| free_area_growth_m2=20 | two_rooms | int-geo | 1/1 |"), "{sweep}");
    let json: Value = serde_json::from_str(&read(&out.join("sweep.json"))).unwrap();
    assert_eq!(json["shapes"].as_array().unwrap().len(), 2, "{json}");
    assert!(read(&out.join("sweep.svg")).contains("two_rooms int-geo"));
}
