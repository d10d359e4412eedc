//! End to end: the real launcher starts the real processes, which talk over shared memory.
#![allow(clippy::unwrap_used)]

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// The folder holding the workspace's binaries: the profile folder above `deps/`.
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap().to_path_buf();
    for name in ["vantage", "sim", "lrf", "rgbd", "driver"] {
        assert!(
            dir.join(name).is_file(),
            "{} is missing: build the binaries first (cargo build --release --workspace --bins)",
            dir.join(name).display()
        );
    }
    dir
}

fn out_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vantage-e2e-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn vantage(args: &[&str]) -> Output {
    Command::new(bin_dir().join("vantage")).args(args).output().unwrap()
}

/// `vantage run ARGS --progress 0 --out DIR` into the test's own directory; it must succeed.
/// Returns the directory and its `report.json`.
fn run_to(test: &str, args: &[&str]) -> (PathBuf, Value) {
    run_to_dir(&out_dir(test), args)
}

fn run_drive(test: &str, seed: u64, sim_time_s: f64) -> (PathBuf, Value) {
    let (time, seed) = (sim_time_s.to_string(), seed.to_string());
    run_to(test, &["--env", "A", "--pipeline", "drive", "--max-sim-time", &time, "--seed", &seed])
}

#[test]
fn a_run_profiles_its_processes_and_writes_a_bounded_trace_of_its_ticks() {
    let (out, r) =
        run_to("trace", &["--env", "A", "--pipeline", "slam", "--max-sim-time", "12", "--trace-window", "5"]);
    // CPU time and peak memory, measured from /proc, for every process.
    for p in r["processes"].as_array().unwrap() {
        assert!(p["cpu_time_s"].as_f64().unwrap() > 0.0, "{p}");
        assert!(p["peak_rss_mib"].as_f64().unwrap() > 1.0, "{p}");
    }
    // In lockstep the clock waits for someone all the time: the shares add up to at most 1.
    let shares: f64 = r["stages"].as_array().unwrap().iter().filter_map(|s| s["clock_share"].as_f64()).sum();
    assert!(shares > 0.2 && shares <= 1.0, "{shares}");
    let trace: Value = serde_json::from_str(&std::fs::read_to_string(out.join("trace.json")).unwrap()).unwrap();
    let events = trace["traceEvents"].as_array().unwrap();
    let of = |ph: &str| events.iter().filter(|e| e["ph"] == ph).collect::<Vec<_>>();
    let names: Vec<&str> = of("M").iter().map(|e| e["args"]["name"].as_str().unwrap()).collect();
    for process in ["sim", "lrf", "rgbd", "driver", "slam", "launcher"] {
        assert!(names.contains(&process), "{names:?}");
    }
    // A slice per tick and process, only from the last 5 s of the 12 (100 ticks at 20 Hz, plus one).
    let slices = of("X");
    let sim_ticks: Vec<u64> =
        slices.iter().filter(|e| e["pid"] == 0).map(|e| e["args"]["tick"].as_u64().unwrap()).collect();
    assert!((100..=102).contains(&sim_ticks.len()), "{}", sim_ticks.len());
    assert!(sim_ticks.iter().all(|t| *t >= 139), "{sim_ticks:?}");
    for e in &slices {
        assert!(e["ts"].as_f64().unwrap() >= 0.0 && e["dur"].as_f64().unwrap() >= 0.0, "{e}");
        assert!(e["pid"].is_u64() && e["tid"].is_u64(), "{e}");
    }
    // Every flow starts and finishes once, later than it started, on the subscriber's process.
    let (starts, ends) = (of("s"), of("f"));
    assert!(!starts.is_empty() && starts.len() == ends.len());
    let mut by_id = std::collections::BTreeMap::new();
    for s in &starts {
        assert!(by_id.insert(s["id"].as_u64().unwrap(), *s).is_none(), "id used twice: {s}");
    }
    for f in &ends {
        let s = by_id.remove(&f["id"].as_u64().unwrap()).unwrap_or_else(|| panic!("a finish without a start: {f}"));
        assert_eq!(s["name"], f["name"]);
        assert!(f["ts"].as_f64().unwrap() >= s["ts"].as_f64().unwrap(), "{s} {f}");
    }
    assert!(ends.iter().any(|f| f["name"] == "vantage/lrf/scan"), "scans reach SLAM");
    // `vantage profile` reads it back.
    let profile = vantage(&["profile", out.to_str().unwrap()]);
    assert!(profile.status.success(), "{}", String::from_utf8_lossy(&profile.stderr));
    let text = String::from_utf8(profile.stdout).unwrap();
    assert!(text.lines().any(|l| l.starts_with("slam ")), "{text}");
    assert!(text.contains("scan at SLAM") && text.contains("frame at the detector"), "{text}");
}

#[test]
fn drive_pipeline_runs_twenty_simulated_seconds_and_reports() {
    let (out, r) = run_drive("drive20", 1, 20.0);
    assert_eq!(r["status"], "ok", "{r:#}");
    assert_eq!(r["termination"], "time_limit");
    assert_eq!(r["environment"], "A");
    assert_eq!(r["clock"], "lockstep");
    // The recorder asks to stop at tick 400 (20 s at 20 Hz); the simulator adds the shutdown tick.
    assert_eq!(r["ticks"], 401);
    assert!((r["sim_time_s"].as_f64().unwrap() - 20.05).abs() < 1e-9, "{}", r["sim_time_s"]);
    // Counts follow from the rates: 402 ticks (0..=401), scans every 2nd tick, frames every 4th.
    let m = &r["messages"];
    assert_eq!(m["vantage/clock"], 402);
    assert_eq!(m["vantage/sim/ground_truth"], 402);
    assert_eq!(m["vantage/sim/odometry"], 402);
    assert_eq!(m["vantage/lrf/scan"], 201);
    assert_eq!(m["vantage/rgbd/frame"], 101);
    assert_eq!(m["vantage/cmd_vel"], 402);
    assert_eq!(r["collisions"], 0);
    let distance = r["distance_m"].as_f64().unwrap();
    assert!(distance > 3.0 && distance < 10.5, "the driver moved {distance} m in 20 s");
    // Every process exited cleanly and reported its latencies.
    for p in r["processes"].as_array().unwrap() {
        assert_eq!(p["exit_status"], "exit 0", "{p}");
        assert!(out.join(p["log"].as_str().unwrap()).is_file());
    }
    assert_eq!(r["missing_stage_reports"].as_array().unwrap().len(), 0);
    let lrf = r["stages"].as_array().unwrap().iter().find(|s| s["name"] == "lrf").unwrap();
    let hop = &lrf["inputs"][0]["hop_latency"];
    assert!(hop["count"].as_u64().unwrap() >= 400, "{hop}");
    assert!(hop["p50_us"].as_f64().unwrap() > 0.0);
    assert!(lrf["extra"]["raycast_per_scan_p50_us"].as_f64().unwrap() > 0.0);
    // trajectory.csv: a header and one row per tick.
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 402);
    assert!(csv.starts_with("tick,time_s,gt_x_m"));
    // The driver's mission state is reported; the picture and the 2D coverage need a planner.
    assert_eq!(r["mission"]["phase"], "route", "{}", r["mission"]);
    assert!(r.get("coverage_2d").is_none());
    assert!(!out.join("mission.png").exists(), "mission.png without a planner");
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let prefix = r["run_prefix"].as_str().unwrap();
    assert!(vantage_runtime::run_files(prefix).is_empty(), "{:?}", vantage_runtime::run_files(prefix));
}

#[test]
fn lockstep_runs_with_one_seed_give_identical_trajectories_even_two_at_once() {
    // Two runs at the same time on one machine: each has its own prefix and never sees the
    // other's services (a message of one in the other would change its trajectory).
    let other = std::thread::spawn(|| run_drive("det_b", 7, 8.0));
    let (a, ra) = run_drive("det_a", 7, 8.0);
    let (b, rb) = other.join().unwrap();
    assert_ne!(ra["run_prefix"], rb["run_prefix"]);
    let (c, _) = run_drive("det_c", 8, 8.0);
    let ta = std::fs::read(a.join("trajectory.csv")).unwrap();
    let tb = std::fs::read(b.join("trajectory.csv")).unwrap();
    let tc = std::fs::read(c.join("trajectory.csv")).unwrap();
    assert!(ta == tb, "same seed, different trajectories");
    assert!(ta != tc, "different seeds should give different odometry noise");
}

#[test]
fn killing_a_process_stops_the_run_and_cleans_up() {
    let out = out_dir("kill");
    let mut launcher = Command::new(bin_dir().join("vantage"))
        .args(["run", "--env", "B", "--max-sim-time", "300", "--clock", "realtime", "--rtf", "1", "--progress", "0"])
        .arg("--out")
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let lrf_config = out.join("config").join("lrf.toml");
    let needle = lrf_config.to_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    let lrf_pid = loop {
        if let Some(pid) = vantage_tests::pids_with(&needle).first() {
            break *pid;
        }
        assert!(Instant::now() < deadline, "lrf never started");
        std::thread::sleep(Duration::from_millis(50));
    };
    // Let the run get going, then kill the laser.
    std::thread::sleep(Duration::from_millis(1500));
    let killed_at = Instant::now();
    assert!(Command::new("kill").args(["-9", &lrf_pid.to_string()]).status().unwrap().success());
    let status = launcher.wait().unwrap();
    let stop_time = killed_at.elapsed();
    assert!(!status.success(), "the launcher must fail when a process dies");
    assert!(stop_time < Duration::from_secs(10), "took {stop_time:?} to stop");
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut launcher.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(stderr.contains("process lrf") && stderr.contains("signal 9"), "{stderr}");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["status"], "failed");
    assert!(r["error"].as_str().unwrap().contains("lrf"), "{}", r["error"]);
    // Every other process of the run is gone and its shared memory removed.
    assert!(vantage_tests::pids_with(out.to_str().unwrap()).is_empty(), "processes of the run are still alive");
    let prefix = r["run_prefix"].as_str().unwrap();
    assert!(vantage_runtime::run_files(prefix).is_empty(), "{:?}", vantage_runtime::run_files(prefix));
}

#[test]
fn a_stage_killed_after_a_simulated_minute_leaves_the_figures_trajectory_and_map_reached() {
    let out = out_dir("slam-killed");
    let mut launcher = Command::new(bin_dir().join("vantage"))
        .args(["run", "--env", "A", "--strategy", "int", "--progress", "0", "--no-record", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The first checkpoint says the run passed 60 simulated seconds; then SLAM dies.
    let deadline = Instant::now() + Duration::from_secs(120);
    let slam_config = out.join("config").join("slam.toml");
    let slam_pid = loop {
        let checkpoint = std::fs::read_to_string(out.join("report.json")).ok();
        let passed = checkpoint
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .is_some_and(|r| r["sim_time_s"].as_f64().unwrap_or(0.0) >= 60.0);
        if passed && let Some(pid) = vantage_tests::pids_with(slam_config.to_str().unwrap()).first() {
            break *pid;
        }
        assert!(Instant::now() < deadline, "no checkpoint at 60 s within 120 s");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(Command::new("kill").args(["-9", &slam_pid.to_string()]).status().unwrap().success());
    let status = launcher.wait().unwrap();
    assert!(!status.success(), "the launcher must fail when a process dies");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["status"], "failed", "{r}");
    assert!(r["error"].as_str().unwrap().contains("slam"), "{}", r["error"]);
    // The true figures reached (a lockstep run goes on for a moment after the checkpoint was read).
    let (sim, dist) = (r["sim_time_s"].as_f64().unwrap(), r["distance_m"].as_f64().unwrap());
    assert!((60.0..120.0).contains(&sim) && dist > 5.0, "{sim} s, {dist} m");
    assert!(r["ticks"].as_u64().unwrap() >= 1200, "{}", r["ticks"]);
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.lines().count() >= 1200 && csv.ends_with('\n'), "{} rows", csv.lines().count());
    assert!(out.join("map.pgm").is_file() && out.join("map.yaml").is_file());
    assert!(vantage_tests::pids_with(out.to_str().unwrap()).is_empty(), "processes of the run are still alive");
}

/// A mission on an environment written for the test: its report's `mission` section.
fn mission_on(test: &str, env_toml: &str) -> Value {
    let dir = out_dir(test);
    std::fs::create_dir_all(&dir).unwrap();
    let env = dir.join("env.toml");
    std::fs::write(&env, env_toml).unwrap();
    let out = dir.join("run");
    let args = ["--env", env.to_str().unwrap(), "--strategy", "int", "--max-sim-time", "300", "--no-record"];
    let (_, r) = run_to_dir(&out, &args);
    r["mission"].clone()
}

/// `vantage run ARGS --progress 0 --out OUT`; it must succeed. Returns OUT and its `report.json`.
fn run_to_dir(out: &Path, args: &[&str]) -> (PathBuf, Value) {
    let mut all = vec!["run"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--progress", "0", "--out", out.to_str().unwrap()]);
    let output = vantage(&all);
    assert!(output.status.success(), "vantage {all:?} failed: {}", String::from_utf8_lossy(&output.stderr));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    (out.to_path_buf(), report)
}

#[test]
fn an_enclosed_start_and_a_floor_without_walls_in_range_end_clearly_and_say_why() {
    let walls = "[[walls]]\npoints = [[0, 0], [50, 0], [50, 50], [0, 50], [0, 0]]\nthickness_m = 0.2\n";
    // Every wall 25 m away, beyond the laser's range: nothing returns, nothing is mapped.
    let open = format!(
        "name = \"open\"\nwidth_m = 50.0\nheight_m = 50.0\nroute = [[25.0, 25.0], [27.0, 25.0]]\n\n\
         [robot_start]\nx = 25.0\ny = 25.0\nyaw_deg = 0.0\n\n{walls}"
    );
    let m = mission_on("open-floor", &open);
    assert_eq!(m["termination"], "no_reachable_goal", "{m}");
    assert!(m["why"].as_str().unwrap().contains("no free space"), "{m}");
    // A 2 m box around the start: complete, but the report says the start is enclosed.
    let enclosed = format!(
        "name = \"enclosed\"\nwidth_m = 50.0\nheight_m = 50.0\nroute = [[25.0, 25.0], [25.2, 25.0]]\n\n\
         [robot_start]\nx = 25.0\ny = 25.0\nyaw_deg = 0.0\n\n{walls}\n\
         [[walls]]\npoints = [[24, 24], [26, 24], [26, 26], [24, 26], [24, 24]]\nthickness_m = 0.1\n"
    );
    let m = mission_on("enclosed", &enclosed);
    assert_eq!(m["termination"], "completed", "{m}");
    assert!(m["why"].as_str().unwrap().contains("enclosed"), "{m}");
    // A vase on a 2.2 m shelf, above every view of the paper's fixed camera: the mission
    // completes, finds the chair, and says that one object could not be seen from anywhere.
    let shelf = "name = \"shelf\"\nwidth_m = 6.0\nheight_m = 4.0\nroute = [[1.5, 2.0], [4.5, 2.0]]\n\n\
         [robot_start]\nx = 1.5\ny = 2.0\nyaw_deg = 0.0\n\n\
         [[walls]]\npoints = [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]\nthickness_m = 0.2\n\n\
         [[furniture]]\nid = \"shelf\"\nkind = \"shelf\"\ncenter = [5.5, 3.5]\nsize = [0.8, 0.4]\nheight_m = 2.2\n\n\
         [[objects]]\nclass = \"vase\"\non = \"shelf\"\ncenter = [5.5, 3.5]\nsize = [0.15, 0.15, 0.3]\n\n\
         [[objects]]\nclass = \"chair\"\ncenter = [3.0, 1.0]\nsize = [0.5, 0.5, 0.9]\n";
    let dir = out_dir("shelf");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("env.toml"), shelf).unwrap();
    let env = dir.join("env.toml");
    let args = ["--env", env.to_str().unwrap(), "--strategy", "int", "--max-sim-time", "300", "--no-record"];
    let fixed = [&args[..], &["--set", "robot.camera.head.enabled=false"]].concat();
    let (_, r) = run_to_dir(&dir.join("run"), &fixed);
    assert_eq!(r["mission"]["termination"], "completed", "{}", r["mission"]);
    let why = r["mission"]["why"].as_str().unwrap();
    assert!(why.contains("1 of the 2 objects no reachable pose of the camera can see"), "{why}");
    let o = &r["objects"];
    assert_eq!((&o["observable_count"], &o["ground_truth_count"]), (&json!(1), &json!(2)), "{o}");
    assert_eq!((&o["recall"], &o["recall_observable"]), (&json!(0.5), &json!(1.0)), "{o}");
    assert_eq!(r["camera"]["head"], false, "{}", r["camera"]);
    // The tilting head looks up to 52.5 degrees: some pose sees the vase, and the report counts
    // it among the observable objects.
    let (_, r) = run_to_dir(&dir.join("head"), &args);
    assert_eq!(r["mission"]["termination"], "completed", "{}", r["mission"]);
    assert_eq!(r["objects"]["observable_count"], 2, "{}", r["objects"]);
    assert_eq!(r["camera"]["head"], true, "{}", r["camera"]);
}

#[test]
fn a_stopped_stage_is_named_within_the_stall_timeout_and_nothing_is_left_running() {
    let out = out_dir("stall");
    let mut launcher = Command::new(bin_dir().join("vantage"))
        .args(["run", "--env", "A", "--pipeline", "slam", "--max-sim-time", "600", "--stall-timeout", "2"])
        .args(["--progress", "0", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let needle = out.join("config").join("slam.toml").to_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    let slam_pid = loop {
        if let Some(pid) = vantage_tests::pids_with(&needle).first() {
            break *pid;
        }
        assert!(Instant::now() < deadline, "slam never started");
        std::thread::sleep(Duration::from_millis(50));
    };
    std::thread::sleep(Duration::from_millis(1500));
    let stopped_at = Instant::now();
    assert!(Command::new("kill").args(["-STOP", &slam_pid.to_string()]).status().unwrap().success());
    let status = launcher.wait().unwrap();
    let took = stopped_at.elapsed();
    assert!(!status.success(), "a stalled run fails");
    assert!(took < Duration::from_secs(8), "took {took:?} to notice a 2 s stall");
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut launcher.stderr.take().unwrap(), &mut stderr).unwrap();
    let named = format!("no acknowledgement from slam (pid {slam_pid}) for 2.");
    assert!(stderr.contains("lockstep stalled at tick") && stderr.contains(&named), "{stderr}");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["status"], "failed");
    assert!(r["sim_time_s"].as_f64().unwrap() > 0.0 && r["ticks"].as_u64().unwrap() > 0, "{r}");
    assert!(vantage_tests::pids_with(out.to_str().unwrap()).is_empty(), "processes of the run are still alive");
}

#[test]
fn a_killed_launcher_leaves_its_last_checkpoint_and_its_stages_stop_within_two_seconds() {
    let out = out_dir("orphans");
    let mut launcher = Command::new(bin_dir().join("vantage"))
        .args(["run", "--env", "A", "--strategy", "int", "--max-sim-time", "600", "--progress", "0", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let needle = out.to_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    while vantage_tests::pids_with(&needle).len() < 8 {
        assert!(Instant::now() < deadline, "the processes never started");
        std::thread::sleep(Duration::from_millis(50));
    }
    // The first checkpoint comes after 60 simulated seconds: the launcher's report.json,
    // trajectory.csv, map and semantic map, and SLAM's cloud.ply.
    while !out.join("report.json").is_file() || !out.join("cloud.ply").is_file() {
        assert!(Instant::now() < deadline, "no checkpoint after 60 s of wall time");
        std::thread::sleep(Duration::from_millis(50));
    }
    launcher.kill().unwrap();
    launcher.wait().unwrap();
    let killed_at = Instant::now();
    while !vantage_tests::pids_with(&needle).is_empty() {
        assert!(killed_at.elapsed() < Duration::from_secs(2), "still running: {:?}", vantage_tests::pids_with(&needle));
        std::thread::sleep(Duration::from_millis(20));
    }
    let log = std::fs::read_to_string(out.join("logs/slam.log")).unwrap();
    assert!(log.contains("the launcher (pid") && log.contains("is gone"), "{log}");
    // The checkpoint has the figures reached, each file whole.
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!((&r["status"], &r["termination"]), (&json!("running"), &json!("running")), "{r}");
    assert!(r["sim_time_s"].as_f64().unwrap() >= 60.0 && r["distance_m"].as_f64().unwrap() > 1.0, "{r}");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.lines().count() >= 1200 && csv.ends_with('\n'), "{} rows", csv.lines().count());
    // The map of the last grid, PGM and YAML, the PGM whole (its header's size).
    let pgm = std::fs::read(out.join("map.pgm")).unwrap();
    let lines: Vec<&[u8]> = pgm.splitn(5, |b| *b == b'\n').collect();
    let size: Vec<usize> = std::str::from_utf8(lines[2]).unwrap().split(' ').map(|v| v.parse().unwrap()).collect();
    assert!(lines[0] == b"P5" && lines[3] == b"255" && lines[4].len() == size[0] * size[1], "{size:?}");
    let yaml = std::fs::read_to_string(out.join("map.yaml")).unwrap();
    assert!(yaml.contains("image: map.pgm"), "{yaml}");
    // The point cloud whole (three f32 per vertex after the header), and the objects mapped so far.
    let ply = std::fs::read(out.join("cloud.ply")).unwrap();
    let header_end = ply.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = std::str::from_utf8(&ply[..header_end]).unwrap();
    let n: usize = header.lines().find_map(|l| l.strip_prefix("element vertex ")).unwrap().parse().unwrap();
    assert!(n > 1000 && ply.len() == header_end + 12 * n, "{n} vertices, {} bytes", ply.len());
    let semantic: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("semantic_map.json")).unwrap()).unwrap();
    assert!(semantic["objects"].is_array(), "{semantic}");
    // What the dead launcher left in shared memory, `vantage clean` removes and names.
    let prefix = format!("vtg{}_", launcher.id());
    let left = vantage_runtime::run_files(&prefix);
    assert!(!left.is_empty(), "a kill -9 leaves the launcher's own node behind");
    let clean = vantage(&["clean"]);
    assert!(clean.status.success(), "{}", String::from_utf8_lossy(&clean.stderr));
    let said = String::from_utf8(clean.stdout).unwrap();
    assert!(said.contains(&prefix) && said.contains("removed"), "{said}");
    assert!(vantage_runtime::run_files(&prefix).is_empty(), "{:?}", vantage_runtime::run_files(&prefix));
}

#[test]
fn unknown_environment_and_bad_swap_are_clear_errors() {
    let out = vantage(&["run", "--env", "Z", "--progress", "0", "--out", out_dir("badenv").to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no environment \"Z\""), "{err}");
    let out = vantage(&["run", "--swap", "slam=foo", "--out", out_dir("badswap").to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no process named \"slam\""));
}

#[test]
fn envs_lists_the_builtin_environments_and_the_imported_plans_as_json() {
    let out = vantage(&["envs", "--json"]);
    assert!(out.status.success());
    let list: Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = list.as_array().unwrap().iter().map(|e| e["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["A", "B", "C", "D", "houseexpo-0000", "kth-52", "kth-53"]);
    for e in &list.as_array().unwrap()[..4] {
        assert_eq!(e["width_m"], 20.0);
        assert_eq!(e["height_m"], 20.0);
        assert!(e["n_objects"].as_u64().unwrap() >= 10);
    }
    // The imported plans hold objects where the robot reaches (at true size, behind no door
    // narrower than twice its clearance): one in the HouseExpo flat's first room today.
    for e in &list.as_array().unwrap()[4..] {
        assert!(e["n_objects"].as_u64().unwrap() >= 1, "{e}");
    }
}

#[test]
fn check_env_reports_errors_with_file_line_and_column() {
    let dir = out_dir("checkenv");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("broken.toml");
    std::fs::write(&file, "name = \"broken\"\nwidth_m = 10.0\nheight_m = \"ten\"\n").unwrap();
    let out = vantage(&["check-env", file.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("{}:3:", file.display())), "{err}");
    let _ = Path::new(&dir);
}

#[test]
fn default_routes_of_all_environments_complete_without_collisions() {
    for env in ["A", "B", "C", "D"] {
        let out = out_dir(&format!("route_{env}"));
        let output =
            vantage(&["run", "--env", env, "--max-sim-time", "600", "--progress", "0", "--out", out.to_str().unwrap()]);
        assert!(output.status.success(), "{env}: {}", String::from_utf8_lossy(&output.stderr));
        let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        assert_eq!(r["termination"], "mission_done", "{env}: the route was not finished in 600 s");
        assert_eq!(r["completed"], true, "{env}");
        assert_eq!(r["collisions"], 0, "{env}");
        assert!(r["distance_m"].as_f64().unwrap() > 50.0, "{env}: {}", r["distance_m"]);
    }
}

#[test]
fn tsp_command_reproduces_the_optimal_tour_length_and_stays_near_it() {
    let Some(dir) = vantage_tests::reference_data("tsplib") else { return };
    let tsp = dir.join("eil51.tsp");
    let opt = dir.join("eil51.opt.tour");
    let out = vantage(&["tsp", tsp.to_str().unwrap(), "--opt-tour", opt.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("optimal tour") && text.contains("length 426,"), "{text}");
    let length: f64 = text.split("tour length ").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    assert!(length <= 426.0 * 1.06, "{length}");
}

fn run_pipeline(test: &str, pipeline: &str, env: &str, sim_time_s: f64) -> (PathBuf, Value) {
    run_to(test, &["--env", env, "--pipeline", pipeline, "--max-sim-time", &sim_time_s.to_string()])
}

#[test]
fn slam_pipeline_meets_the_accuracy_bars_on_environment_a() {
    let (out, r) = run_pipeline("slam_a", "slam", "A", 120.0);
    let s = &r["slam"];
    assert_eq!(s["pose_source"], "slam", "{s}");
    let ate = s["ate_rmse_m"].as_f64().unwrap();
    let odo = s["odometry_ate_rmse_m"].as_f64().unwrap();
    assert!(ate <= 0.05, "SLAM ATE {ate} m");
    assert!(ate <= odo / 5.0, "SLAM ATE {ate} m against odometry {odo} m");
    let iou = s["free_iou"].as_f64().unwrap();
    assert!(iou >= 0.9, "free-space IoU {iou}");
    for file in ["map.pgm", "map.yaml", "cloud.ply", "trajectory.csv"] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let yaml = std::fs::read_to_string(out.join("map.yaml")).unwrap();
    for key in ["image:", "resolution:", "origin:", "negate:", "occupied_thresh:", "free_thresh:"] {
        assert!(yaml.contains(key), "{key} missing from map.yaml:\n{yaml}");
    }
    // An estimate per scan: every second tick of the 20 Hz clock.
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let with_estimate = csv.lines().skip(1).filter(|l| !l.ends_with(",,")).count();
    assert!(with_estimate >= 1150, "{with_estimate} rows with an estimate over 120 s");
}

#[test]
fn semantic_pipeline_meets_the_detection_bars_on_environment_a() {
    let (out, r) = run_pipeline("semantic_a", "semantic", "A", 600.0);
    assert_eq!(r["termination"], "mission_done", "the route should be finished");
    let o = &r["objects"];
    let recall_seen = o["recall_seen"].as_f64().unwrap();
    let precision = o["precision"].as_f64().unwrap();
    let mean_error = o["mean_localisation_error_m"].as_f64().unwrap();
    assert!(recall_seen >= 0.9, "recall of the objects the camera saw within 4 m: {recall_seen} ({o})");
    assert!(precision >= 0.9, "precision {precision} ({o})");
    assert!(mean_error <= 0.15, "mean localisation error {mean_error} m");
    let map: Value = serde_json::from_str(&std::fs::read_to_string(out.join("semantic_map.json")).unwrap()).unwrap();
    let objects = map["objects"].as_array().unwrap();
    assert_eq!(objects.len() as u64, o["detected"].as_u64().unwrap());
    for key in [
        "id",
        "class",
        "x",
        "y",
        "z",
        "best_confidence",
        "first_confidence",
        "low_confidence",
        "verified",
        "n_observations",
        "first_seen_s",
        "verified_s",
    ] {
        assert!(objects[0].get(key).is_some(), "{key} missing from {}", objects[0]);
    }
}

#[test]
fn viewpoints_command_draws_the_sets_on_a_saved_map() {
    let (out, _) = run_pipeline("vp_map", "slam", "B", 40.0);
    let png = out.join("inspection");
    let output = vantage(&[
        "viewpoints",
        "--map",
        out.join("map.yaml").to_str().unwrap(),
        "--pose",
        "2.0,2.0",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(text.contains("V_c:") && text.contains("V_e:"), "{text}");
    let bytes = std::fs::read(png.join("viewpoints.png")).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn slam_log_command_scores_the_intel_log() {
    let Some(log) = vantage_tests::reference_data("carmen/intel-corrected.log.gz") else { return };
    let out = out_dir("intel");
    let output = vantage(&["slam-log", log.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let e: Value = serde_json::from_str(&std::fs::read_to_string(out.join("slam_eval.json")).unwrap()).unwrap();
    assert_eq!(e["n_scans"], 910);
    let slam = &e["slam"];
    let odo = &e["odometry"];
    let t = slam["relative"]["trans_mean_m"].as_f64().unwrap();
    let rot = slam["relative"]["rot_mean_deg"].as_f64().unwrap();
    let ate = slam["absolute"]["rmse_m"].as_f64().unwrap();
    assert!(t <= 0.05 && rot <= 1.0 && ate <= 0.3, "SLAM on Intel: {slam}");
    assert!(t < odo["relative"]["trans_mean_m"].as_f64().unwrap() && ate < odo["absolute"]["rmse_m"].as_f64().unwrap());
    assert!(out.join("map.pgm").is_file() && out.join("map.yaml").is_file());
}

#[test]
fn a_mission_on_a_small_environment_is_deterministic_collision_free_and_verifies_every_object() {
    // The whole pipeline (sim, sensors, SLAM, detector, viewpoints, planner, navigator) on the
    // two-room test environment, to completion: explored, covered and every object verified.
    let env = Path::new(env!("CARGO_MANIFEST_DIR")).join("envs/two_rooms.toml");
    let run = |test: &str| run_pipeline(test, "mission", env.to_str().unwrap(), 300.0);
    let (a, r) = run("mission_a");
    let (b, _) = run("mission_b");
    assert_eq!(r["strategy"], "int");
    assert_eq!(r["collisions"], 0);
    assert_eq!(r["objects"]["ground_truth_count"], 4);
    assert_eq!(r["objects"]["verified_true_positives"], 4, "{}", r["objects"]);
    assert!(r["slam"]["ate_rmse_m"].as_f64().unwrap() < 0.05);
    assert!(r["distance_m"].as_f64().unwrap() > 5.0);
    let ta = std::fs::read(a.join("trajectory.csv")).unwrap();
    let tb = std::fs::read(b.join("trajectory.csv")).unwrap();
    assert!(ta == tb, "two lockstep missions with one seed differ");
    recordings_have_every_channel_and_match(&a, &b, &r);
    // The planner's last mission state and the viewpoint generator's last sets.
    let m = &r["mission"];
    let termination = m["termination"].as_str().unwrap();
    assert_eq!(termination, "completed", "{m}");
    assert_eq!((&m["completed"], &r["completed"]), (&json!(true), &json!(true)), "{m}");
    assert_eq!(m["phase"], "done", "{m}");
    let visited = &m["viewpoints_visited"];
    let n_visited: u64 = ["exploration", "coverage", "verification"].iter().map(|k| visited[k].as_u64().unwrap()).sum();
    assert!(n_visited > 0, "{m}");
    assert!(m["viewpoints_dropped"].is_u64(), "{m}");
    let replans = &m["replans"];
    let by_trigger: u64 =
        ["target_reached", "set_changed", "target_dropped", "retry"].iter().map(|k| replans[k].as_u64().unwrap()).sum();
    assert!(by_trigger <= replans["total"].as_u64().unwrap(), "{m}");
    let c = &r["coverage_2d"];
    let covered = c["targets_covered"].as_u64().unwrap() as f64;
    let coverable = c["targets_coverable"].as_u64().unwrap() as f64;
    let share = c["share_covered"].as_f64().unwrap();
    assert!(covered > 0.0 && (share - covered / coverable).abs() < 1e-12, "{c}");
    // A complete mission covered nearly every coverable target (the bar is 0.95).
    assert!(share >= 0.95, "{c}");
    // Every object was verified, so none is left that no viewpoint can reach; a completed
    // mission has all three completion flags.
    assert_eq!(c["objects_unverifiable"], 0, "{c}");
    for flag in ["exploration_complete", "coverage_complete", "verification_complete"] {
        assert_eq!(c[flag], true, "{flag}: {c}");
    }
    let png = std::fs::read(a.join("mission.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let leftovers: Vec<_> = std::fs::read_dir(&a)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// Issue 18: real doors. Three rooms behind doors 0.70, 0.72 and 0.75 m clear, their edges off
/// the grid: with the robot description's clearance the rooms are reachable (with the former
/// 0.37 m two of them were not), and the mission drives through all three doors without a collision,
/// explores them and verifies every object in them.
#[test]
fn a_mission_passes_doors_0_70_m_clear_without_collisions() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("envs/narrow_doors.toml");
    let env = vantage_world::Environment::load(&path).unwrap();
    let truth = vantage_world::GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    let robot = vantage_robot::RobotDescription::DEFAULT;
    let reachable = vantage_launch::observable::Reach::new(&truth, &env, robot.clearance_m()).floor_m2();
    let former = vantage_launch::observable::Reach::new(&truth, &env, 0.37).floor_m2();
    // The corridor is 11.8 m x 2.1 m, the rooms 3.85 m x 4.6 m each (17.7 m²): with 0.37 m
    // only the 0.75 m door passed.
    assert!(reachable > 70.0 && reachable - former > 15.0, "reachable {reachable} m², with 0.37 m {former} m²");
    let (_, r) = run_pipeline("narrow_doors", "mission", path.to_str().unwrap(), 900.0);
    assert_eq!((&r["completed"], &r["collisions"]), (&json!(true), &json!(0)), "{}", r["mission"]);
    assert_eq!(r["objects"]["verified_true_positives"], 4, "{}", r["objects"]);
    let s = &r["slam"];
    let explored = s["explored_share_reachable"].as_f64().unwrap();
    assert!(explored >= 0.95 && s["reachable_floor_m2"].as_f64().unwrap() > 65.0, "{s}");
}

/// One message of `run.mcap`: its topic, schema name, log time, publish time and data.
type McapMessage = (String, String, u64, u64, Vec<u8>);

fn read_mcap(out: &Path) -> Vec<McapMessage> {
    let bytes = std::fs::read(out.join(vantage_recorder::FILE_NAME)).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().map(|s| (s.name.clone(), s.encoding.clone()));
            let (schema, encoding) = schema.unwrap_or_default();
            assert_eq!((encoding.as_str(), m.channel.message_encoding.as_str()), ("jsonschema", "json"));
            (m.channel.topic.clone(), schema, m.log_time, m.publish_time, m.data.to_vec())
        })
        .collect()
}

/// `run.mcap` of two lockstep missions with one seed: every channel is there with its schema
/// and messages stamped with simulated time, and both files hold the same messages. Only the
/// per-tick compute times (`/stages/NAME/compute`) are wall time, so there the two files agree
/// on the stamps and not on the values, and the files' bytes differ by those.
fn recordings_have_every_channel_and_match(a: &Path, b: &Path, report: &Value) {
    let (ma, mb) = (read_mcap(a), read_mcap(b));
    for (topic, schema) in vantage_recorder::CHANNELS {
        let n = ma.iter().filter(|m| m.0 == *topic && m.1 == *schema).count();
        assert!(n > 0, "no {schema} messages on {topic}");
    }
    // Every stage that acknowledges ticks (all but the simulator) has its compute series.
    for p in report["processes"].as_array().unwrap().iter().filter(|p| p["name"] != "sim") {
        let topic = vantage_recorder::compute_topic(p["name"].as_str().unwrap());
        let n = ma.iter().filter(|m| m.0 == topic && m.1 == vantage_recorder::COMPUTE_SCHEMA).count();
        assert!(n > 100, "{topic}: {n} messages");
    }
    for (topic, _, log_time, publish_time, data) in &ma {
        assert_eq!(log_time, publish_time, "{topic}");
        let json: Value = serde_json::from_slice(data).unwrap();
        if let Some(t) = json.get("timestamp") {
            let stamp_ns = t["sec"].as_u64().unwrap() * 1_000_000_000 + t["nsec"].as_u64().unwrap();
            assert_eq!(stamp_ns, *log_time, "{topic}: the log time is the message's stamp");
        }
    }
    assert_eq!(ma.len(), mb.len(), "as many messages in both recordings");
    for (x, y) in ma.iter().zip(&mb) {
        if x.0.starts_with("/stages/") {
            assert_eq!((&x.0, x.2), (&y.0, y.2), "compute series stamped alike");
        } else {
            assert!(x == y, "{} at {} ns differs between two runs with one seed", x.0, x.2);
        }
    }
}

#[test]
fn without_compute_times_two_lockstep_recordings_are_byte_identical() {
    let args =
        ["--env", "A", "--pipeline", "semantic", "--max-sim-time", "15", "--set", "recorder.compute_times=false"];
    let (a, _) = run_to("mcap_bytes_a", &args);
    let (b, _) = run_to("mcap_bytes_b", &args);
    let (fa, fb) = (std::fs::read(a.join("run.mcap")).unwrap(), std::fs::read(b.join("run.mcap")).unwrap());
    assert!(fa.len() > 10_000 && fa == fb, "{} and {} bytes", fa.len(), fb.len());
    assert!(!read_mcap(&a).iter().any(|m| m.0.starts_with("/stages/")));
}

/// Regression: a mission stopped before SLAM had mapped anything failed to draw `mission.png`
/// of the empty map, and the launcher then wrote no `report.json` at all. Now the report comes
/// first, with the run's true figures, and every output is written.
#[test]
fn a_mission_stopped_after_a_tenth_of_a_second_writes_its_report_and_every_output() {
    let (out, r) = run_to("tenth", &["--env", "A", "--strategy", "int", "--max-sim-time", "0.1"]);
    assert_eq!((&r["status"], &r["termination"], &r["error"]), (&json!("ok"), &json!("time_limit"), &Value::Null));
    // The recorder stops at tick 2 (0.1 s at 20 Hz); the simulator adds the shutdown tick.
    assert_eq!(r["ticks"], 3, "{r:#}");
    assert!((r["sim_time_s"].as_f64().unwrap() - 0.15).abs() < 1e-9, "{}", r["sim_time_s"]);
    assert_eq!(r["messages"]["vantage/clock"], 4);
    assert_eq!((&r["collisions"], &r["completed"]), (&json!(0), &json!(false)));
    assert!(r["distance_m"].as_f64().unwrap() < 0.05, "{}", r["distance_m"]);
    assert_eq!(r["mission"]["termination"], "running", "{}", r["mission"]);
    let files: Vec<(&str, &str)> = r["output_files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| (o["file"].as_str().unwrap(), o["status"].as_str().unwrap()))
        .collect();
    // No object map yet, so no semantic_map.json.
    let names: Vec<&str> = files.iter().map(|f| f.0).collect();
    assert_eq!(
        names,
        ["report.json", "trajectory.csv", "map.pgm", "map.yaml", "trace.json", "mission.png", "run.mcap"]
    );
    for (file, status) in files {
        assert_eq!(status, "written", "{file}");
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4);
    let png = std::fs::read(out.join("mission.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let prefix = r["run_prefix"].as_str().unwrap();
    assert!(vantage_runtime::run_files(prefix).is_empty(), "{:?}", vantage_runtime::run_files(prefix));
}

#[test]
fn a_sequential_mission_verifies_its_objects_only_in_its_verification_round() {
    // Seed 6 makes all four objects of the two-room environment low-confidence at first sight.
    let env = Path::new(env!("CARGO_MANIFEST_DIR")).join("envs/two_rooms.toml");
    let args = ["--env", env.to_str().unwrap(), "--strategy", "seq", "--seed", "6", "--max-sim-time", "300"];
    let (out, r) = run_to("mission_seq", &args);
    assert_eq!((&r["strategy"], &r["completed"], &r["collisions"]), (&json!("seq"), &json!(true), &json!(0)), "{r}");
    assert_eq!(r["objects"]["verified_true_positives"], 4, "{}", r["objects"]);
    // The planner logs each target with its phase; the verification round is phase 3.
    let log = std::fs::read_to_string(out.join("logs/planner.log")).unwrap();
    let round_s: f64 = log
        .lines()
        .find(|l| l.contains("= Verification") && l.ends_with("phase 3"))
        .and_then(|l| l.split("t = ").nth(1)?.split(' ').next()?.parse().ok())
        .expect("a verification round");
    let map: Value = serde_json::from_str(&std::fs::read_to_string(out.join("semantic_map.json")).unwrap()).unwrap();
    let low: Vec<&Value> = map["objects"].as_array().unwrap().iter().filter(|o| o["low_confidence"] == true).collect();
    assert!(!low.is_empty(), "{map}");
    for o in low {
        let verified_s = o["verified_s"].as_f64().expect("verified");
        assert!(verified_s >= round_s, "{o} verified before the round began at {round_s} s");
    }
}

fn input_hop<'a>(report: &'a Value, stage: &str, service: &str) -> &'a Value {
    let stages = report["stages"].as_array().unwrap();
    let s = stages.iter().find(|s| s["name"] == stage).unwrap_or_else(|| panic!("no stage {stage}"));
    let inputs = s["inputs"].as_array().unwrap();
    let i = inputs.iter().find(|i| i["service"] == service).unwrap_or_else(|| panic!("{stage} reads no {service}"));
    &i["hop_latency"]
}

#[test]
fn in_real_time_a_stage_wakes_when_its_input_arrives_not_at_the_next_tick() {
    // A functional bound, not a benchmark: before, a scan waited for SLAM's next tick (25-50 ms
    // at 20 Hz); woken by the scan's event, SLAM takes it within a fraction of a tick even on a
    // loaded machine.
    let (_, r) = run_to("wake", &["--env", "A", "--strategy", "int", "--clock", "realtime", "--max-sim-time", "5"]);
    let scan = input_hop(&r, "slam", "vantage/lrf/scan");
    assert!(scan["count"].as_u64().unwrap() > 0, "{scan}");
    assert!(scan["p50_us"].as_f64().unwrap() < 10_000.0, "scan hop at SLAM: {scan}");
    let pose = input_hop(&r, "navigator", "vantage/slam/pose");
    assert!(pose["p50_us"].as_f64().unwrap() < 10_000.0, "pose hop at the navigator: {pose}");
    // Stages downstream of another stage ran steps on input wake-ups; the laser did not (it
    // reads the ground truth of each clock tick).
    let stage = |name: &str| r["stages"].as_array().unwrap().iter().find(|s| s["name"] == name).unwrap().clone();
    assert!(stage("slam")["input_wakes"].as_u64().unwrap() > 0);
    let lrf = stage("lrf");
    let scans = lrf["outputs"][0]["published"].as_u64().unwrap();
    // At most one scan per due tick (10 Hz on the 20 Hz clock), input wake-ups or not.
    assert!(scans <= lrf["ticks"].as_u64().unwrap() / 2 + 1, "{scans} scans in {} ticks", lrf["ticks"]);
}

#[test]
fn import_writes_an_environment_that_check_env_and_run_accept() {
    let Some(maps) = vantage_tests::reference_data("rosmaps") else { return };
    let dir = out_dir("import");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("kth.toml");
    let map = maps.join("kth-50052753.yaml");
    let args = ["import", "rosmap", map.to_str().unwrap(), "--scale", "1.2", "--furnish", "3"];
    let out = vantage(&[&args[..], &["--out", file.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = vantage(&["check-env", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains(": ok: kth-50052753 (47.16 m x 15.36 m)"));
    // The drive pipeline on the imported file (no route: the driver stands still).
    let (_, r) = run_to("import_run", &["--env", file.to_str().unwrap(), "--max-sim-time", "2"]);
    assert_eq!(r["collisions"], 0);

    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"verts\": [[0, 0], [1, 0]").unwrap();
    let out = vantage(&["import", "houseexpo", bad.to_str().unwrap(), "--out", dir.join("bad.toml").to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.json:1:"), "{err}");
    assert!(!dir.join("bad.toml").exists());
}

/// Ctrl-C (SIGINT to `vantage run`) at three moments of a mission on A: while the processes
/// start, early in the run, and later in it. Each time the launcher exits within the interrupt's grace, leaves no
/// process and no shared-memory file of the run, and a folder whose every listed output exists
/// whole, without a temporary file, with a report that says it was interrupted and figures that
/// agree with the trajectory.
#[test]
fn an_interrupt_at_any_moment_leaves_a_complete_consistent_folder() {
    // Environment A: its mission lasts far longer than the latest interrupt (the two-room one
    // can end within 3 s on an idle machine).
    for (moment, after_start_ms) in [("starting", None), ("early", Some(300)), ("later", Some(3000))] {
        let out = out_dir(&format!("interrupt-{moment}"));
        let mut launcher = Command::new(bin_dir().join("vantage"))
            .args(["run", "--env", "A", "--strategy", "int", "--progress", "0", "--out"])
            .arg(&out)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let needle = out.to_str().unwrap().to_string();
        match after_start_ms {
            // While the processes are being started.
            None => std::thread::sleep(Duration::from_millis(150)),
            Some(ms) => {
                let deadline = Instant::now() + Duration::from_secs(60);
                while !out.join("config").join("navigator.toml").is_file()
                    || vantage_tests::pids_with(&needle).len() < 8
                {
                    assert!(Instant::now() < deadline, "{moment}: the processes never started");
                    std::thread::sleep(Duration::from_millis(20));
                }
                std::thread::sleep(Duration::from_millis(ms));
            }
        }
        assert!(Command::new("kill").args(["-INT", &launcher.id().to_string()]).status().unwrap().success());
        let sent = Instant::now();
        let status = loop {
            if let Some(s) = launcher.try_wait().unwrap() {
                break s;
            }
            assert!(sent.elapsed() < Duration::from_secs(20), "{moment}: still running 20 s after the interrupt");
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(&mut launcher.stderr.take().unwrap(), &mut err).unwrap();
        assert!(vantage_tests::pids_with(&needle).is_empty(), "{moment}: processes of the run are left");
        let report: Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("report.json"))
                .unwrap_or_else(|e| panic!("{moment}: no report: {e}\n{err}")),
        )
        .unwrap();
        // Interrupted in the run: 130 and termination "interrupted"; before it started: a failed
        // run that says so.
        let said = format!("{} {}", report["termination"], report["error"]);
        match status.code() {
            Some(130) => assert_eq!(report["termination"], "interrupted", "{moment}: {said}"),
            Some(1) => assert!(said.contains("interrupted"), "{moment}: {said}\n{err}"),
            other => panic!("{moment}: exit {other:?}\n{err}"),
        }
        if after_start_ms.is_some() {
            assert_eq!(status.code(), Some(130), "{moment}: {err}");
        }
        let prefix = report["run_prefix"].as_str().unwrap();
        assert!(vantage_runtime::run_files(prefix).is_empty(), "{moment}: {:?}", vantage_runtime::run_files(prefix));
        for entry in report["output_files"].as_array().unwrap() {
            if entry["status"] == "written" {
                let file = out.join(entry["file"].as_str().unwrap());
                assert!(std::fs::metadata(&file).is_ok_and(|m| m.len() > 0), "{moment}: {} is listed", file.display());
            }
        }
        for entry in std::fs::read_dir(&out).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.ends_with(".tmp"), "{moment}: a temporary file is left: {name}");
        }
        // The figures agree with the trajectory: a row per tick reached.
        let ticks = report["ticks"].as_u64().unwrap();
        if let Ok(csv) = std::fs::read_to_string(out.join("trajectory.csv")) {
            let rows = csv.lines().count() as u64 - 1;
            assert!(csv.ends_with('\n') && rows.abs_diff(ticks) <= 2, "{moment}: {rows} rows for {ticks} ticks");
            let sim = report["sim_time_s"].as_f64().unwrap();
            assert!((sim - ticks as f64 * 0.05).abs() < 0.11, "{moment}: {sim} s for {ticks} ticks");
        } else {
            assert_eq!(ticks, 0, "{moment}: {ticks} ticks but no trajectory");
        }
    }
}

#[test]
fn the_oracle_knows_the_map_covers_and_verifies_in_one_tour_and_never_explores() {
    // The two-room environment with the map known from the start: the launcher writes the
    // ground truth's map into the run folder, SLAM starts from it, and the planner's oracle
    // strategy tours V_c and V_v; coverage and recall are still measured by the camera.
    let env = Path::new(env!("CARGO_MANIFEST_DIR")).join("envs/two_rooms.toml");
    let args = ["--env", env.to_str().unwrap(), "--strategy", "oracle", "--seed", "1", "--max-sim-time", "600"];
    let (out, r) = run_to("mission_oracle", &args);
    assert_eq!((&r["strategy"], &r["completed"], &r["collisions"]), (&json!("oracle"), &json!(true), &json!(0)), "{r}");
    let m = &r["mission"];
    assert_eq!(m["termination"], "completed", "{m}");
    assert_eq!(m["viewpoints_visited"]["exploration"], 0, "{m}");
    assert_eq!(m["viewpoints_left_on_the_way"]["exploration"], 0, "{m}");
    assert!(m["viewpoints_visited"]["coverage"].as_u64().unwrap() > 0, "{m}");
    assert!(r["coverage_2d"]["share_covered"].as_f64().unwrap() >= 0.95, "{}", r["coverage_2d"]);
    assert_eq!(r["objects"]["verified_true_positives"], 4, "{}", r["objects"]);
    // The known map is in the run folder and SLAM was pointed at it.
    let yaml = out.join("oracle/known_map.yaml");
    assert!(yaml.is_file() && out.join("oracle/known_map.pgm").is_file());
    let slam_config = std::fs::read_to_string(out.join("config/slam.toml")).unwrap();
    assert!(slam_config.contains("prior_map") && slam_config.contains("known_map.yaml"), "{slam_config}");
    // Nothing was ever unknown: exploration was complete at the first sets, never reopened, and
    // no recorded viewpoint set holds an exploration viewpoint.
    let log = std::fs::read_to_string(out.join("logs/viewpoints.log")).unwrap();
    assert!(log.lines().next().unwrap_or_default().contains("exploration complete: 0 frontier clusters"), "{log}");
    assert!(!log.contains("V_e ") && !log.contains("exploration reopened"), "{log}");
    let sets: Vec<Value> = read_mcap(&out)
        .iter()
        .filter(|m| m.0 == "/viewpoints")
        .map(|m| serde_json::from_slice(&m.4).unwrap())
        .collect();
    assert!(!sets.is_empty());
    for set in &sets {
        let names: Vec<&str> = set["entities"].as_array().unwrap().iter().filter_map(|e| e["id"].as_str()).collect();
        assert!(!names.contains(&"viewpoints/exploration"), "{names:?}");
    }
    assert!(sets.iter().any(|s| s["entities"].as_array().unwrap().iter().any(|e| e["id"] == "viewpoints/coverage")));
    let planner = std::fs::read_to_string(out.join("logs/planner.log")).unwrap();
    assert!(!planner.contains("= Exploration"), "{planner}");
    // Without the oracle nothing of the kind is written.
    let (int_out, _) =
        run_to("mission_not_oracle", &["--env", env.to_str().unwrap(), "--strategy", "int", "--max-sim-time", "1"]);
    assert!(!int_out.join("oracle").exists());
    assert!(!std::fs::read_to_string(int_out.join("config/slam.toml")).unwrap().contains("prior_map"));
}
