//! The transport latency harness: one publisher process and one subscriber process per payload
//! (a laser scan, a depth frame, a 400 x 400 grid), over the same iceoryx2 services the pipeline
//! uses. The subscriber waits on an event like a stage does, and records receive time minus the
//! header's `publish_ns` for each message. Prints p50/p99/max per payload.
//!
//! `--wake` measures, payload by payload in one invocation, the wake-up hop two ways on the same
//! messages: raw iceoryx2 (send, notify the topic's wake-up event, the subscriber wakes in a wait
//! set and receives) and the pipeline's own (an `Output` of a real-time clock owner to a follower
//! `Stage` whose `run_loop` wakes on its `Input`'s event; the figure is the stage report's hop).
//!
//! `cargo run --release -p vantage-perf --bin latency -- --samples 2000 [--wake]`

use anyhow::Context;
use clap::Parser;
use iceoryx2::prelude::*;
use std::io::BufRead;
use std::process::{Command, Stdio};
use std::time::Duration;
use vantage_msg::services::{CONTROL, DEPTH, GRID, SCAN};
use vantage_msg::{
    Control, LatencySummary, Message, PlacementDefault, Topic, ZeroCopySend, clock_mode, control_command,
};
use vantage_runtime::raw::{Svc, loan_default, node, open_service};
use vantage_runtime::{Histogram, Stage, StageArgs, cleanup_run, monotonic_ns};

#[derive(Debug, Parser)]
struct Args {
    /// Messages per payload.
    #[arg(long, default_value_t = 2000)]
    samples: u64,
    /// Pause between messages, microseconds.
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// Measure the raw iceoryx2 wake-up and the pipeline's hop (Stage, Output, Input) back to back.
    #[arg(long)]
    wake: bool,
    /// Internal: run as the subscriber of this payload with this prefix.
    #[arg(long, hide = true)]
    subscribe: Option<String>,
    /// Internal: the subscriber's kind in `--wake` mode (`raw` or `stage`).
    #[arg(long, hide = true)]
    wake_sub: Option<String>,
    #[arg(long, hide = true)]
    prefix: Option<String>,
}

const WAKE: &str = "vantage/perf/wake";

fn event(node: &Node<Svc>) -> anyhow::Result<iceoryx2::service::port_factory::event::PortFactory<Svc>> {
    let name: ServiceName = WAKE.try_into().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    node.service_builder(&name).event().open_or_create().map_err(|e| anyhow::anyhow!("{e:?}"))
}

fn subscribe<T: std::fmt::Debug + ZeroCopySend + Message + 'static>(
    prefix: &str,
    topic: &Topic<T>,
    n: u64,
) -> anyhow::Result<()> {
    let node = node(prefix, "latency-sub")?;
    let sub = open_service(&node, topic)?.subscriber_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let listener = event(&node)?.listener_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    println!("ready");
    let mut hist = Histogram::new();
    let mut got = 0;
    while got < n {
        listener.timed_wait(|_| {}, Duration::from_secs(5)).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        while let Some(sample) = sub.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
            let now = monotonic_ns();
            hist.record_ns(now.saturating_sub(sample.payload().header().publish_ns));
            got += 1;
        }
    }
    let s = hist.summary();
    println!("{} {} {} {}", s.count, s.p50_ns, s.p99_ns, s.max_ns);
    Ok(())
}

fn publish<T: std::fmt::Debug + ZeroCopySend + PlacementDefault + Message + 'static>(
    args: &Args,
    prefix: &str,
    label: &str,
    topic: &Topic<T>,
) -> anyhow::Result<()> {
    let node = node(prefix, "latency-pub")?;
    let publisher = open_service(&node, topic)?.publisher_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let notifier = event(&node)?.notifier_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let exe = std::env::current_exe()?;
    let mut child = Command::new(exe)
        .args(["--subscribe", label, "--prefix", prefix, "--samples", &args.samples.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .context("cannot start the subscriber")?;
    let mut lines = std::io::BufReader::new(child.stdout.take().context("no stdout")?).lines();
    anyhow::ensure!(lines.next().transpose()?.as_deref() == Some("ready"), "the subscriber did not start");
    std::thread::sleep(Duration::from_millis(100));
    for i in 0..args.samples {
        let mut sample = loan_default(&publisher).map_err(|e| anyhow::anyhow!(e))?;
        let h = sample.payload_mut().header_mut();
        h.sequence = i;
        h.publish_ns = monotonic_ns();
        sample.send().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        notifier.notify().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        std::thread::sleep(Duration::from_micros(args.period_us));
    }
    let result = lines.next().transpose()?.context("the subscriber printed no result")?;
    child.wait()?;
    let v: Vec<u64> = result.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    anyhow::ensure!(v.len() == 4, "bad subscriber output {result:?}");
    println!(
        "{label:<28} {:>9} {:>10} {:>10.1} {:>10.1} {:>10.1}",
        std::mem::size_of::<T>(),
        v[0],
        v[1] as f64 * 1e-3,
        v[2] as f64 * 1e-3,
        v[3] as f64 * 1e-3
    );
    Ok(())
}

fn err(e: impl std::fmt::Debug) -> anyhow::Error {
    anyhow::anyhow!("{e:?}")
}

/// The wake-up event of a topic, with the topic's limits.
fn wake_event<T: ?Sized>(
    node: &Node<Svc>,
    topic: &Topic<T>,
) -> anyhow::Result<iceoryx2::service::port_factory::event::PortFactory<Svc>> {
    let name: ServiceName = topic.wake.try_into().map_err(err)?;
    node.service_builder(&name)
        .event()
        .max_listeners(topic.wake_max_listeners())
        .max_notifiers(topic.wake_max_notifiers())
        .max_nodes(vantage_msg::MAX_STAGES as usize)
        .open_or_create()
        .map_err(err)
}

fn print_summary(s: &LatencySummary) {
    println!("{} {} {} {}", s.count, s.p50_ns, s.p99_ns, s.max_ns);
}

/// The raw subscriber: a wait set over the topic's wake-up event, then receive.
fn wake_subscribe_raw<T: std::fmt::Debug + ZeroCopySend + Message + 'static>(
    prefix: &str,
    topic: &Topic<T>,
    n: u64,
) -> anyhow::Result<()> {
    let node = node(prefix, "latency-raw-sub")?;
    let sub = open_service(&node, topic)?.subscriber_builder().create().map_err(err)?;
    let listener = wake_event(&node, topic)?.listener_builder().create().map_err(err)?;
    let waitset = WaitSetBuilder::new().create::<Svc>().map_err(err)?;
    let _guard = waitset.attach_notification(&listener).map_err(err)?;
    println!("ready");
    let mut hist = Histogram::new();
    let mut got = 0;
    while got < n {
        let on_event = |_| {
            let _ = listener.try_wait(|_| {});
            CallbackProgression::Continue
        };
        waitset.wait_and_process_once_with_timeout(on_event, Duration::from_secs(5)).map_err(err)?;
        while let Some(sample) = sub.receive().map_err(err)? {
            hist.record_ns(monotonic_ns().saturating_sub(sample.payload().header().publish_ns));
            got += 1;
        }
    }
    print_summary(&hist.summary());
    Ok(())
}

/// The pipeline's subscriber: a follower stage whose loop wakes on its input's event.
fn wake_subscribe_stage<T: std::fmt::Debug + ZeroCopySend + Message + 'static>(
    prefix: &str,
    topic: &'static Topic<T>,
) -> anyhow::Result<()> {
    let mut stage = Stage::new(&stage_args(prefix, 1, "latency-stage-sub"))?;
    let mut input = stage.input(topic)?;
    stage.ready()?;
    println!("ready");
    stage.run_loop(|stage, tick| {
        input.take(tick)?;
        if tick.shutdown {
            let report = stage.report();
            let hop = report.inputs.iter().find(|i| i.service == topic.name).map(|i| i.hop_latency);
            print_summary(&hop.unwrap_or_default());
        }
        Ok(())
    })
}

fn stage_args(prefix: &str, stage_id: u32, name: &str) -> StageArgs {
    StageArgs {
        run_prefix: prefix.to_string(),
        stage_id,
        stage_name: name.to_string(),
        seed: 1,
        env: "A".into(),
        config: None,
        robot: None,
        out_dir: None,
        start_timeout_s: 10.0,
    }
}

/// Starts the subscriber of `label` of this kind and waits until it is ready.
fn start_subscriber(
    args: &Args,
    prefix: &str,
    label: &str,
    kind: &str,
) -> anyhow::Result<(std::process::Child, std::io::Lines<std::io::BufReader<std::process::ChildStdout>>)> {
    let mut child = Command::new(std::env::current_exe()?)
        .args(["--subscribe", label, "--prefix", prefix, "--samples", &args.samples.to_string(), "--wake-sub", kind])
        .stdout(Stdio::piped())
        .spawn()
        .context("cannot start the subscriber")?;
    let mut lines = std::io::BufReader::new(child.stdout.take().context("no stdout")?).lines();
    anyhow::ensure!(lines.next().transpose()?.as_deref() == Some("ready"), "the subscriber did not start");
    std::thread::sleep(Duration::from_millis(100));
    Ok((child, lines))
}

fn finish_subscriber(
    mut child: std::process::Child,
    mut lines: std::io::Lines<std::io::BufReader<std::process::ChildStdout>>,
) -> anyhow::Result<Vec<u64>> {
    let result = lines.next().transpose()?.context("the subscriber printed no result")?;
    child.wait()?;
    let v: Vec<u64> = result.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    anyhow::ensure!(v.len() == 4, "bad subscriber output {result:?}");
    Ok(v)
}

fn print_row(label: &str, how: &str, bytes: usize, v: &[u64]) {
    println!(
        "{label:<28} {how:<9} {bytes:>9} {:>9} {:>9.1} {:>9.1} {:>9.1}",
        v[0],
        v[1] as f64 * 1e-3,
        v[2] as f64 * 1e-3,
        v[3] as f64 * 1e-3
    );
}

/// One payload in `--wake` mode: the raw wake-up, then the pipeline's hop, on the same messages.
fn wake_pair<T: std::fmt::Debug + ZeroCopySend + PlacementDefault + Message + 'static>(
    args: &Args,
    prefix: &str,
    label: &str,
    topic: &'static Topic<T>,
) -> anyhow::Result<(Vec<u64>, Vec<u64>)> {
    let bytes = std::mem::size_of::<T>();
    // Raw: loan, stamp, send, notify the topic's event.
    let raw_prefix = format!("{prefix}r_");
    let raw = {
        let node = node(&raw_prefix, "latency-raw-pub")?;
        let publisher = open_service(&node, topic)?.publisher_builder().create().map_err(err)?;
        let notifier = wake_event(&node, topic)?.notifier_builder().create().map_err(err)?;
        let (child, lines) = start_subscriber(args, &raw_prefix, label, "raw")?;
        for i in 0..args.samples {
            let mut sample = loan_default(&publisher).map_err(|e| anyhow::anyhow!(e))?;
            let h = sample.payload_mut().header_mut();
            h.sequence = i;
            h.publish_ns = monotonic_ns();
            sample.send().map_err(err)?;
            notifier.notify().map_err(err)?;
            std::thread::sleep(Duration::from_micros(args.period_us));
        }
        finish_subscriber(child, lines)?
    };
    cleanup_run(&raw_prefix);
    print_row(label, "raw", bytes, &raw);
    // The pipeline: a real-time clock owner's Output to a follower Stage's Input.
    let stage_prefix = format!("{prefix}s_");
    let piped = {
        let mut owner = Stage::new_clock_owner(&stage_args(&stage_prefix, 0, "latency-stage-pub"))?;
        let mut out = owner.output(topic)?;
        let control_node = node(&stage_prefix, "latency-control")?;
        let control = open_service(&control_node, &CONTROL)?.publisher_builder().create().map_err(err)?;
        let (child, lines) = start_subscriber(args, &stage_prefix, label, "stage")?;
        control
            .send_copy(Control {
                command: control_command::START,
                mode: clock_mode::REALTIME,
                real_time_factor: 1.0,
                participants_mask: 1 << 1,
                ..Control::default()
            })
            .map_err(err)?;
        owner.wait_for_start()?;
        let period_ns = 50_000_000;
        let tick = owner.begin_tick(0, period_ns, false);
        owner.publish_tick(&tick)?;
        std::thread::sleep(Duration::from_millis(100));
        for i in 0..args.samples {
            out.publish(&tick, monotonic_ns(), |m| m.header_mut().sequence = i)?;
            std::thread::sleep(Duration::from_micros(args.period_us));
        }
        std::thread::sleep(Duration::from_millis(20));
        let last = owner.begin_tick(1, period_ns, true);
        owner.publish_tick(&last)?;
        finish_subscriber(child, lines)?
    };
    cleanup_run(&stage_prefix);
    print_row(label, "pipeline", bytes, &piped);
    Ok((raw, piped))
}

fn run_wake(args: &Args, prefix: &str) -> anyhow::Result<()> {
    println!(
        "{:<28} {:<9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "payload", "hop", "bytes", "messages", "p50_us", "p99_us", "max_us"
    );
    let pairs = [
        wake_pair(args, prefix, "scan (720 beams)", &SCAN)?,
        wake_pair(args, prefix, "depth frame (160x120)", &DEPTH)?,
        wake_pair(args, prefix, "grid (400x400 in 1200x1200)", &GRID)?,
    ];
    for ((raw, piped), label) in pairs.iter().zip(["scan", "depth frame", "grid"]) {
        println!(
            "{label}: pipeline / raw p50 {:.2}x, p99 {:.2}x",
            piped[1] as f64 / raw[1].max(1) as f64,
            piped[2] as f64 / raw[2].max(1) as f64
        );
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let (Some(which), Some(prefix), Some(kind)) = (&args.subscribe, &args.prefix, &args.wake_sub) {
        return match (which.as_str(), kind.as_str()) {
            ("scan (720 beams)", "raw") => wake_subscribe_raw(prefix, &SCAN, args.samples),
            ("depth frame (160x120)", "raw") => wake_subscribe_raw(prefix, &DEPTH, args.samples),
            ("grid (400x400 in 1200x1200)", "raw") => wake_subscribe_raw(prefix, &GRID, args.samples),
            ("scan (720 beams)", "stage") => wake_subscribe_stage(prefix, &SCAN),
            ("depth frame (160x120)", "stage") => wake_subscribe_stage(prefix, &DEPTH),
            ("grid (400x400 in 1200x1200)", "stage") => wake_subscribe_stage(prefix, &GRID),
            other => anyhow::bail!("unknown subscriber {other:?}"),
        };
    }
    if let (Some(which), Some(prefix)) = (&args.subscribe, &args.prefix) {
        return match which.as_str() {
            "scan (720 beams)" => subscribe(prefix, &SCAN, args.samples),
            "depth frame (160x120)" => subscribe(prefix, &DEPTH, args.samples),
            "grid (400x400 in 1200x1200)" => subscribe(prefix, &GRID, args.samples),
            other => anyhow::bail!("unknown payload {other}"),
        };
    }
    let prefix = format!("vperf{}_", std::process::id());
    if args.wake {
        let result = run_wake(&args, &prefix);
        cleanup_run(&prefix);
        return result;
    }
    println!("{:<28} {:>9} {:>10} {:>10} {:>10} {:>10}", "payload", "bytes", "messages", "p50_us", "p99_us", "max_us");
    let result = publish(&args, &prefix, "scan (720 beams)", &SCAN)
        .and_then(|_| publish(&args, &prefix, "depth frame (160x120)", &DEPTH))
        .and_then(|_| publish(&args, &prefix, "grid (400x400 in 1200x1200)", &GRID));
    cleanup_run(&prefix);
    result
}
