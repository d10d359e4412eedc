//! The transport latency harness: one publisher process and one subscriber process per payload
//! (a laser scan, a depth frame, a 400 x 400 grid), over the same iceoryx2 services the pipeline
//! uses. The subscriber waits on an event like a stage does, and records receive time minus the
//! header's `publish_ns` for each message. Prints p50/p99/max per payload.
//!
//! `cargo run --release -p vantage-perf --bin latency -- --samples 2000`

use anyhow::Context;
use clap::Parser;
use iceoryx2::prelude::*;
use std::io::BufRead;
use std::process::{Command, Stdio};
use std::time::Duration;
use vantage_msg::services::{DEPTH, GRID, SCAN};
use vantage_msg::{Message, PlacementDefault, Topic, ZeroCopySend};
use vantage_runtime::raw::{Svc, loan_default, node, open_service};
use vantage_runtime::{Histogram, cleanup_run, monotonic_ns};

#[derive(Debug, Parser)]
struct Args {
    /// Messages per payload.
    #[arg(long, default_value_t = 2000)]
    samples: u64,
    /// Pause between messages, microseconds.
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// Internal: run as the subscriber of this payload with this prefix.
    #[arg(long, hide = true)]
    subscribe: Option<String>,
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

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let (Some(which), Some(prefix)) = (&args.subscribe, &args.prefix) {
        return match which.as_str() {
            "scan (720 beams)" => subscribe(prefix, &SCAN, args.samples),
            "depth frame (160x120)" => subscribe(prefix, &DEPTH, args.samples),
            "grid (400x400 in 1200x1200)" => subscribe(prefix, &GRID, args.samples),
            other => anyhow::bail!("unknown payload {other}"),
        };
    }
    let prefix = format!("vperf{}_", std::process::id());
    println!("{:<28} {:>9} {:>10} {:>10} {:>10} {:>10}", "payload", "bytes", "messages", "p50_us", "p99_us", "max_us");
    let result = publish(&args, &prefix, "scan (720 beams)", &SCAN)
        .and_then(|_| publish(&args, &prefix, "depth frame (160x120)", &DEPTH))
        .and_then(|_| publish(&args, &prefix, "grid (400x400 in 1200x1200)", &GRID));
    cleanup_run(&prefix);
    result
}
