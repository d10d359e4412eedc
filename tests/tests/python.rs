//! Python stages (`python/`): the library's own tests, and the example planner, detector and
//! README stage swapped into real runs.
//!
//! They need the virtual environment the README's test command creates (`.venv`, with the
//! packages of `python/requirements.txt`), or a Python named by `VANTAGE_PYTHON`. Without one
//! they fail under CI and are skipped with a message elsewhere.
#![allow(clippy::unwrap_used)]

use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The Python interpreter with the pinned packages, or `None` (skipped) outside CI.
fn python() -> Option<PathBuf> {
    let path = std::env::var_os("VANTAGE_PYTHON").map(PathBuf::from).unwrap_or_else(|| repo().join(".venv/bin/python"));
    let has_binding =
        Command::new(&path).args(["-c", "import iceoryx2, numpy"]).output().is_ok_and(|o| o.status.success());
    if has_binding {
        return Some(path);
    }
    let what = format!(
        "{} with the packages of python/requirements.txt (python3 -m venv .venv && .venv/bin/pip install -r \
         python/requirements.txt, or set VANTAGE_PYTHON)",
        path.display()
    );
    let test = std::thread::current().name().unwrap_or("a test").to_string();
    assert!(!vantage_tests::under_ci(), "{test} needs {what}; under CI (CI=true) it must not pass without it");
    let _ = writeln!(std::io::stderr().lock(), "skipped {test}: it needs {what}");
    None
}

fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().to_path_buf()
}

/// `vantage run ARGS` with one process swapped for a Python example; it must succeed.
fn run_swapped(test: &str, python: &Path, process: &str, example: &str, args: &[&str]) -> Value {
    let out = std::env::temp_dir().join(format!("vantage-python-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let swap = format!("{process}={} {}", python.display(), repo().join("python/examples").join(example).display());
    let output = Command::new(bin_dir().join("vantage"))
        .arg("run")
        .args(args)
        .args(["--swap", &swap, "--progress", "0", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let log = std::fs::read_to_string(out.join("logs").join(format!("{process}.log"))).unwrap_or_default();
    assert!(
        output.status.success(),
        "vantage run {args:?} --swap {swap} failed: {}\n{process}.log:\n{log}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

/// The stage's entry of the report, with its latency figures filled in.
fn stage_report<'a>(report: &'a Value, name: &str) -> &'a Value {
    let stages = report["stages"].as_array().unwrap();
    let stage = stages.iter().find(|s| s["name"] == name).unwrap_or_else(|| panic!("no report of {name}: {report}"));
    assert!(stage["ticks"].as_u64().unwrap() > 10, "{stage}");
    assert!(stage["tick_compute"]["p99_us"].as_f64().unwrap() > 0.0, "{stage}");
    for input in stage["inputs"].as_array().unwrap() {
        assert!(input["received"].as_u64().unwrap() > 0, "{input}");
        assert!(input["hop_latency"]["p50_us"].as_f64().unwrap() > 0.0, "{input}");
    }
    for output in stage["outputs"].as_array().unwrap() {
        assert!(output["published"].as_u64().unwrap() > 0, "{output}");
    }
    stage
}

#[test]
fn the_python_library_s_own_tests_pass() {
    let Some(python) = python() else { return };
    let output = Command::new(python)
        .args(["-m", "unittest", "discover", "-s", "tests"])
        .current_dir(repo().join("python"))
        .output()
        .unwrap();
    assert!(output.status.success(), "python unittest failed:\n{}", String::from_utf8_lossy(&output.stderr));
}

#[test]
fn a_python_nearest_viewpoint_planner_completes_the_two_room_mission() {
    let Some(python) = python() else { return };
    let env = repo().join("tests/envs/two_rooms.toml");
    let args = ["--env", env.to_str().unwrap(), "--strategy", "int", "--max-sim-time", "300"];
    let report = run_swapped("planner", &python, "planner", "nearest_planner.py", &args);
    assert_eq!((&report["status"], &report["completed"]), (&Value::from("ok"), &Value::from(true)), "{report}");
    assert_eq!(report["mission"]["termination"], "completed", "{}", report["mission"]);
    assert_eq!(report["collisions"], 0);
    assert_eq!(report["objects"]["verified_true_positives"], 4, "{}", report["objects"]);
    let planner = stage_report(&report, "planner");
    let services: Vec<&str> =
        planner["outputs"].as_array().unwrap().iter().map(|o| o["service"].as_str().unwrap()).collect();
    assert_eq!(services, ["vantage/planner/tour", "vantage/planner/mission"]);
    // The process the report names is the Python program, and it exited cleanly.
    let process = report["processes"].as_array().unwrap().iter().find(|p| p["name"] == "planner").unwrap();
    assert!(process["command"].to_string().contains("nearest_planner.py"), "{process}");
    assert_eq!(process["exit_status"], "exit 0", "{process}");
}

#[test]
fn a_python_instance_detector_finds_the_seen_objects_of_environment_a() {
    let Some(python) = python() else { return };
    let report =
        run_swapped("detector", &python, "detector", "instance_detector.py", &["--env", "A", "--pipeline", "semantic"]);
    let objects = &report["objects"];
    assert!(objects["precision"].as_f64().unwrap() >= 0.9, "{objects}");
    assert!(objects["recall_seen"].as_f64().unwrap() >= 0.9, "{objects}");
    assert!(objects["verified"].as_u64().unwrap() > 0, "{objects}");
    stage_report(&report, "detector");
}

#[test]
fn the_readme_s_python_stage_drives_for_a_simulated_minute() {
    let Some(python) = python() else { return };
    let source = std::fs::read_to_string(repo().join("python/examples/wander.py")).unwrap();
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    assert!(readme.contains(&source), "README.md must show python/examples/wander.py as it is");
    let report = run_swapped("wander", &python, "driver", "wander.py", &["--env", "A", "--pipeline", "drive"]);
    assert_eq!(report["termination"], "mission_done", "{report}");
    let sim_time = report["sim_time_s"].as_f64().unwrap();
    assert!((60.0..61.0).contains(&sim_time), "{sim_time}");
    assert!(report["distance_m"].as_f64().unwrap() > 5.0, "{report}");
    stage_report(&report, "driver");
}
