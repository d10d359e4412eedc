//! `vantage profile RUN_DIR`: where a run's time went, from its `report.json`.
//!
//! Per stage: tick compute p50/p99/max, CPU time and peak memory of its process, the share of the
//! run's wall time the clock waited for it (lockstep), deadline misses (real time); then compute
//! per output and hop latency per input; then the two chains from a sensor reading to what
//! depends on it, as each link's end-to-end latency at its subscriber (measured from the
//! simulator's publication of the pose the reading was taken at, which every stage passes on in
//! `header.source_ns`).
//!
//! It reads the report as plain JSON, so that it also reads reports of runs made by older builds
//! (a figure they lack is shown as `-`).

use serde_json::Value;
use std::fmt::Write as _;

/// One link of a chain: a service at one subscriber.
struct Link {
    service: &'static str,
    at: &'static str,
    what: &'static str,
}

/// The laser chain to the velocity command and the camera chain to the verification viewpoints.
const CHAINS: &[(&str, &[Link])] = &[
    (
        "laser scan -> SLAM pose -> grid -> viewpoint sets -> tour -> cmd_vel",
        &[
            Link { service: "vantage/lrf/scan", at: "slam", what: "scan at SLAM" },
            Link { service: "vantage/slam/pose", at: "navigator", what: "pose at the navigator" },
            Link { service: "vantage/slam/grid", at: "viewpoints", what: "grid at the viewpoint generator" },
            Link { service: "vantage/viewpoints/sets", at: "planner", what: "viewpoint sets at the planner" },
            Link { service: "vantage/planner/tour", at: "navigator", what: "tour at the navigator" },
            Link {
                service: "vantage/cmd_vel",
                at: "sim",
                what: "cmd_vel at the simulator (from the pose, or the odometry after it)",
            },
        ],
    ),
    (
        "camera frame -> objects -> verification viewpoints",
        &[
            Link { service: "vantage/rgbd/frame", at: "detector", what: "frame at the detector" },
            Link { service: "vantage/detector/objects", at: "viewpoints", what: "objects at the viewpoint generator" },
        ],
    ),
];

fn ms(v: &Value) -> String {
    v.as_f64().map_or_else(|| "-".to_string(), |us| format!("{:.2}", us / 1e3))
}

fn stage<'a>(report: &'a Value, name: &str) -> Option<&'a Value> {
    report["stages"].as_array()?.iter().find(|s| s["name"] == name)
}

fn process<'a>(report: &'a Value, name: &str) -> Option<&'a Value> {
    report["processes"].as_array()?.iter().find(|p| p["name"] == name)
}

fn input<'a>(report: &'a Value, at: &str, service: &str) -> Option<&'a Value> {
    stage(report, at)?["inputs"].as_array()?.iter().find(|i| i["service"] == service)
}

fn share(v: &Value) -> String {
    v.as_f64().map_or_else(|| "-".to_string(), |s| format!("{:.1}%", 100.0 * s))
}

/// The heading line: what ran and how fast.
fn heading(report: &Value) -> String {
    format!(
        "{} {} seed {} ({}): {:.1} s simulated in {:.1} s wall ({:.1}x), {}",
        report["environment_name"].as_str().unwrap_or("?"),
        report["strategy"].as_str().or(report["pipeline"].as_str()).unwrap_or("?"),
        report["seed"],
        report["clock"].as_str().unwrap_or("?"),
        report["sim_time_s"].as_f64().unwrap_or(0.0),
        report["wall_time_s"].as_f64().unwrap_or(0.0),
        report["speedup"].as_f64().unwrap_or(0.0),
        report["termination"].as_str().unwrap_or("?"),
    )
}

/// The whole profile as text.
pub fn profile_text(report: &Value) -> String {
    let mut out = heading(report) + "\n\n";
    out.push_str("stage         ticks   tick p50    p99     max ms   CPU s  peak MiB  clock  misses\n");
    for s in report["stages"].as_array().into_iter().flatten() {
        let name = s["name"].as_str().unwrap_or("?");
        let p = process(report, name);
        let number = |key: &str, decimals: usize| {
            p.and_then(|p| p[key].as_f64()).map_or_else(|| "-".to_string(), |v| format!("{v:.decimals$}"))
        };
        let t = &s["tick_compute"];
        let _ = writeln!(
            out,
            "{name:<12} {:>6} {:>10} {:>6} {:>10} {:>7} {:>9} {:>6} {:>7}",
            s["ticks"],
            ms(&t["p50_us"]),
            ms(&t["p99_us"]),
            ms(&t["max_us"]),
            number("cpu_time_s", 1),
            number("peak_rss_mib", 0),
            share(&s["clock_share"]),
            s["deadline_misses"].as_u64().map_or("-".to_string(), |n| n.to_string()),
        );
    }
    out.push_str("\ncompute per output, ms p50 / p99 / max\n");
    for s in report["stages"].as_array().into_iter().flatten() {
        for o in s["outputs"].as_array().into_iter().flatten().filter(|o| o["published"].as_u64() > Some(0)) {
            let c = &o["compute_time"];
            let service = o["service"].as_str().unwrap_or("?");
            let _ = writeln!(
                out,
                "  {:<12} {service:<28} {:>8} / {:>8} / {:>8}",
                s["name"].as_str().unwrap_or("?"),
                ms(&c["p50_us"]),
                ms(&c["p99_us"]),
                ms(&c["max_us"])
            );
        }
    }
    out.push_str("\nhop latency per input (publish to take), ms p50 / p99 / max\n");
    for s in report["stages"].as_array().into_iter().flatten() {
        for i in s["inputs"].as_array().into_iter().flatten().filter(|i| i["received"].as_u64() > Some(0)) {
            let h = &i["hop_latency"];
            let service = i["service"].as_str().unwrap_or("?");
            let _ = writeln!(
                out,
                "  {:<12} {service:<28} {:>8} / {:>8} / {:>8}",
                s["name"].as_str().unwrap_or("?"),
                ms(&h["p50_us"]),
                ms(&h["p99_us"]),
                ms(&h["max_us"])
            );
        }
    }
    for (title, links) in CHAINS {
        let _ = writeln!(out, "\n{title}: end to end from the sensor reading, ms p50 / p99");
        for link in *links {
            let figure = input(report, link.at, link.service).map(|i| &i["end_to_end_latency"]);
            let (p50, p99) = figure.map_or(("-".into(), "-".into()), |e| (ms(&e["p50_us"]), ms(&e["p99_us"])));
            let _ = writeln!(out, "  {:<50} {p50:>8} / {p99:>8}", link.what);
        }
    }
    out
}

/// Five lines for the end of `vantage run`: the slowest stages by tick compute p99, the one that
/// held the clock longest, the busiest process, and the laser chain's last link.
pub fn summary_lines(report: &Value) -> Vec<String> {
    let stages: Vec<&Value> = report["stages"].as_array().map(|a| a.iter().collect()).unwrap_or_default();
    let name = |s: &Value| s["name"].as_str().unwrap_or("?").to_string();
    let by = |key: &dyn Fn(&Value) -> f64| stages.iter().copied().max_by(|a, b| key(a).total_cmp(&key(b)));
    let mut lines = vec![heading(report)];
    if let Some(s) = by(&|s| s["tick_compute"]["p99_us"].as_f64().unwrap_or(0.0)) {
        let t = &s["tick_compute"];
        lines.push(format!("slowest tick: {} (p50 {} ms, p99 {} ms)", name(s), ms(&t["p50_us"]), ms(&t["p99_us"])));
    }
    match by(&|s| s["clock_share"].as_f64().unwrap_or(-1.0)).filter(|s| s["clock_share"].is_number()) {
        Some(s) => {
            lines.push(format!("held the clock longest: {} ({} of the wall time)", name(s), share(&s["clock_share"])))
        }
        None => lines.push("held the clock longest: - (real time: nobody holds the clock)".into()),
    }
    let busiest = report["processes"].as_array().and_then(|ps| {
        ps.iter()
            .max_by(|a, b| a["cpu_time_s"].as_f64().unwrap_or(0.0).total_cmp(&b["cpu_time_s"].as_f64().unwrap_or(0.0)))
    });
    if let Some(p) = busiest {
        lines.push(format!(
            "most CPU: {} ({:.1} s, peak {:.0} MiB)",
            p["name"].as_str().unwrap_or("?"),
            p["cpu_time_s"].as_f64().unwrap_or(0.0),
            p["peak_rss_mib"].as_f64().unwrap_or(0.0)
        ));
    }
    let (_, links) = CHAINS[0];
    let last = links.iter().rev().find_map(|l| input(report, l.at, l.service).map(|i| (l, &i["end_to_end_latency"])));
    match last {
        Some((link, e)) => {
            lines.push(format!("laser chain: {} {} ms p50, {} ms p99", link.what, ms(&e["p50_us"]), ms(&e["p99_us"])))
        }
        None => lines.push("laser chain: - (no stage of it ran)".into()),
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn report() -> Value {
        let latency = |p50: f64| json!({"p50_us": p50, "p99_us": p50 * 2.0, "max_us": p50 * 3.0, "count": 10});
        json!({
            "environment_name": "A", "strategy": "int", "seed": 1, "clock": "lockstep",
            "sim_time_s": 100.0, "wall_time_s": 5.0, "speedup": 20.0, "termination": "mission_done",
            "processes": [
                {"name": "slam", "cpu_time_s": 3.5, "peak_rss_mib": 80.0},
                {"name": "navigator", "cpu_time_s": 0.5, "peak_rss_mib": 20.0},
            ],
            "stages": [
                {"name": "slam", "ticks": 2000, "tick_compute": latency(400.0), "clock_share": 0.4,
                 "deadline_misses": 0, "inputs": [{"service": "vantage/lrf/scan", "received": 1000,
                 "hop_latency": latency(30.0), "end_to_end_latency": latency(900.0)}],
                 "outputs": [{"service": "vantage/slam/pose", "published": 1000, "compute_time": latency(300.0)}]},
                {"name": "navigator", "ticks": 2000, "tick_compute": latency(100.0), "clock_share": 0.1,
                 "deadline_misses": 0, "inputs": [{"service": "vantage/slam/pose", "received": 1000,
                 "hop_latency": latency(40.0), "end_to_end_latency": latency(51000.0)}], "outputs": []},
            ],
        })
    }

    #[test]
    fn the_profile_lists_every_stage_its_ports_and_both_chains() {
        let text = profile_text(&report());
        assert!(text.starts_with("A int seed 1 (lockstep): 100.0 s simulated in 5.0 s wall (20.0x)"), "{text}");
        let slam = text.lines().find(|l| l.starts_with("slam ")).expect("a slam row");
        for figure in ["2000", "0.40", "0.80", "1.20", "3.5", "80", "40.0%"] {
            assert!(slam.contains(figure), "{figure} in {slam}");
        }
        assert!(text.contains("vantage/slam/pose") && text.contains("0.30 /"), "{text}");
        let pose_link = text.lines().find(|l| l.contains("pose at the navigator")).expect("the link");
        assert!(pose_link.contains("51.00") && pose_link.contains("102.00"), "{pose_link}");
        assert!(text.contains("frame at the detector") && text.contains("        - /        -"), "{text}");
    }

    #[test]
    fn the_summary_is_five_lines_naming_the_slowest_the_holder_and_the_busiest() {
        let lines = summary_lines(&report());
        assert_eq!(lines.len(), 5, "{lines:?}");
        assert!(lines[1].contains("slam") && lines[2].contains("slam (40.0%") && lines[3].contains("slam (3.5 s"));
        assert!(lines[4].contains("pose at the navigator 51.00 ms p50"), "{}", lines[4]);
    }
}
