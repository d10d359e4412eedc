//! Where each tick's wall time went: the launcher's recorder collects, from the clock ticks, the
//! stages' acknowledgements and the headers of the messages it reads, every tick's compute per
//! process and every message from its publisher to the ticks of its subscribers. Written as
//! `trace.json` (the Chrome / Perfetto trace-event format) for the last `window` of simulated
//! time, and summed over the whole run as each stage's share of the wall time it held the clock.
//!
//! In lockstep a tick's slice of a stage ends at its `TICK_DONE` (the acknowledgement's
//! `publish_ns`) and lasts its `compute_ns`; the simulator's slice runs from the start of its tick
//! to the clock's publication. A message stamped tick `n` reaches its subscribers' slices of tick
//! `n + 1`, or of tick `n` when the simulator sent it (the holding-back rule). In real time nobody
//! acknowledges, so only the simulator's and the launcher's own slices are known.

use serde_json::{Value, json};
use std::collections::{BTreeMap, VecDeque};
use vantage_msg::{Header, SIM_STAGE_ID};

/// One tick's compute of one process, monotonic nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slice {
    pub stage_id: u32,
    pub tick: u64,
    pub start_ns: u64,
    pub end_ns: u64,
}

/// One message from its publication to one subscriber's tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Flow {
    pub service: &'static str,
    pub from_stage: u32,
    pub publish_ns: u64,
    pub to_stage: u32,
    pub to_tick: u64,
}

/// The times of one tick, until every participant acknowledged it.
#[derive(Debug, Clone, Default)]
struct OpenTick {
    publish_ns: u64,
    /// The latest acknowledgement so far and whose it was.
    last_ack: Option<(u64, u32)>,
}

#[derive(Debug, Clone)]
pub struct Timeline {
    window_ns: u64,
    /// Simulated time of each entry, for the window.
    slices: VecDeque<(u64, Slice)>,
    flows: VecDeque<(u64, Flow)>,
    /// The subscribers (stage ids) of each service.
    consumers: BTreeMap<&'static str, Vec<u32>>,
    open: BTreeMap<u64, OpenTick>,
    /// Wall time the clock waited for each stage, nanoseconds, by stage id.
    held_ns: BTreeMap<u32, u64>,
    /// Per stage id and simulated minute: the summed compute of its acknowledgements and their
    /// count, over the whole run.
    per_minute: BTreeMap<u32, Vec<(u64, u32)>>,
    /// The newest tick published, and its last acknowledgement (the simulator's own time starts
    /// there).
    last_closed_ack_ns: Option<u64>,
    /// The simulated time of the newest clock tick.
    now_ns: u64,
}

impl Timeline {
    /// A timeline keeping the last `window_s` of simulated time, for a pipeline whose services
    /// have these subscribers.
    pub fn new(window_s: f64, consumers: BTreeMap<&'static str, Vec<u32>>) -> Timeline {
        Timeline {
            window_ns: (window_s.max(0.0) * 1e9) as u64,
            slices: VecDeque::new(),
            flows: VecDeque::new(),
            consumers,
            open: BTreeMap::new(),
            held_ns: BTreeMap::new(),
            per_minute: BTreeMap::new(),
            last_closed_ack_ns: None,
            now_ns: 0,
        }
    }

    /// A clock tick: the simulator's slice, and the close of the ticks before it (all of their
    /// acknowledgements have come, since the simulator waited for them).
    pub fn clock(&mut self, tick: u64, sim_time_ns: u64, start_ns: u64, publish_ns: u64) {
        let earlier: Vec<u64> = self.open.range(..tick).map(|(t, _)| *t).collect();
        for t in earlier {
            if let Some(OpenTick { publish_ns: p, last_ack: Some((at, stage)) }) = self.open.remove(&t) {
                *self.held_ns.entry(stage).or_default() += at.saturating_sub(p);
                self.last_closed_ack_ns = Some(at);
            }
        }
        if let Some(ack) = self.last_closed_ack_ns {
            *self.held_ns.entry(SIM_STAGE_ID).or_default() += publish_ns.saturating_sub(ack);
        }
        self.now_ns = self.now_ns.max(sim_time_ns);
        self.open.insert(tick, OpenTick { publish_ns, last_ack: None });
        self.push_slice(sim_time_ns, Slice { stage_id: SIM_STAGE_ID, tick, start_ns, end_ns: publish_ns });
        self.trim(sim_time_ns);
    }

    /// A stage's `TICK_DONE`.
    pub fn ack(&mut self, stage_id: u32, tick: u64, sim_time_ns: u64, publish_ns: u64, compute_ns: u64) {
        if let Some(open) = self.open.get_mut(&tick)
            && open.last_ack.is_none_or(|(at, _)| publish_ns >= at)
        {
            open.last_ack = Some((publish_ns, stage_id));
        }
        let minute = (sim_time_ns / 60_000_000_000) as usize;
        let minutes = self.per_minute.entry(stage_id).or_default();
        if minutes.len() <= minute {
            minutes.resize(minute + 1, (0, 0));
        }
        minutes[minute].0 += compute_ns;
        minutes[minute].1 += 1;
        let slice = Slice { stage_id, tick, start_ns: publish_ns.saturating_sub(compute_ns), end_ns: publish_ns };
        self.push_slice(sim_time_ns, slice);
    }

    /// A message the recorder read: a flow to each of its service's subscribers.
    pub fn message(&mut self, service: &'static str, header: &Header) {
        let to_tick = if header.stage_id == SIM_STAGE_ID { header.tick } else { header.tick + 1 };
        for &to_stage in self.consumers.get(service).map(Vec::as_slice).unwrap_or_default() {
            let flow = Flow { service, from_stage: header.stage_id, publish_ns: header.publish_ns, to_stage, to_tick };
            self.flows.push_back((header.stamp_ns, flow));
        }
    }

    fn push_slice(&mut self, sim_time_ns: u64, slice: Slice) {
        self.slices.push_back((sim_time_ns, slice));
    }

    fn trim(&mut self, now_ns: u64) {
        let oldest = now_ns.saturating_sub(self.window_ns);
        while self.slices.front().is_some_and(|(t, _)| *t < oldest) {
            self.slices.pop_front();
        }
        while self.flows.front().is_some_and(|(t, _)| *t < oldest) {
            self.flows.pop_front();
        }
    }

    /// Wall time the clock waited for each stage (by id), nanoseconds, over the whole run.
    pub fn held_ns(&self) -> &BTreeMap<u32, u64> {
        &self.held_ns
    }

    /// Each stage's (by id) mean tick compute per complete simulated minute, milliseconds (0
    /// for a minute without an acknowledgement). The minute the run ended in is left out: its
    /// few ticks begin with a checkpoint (every minute does), whose cost a full minute spreads
    /// over all of its ticks, so its mean would look like a drift.
    pub fn compute_per_minute_ms(&self) -> BTreeMap<u32, Vec<f64>> {
        let complete = (self.now_ns / 60_000_000_000) as usize;
        let mean = |(sum, n): &(u64, u32)| if *n == 0 { 0.0 } else { *sum as f64 / f64::from(*n) * 1e-6 };
        let series = |m: &Vec<(u64, u32)>| m.iter().take(complete).map(mean).collect();
        self.per_minute.iter().map(|(id, m)| (*id, series(m))).collect()
    }

    /// The window as trace events: a process per stage (named by `names`), a slice per tick, a
    /// flow per message whose publishing and receiving slices are both in the window. Times are
    /// microseconds from the window's first slice.
    pub fn trace_events(&self, names: &BTreeMap<u32, String>) -> Value {
        let origin = self.slices.iter().map(|(_, s)| s.start_ns).min().unwrap_or(0);
        let us = |ns: u64| ns.saturating_sub(origin) as f64 / 1e3;
        let mut events: Vec<Value> = names
            .iter()
            .map(|(id, name)| json!({"name": "process_name", "ph": "M", "pid": id, "tid": 0, "args": {"name": name}}))
            .collect();
        let mut by_key: BTreeMap<(u32, u64), Slice> = BTreeMap::new();
        for (_, s) in &self.slices {
            by_key.insert((s.stage_id, s.tick), *s);
            events.push(json!({
                "name": format!("tick {}", s.tick), "cat": "tick", "ph": "X", "pid": s.stage_id, "tid": 0,
                "ts": us(s.start_ns), "dur": (s.end_ns.saturating_sub(s.start_ns)) as f64 / 1e3,
                "args": {"tick": s.tick},
            }));
        }
        let mut id = 0u64;
        for (_, f) in &self.flows {
            let Some(to) = by_key.get(&(f.to_stage, f.to_tick)) else { continue };
            // The publishing slice: the one that encloses the publication.
            let from = by_key
                .range((f.from_stage, 0)..=(f.from_stage, u64::MAX))
                .map(|(_, s)| s)
                .find(|s| s.start_ns <= f.publish_ns && f.publish_ns <= s.end_ns);
            if from.is_none() || to.start_ns < f.publish_ns {
                continue;
            }
            id += 1;
            let common = |ph: &str, pid: u32, ts: f64| json!({"name": f.service, "cat": "message", "ph": ph, "id": id, "pid": pid, "tid": 0, "ts": ts});
            events.push(common("s", f.from_stage, us(f.publish_ns)));
            let mut end = common("f", f.to_stage, us(to.start_ns));
            end["bp"] = json!("e");
            events.push(end);
        }
        json!({"traceEvents": events, "displayTimeUnit": "ms"})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(tick: u64, stage_id: u32, publish_ns: u64) -> Header {
        Header { tick, stage_id, publish_ns, stamp_ns: tick * 50, ..Default::default() }
    }

    /// Two ticks of a simulator and two stages: stage 1 publishes during tick 0, stage 2 reads it
    /// at tick 1.
    fn two_ticks() -> Timeline {
        let consumers = BTreeMap::from([("grid", vec![2])]);
        let mut t = Timeline::new(60.0, consumers);
        t.clock(0, 0, 0, 100);
        t.ack(1, 0, 0, 400, 250);
        t.ack(2, 0, 0, 300, 150);
        t.message("grid", &header(0, 1, 380));
        t.clock(1, 50, 450, 500);
        t.ack(1, 1, 50, 700, 150);
        t.ack(2, 1, 50, 900, 350);
        t.clock(2, 100, 950, 1000);
        t
    }

    #[test]
    fn the_clock_is_held_by_the_last_stage_to_acknowledge_and_by_the_simulator_between_ticks() {
        let t = two_ticks();
        // Tick 0: published at 100, last ack (stage 1) at 400; tick 1: 500 to 900 (stage 2).
        // The simulator: 400 to 500 and 900 to 1000.
        assert_eq!(t.held_ns(), &BTreeMap::from([(0, 200), (1, 300), (2, 400)]));
    }

    #[test]
    fn trace_events_have_a_slice_per_tick_and_paired_flows_into_the_reading_tick() {
        let names = BTreeMap::from([(0, "sim".to_string()), (1, "slam".to_string()), (2, "viewpoints".to_string())]);
        let trace = two_ticks().trace_events(&names);
        let events = trace["traceEvents"].as_array().expect("events");
        let of = |ph: &str| events.iter().filter(|e| e["ph"] == ph).collect::<Vec<_>>();
        assert_eq!(of("M").len(), 3);
        assert_eq!(of("X").len(), 7, "three simulator ticks and four acknowledgements");
        let (starts, ends) = (of("s"), of("f"));
        assert_eq!((starts.len(), ends.len()), (1, 1));
        assert_eq!((&starts[0]["id"], &starts[0]["pid"]), (&ends[0]["id"], &json!(1)));
        assert_eq!(ends[0]["pid"], 2);
        // The flow ends where stage 2's tick 1 starts (900 - 350 = 550 ns from the origin 0).
        assert_eq!(ends[0]["ts"], 0.55);
        assert_eq!(ends[0]["bp"], "e");
        for e in of("X") {
            assert!(e["ts"].as_f64().expect("ts") >= 0.0 && e["dur"].as_f64().expect("dur") >= 0.0, "{e}");
        }
    }

    #[test]
    fn the_window_keeps_only_recent_simulated_time() {
        let mut t = Timeline::new(1e-7, BTreeMap::new());
        for tick in 0..10u64 {
            t.clock(tick, tick * 50, tick * 1000, tick * 1000 + 10);
        }
        // 100 ns of simulated time back from 450 ns: the ticks at 350, 400 and 450 ns.
        assert_eq!(t.slices.len(), 3);
    }

    /// Regression: a two-hour soak's last "minute" held only the checkpoint tick at 7200 s, so
    /// its mean (58 ms against 1 ms) read as a drift. Only complete minutes are kept.
    #[test]
    fn compute_per_minute_keeps_complete_minutes_only() {
        let mut t = Timeline::new(1.0, BTreeMap::new());
        let minute = 60_000_000_000u64;
        for (tick, at, compute) in [(0, 0, 2_000_000), (1, minute / 2, 4_000_000), (2, minute, 90_000_000)] {
            t.clock(tick, at, 0, 0);
            t.ack(1, tick, at, 0, compute);
        }
        t.clock(3, minute + 50_000_000, 0, 0);
        assert_eq!(t.compute_per_minute_ms()[&1], vec![3.0]);
    }
}
