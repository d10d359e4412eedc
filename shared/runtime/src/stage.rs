//! A stage's side of the lockstep protocol, and the clock owner's (the simulator's).
//!
//! A follower wakes for each clock tick; in real time also when one of its inputs' wake-up events
//! fires, and then runs its step again for the current tick (see [`Tick::by_clock`]). In lockstep
//! no output notifies its event and only the clock's is waited on, so a run stays one tick per hop.

use crate::config::StageArgs;
use crate::iox::{iox_config, monotonic_ns};
use crate::ports::{Input, Output, PortStats, SharedStats, Svc, loan_default, open_byte_service, open_service};
use crate::stats::Histogram;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSet, WaitSetAttachmentId, WaitSetGuard, WaitSetRunResult};
use std::cell::RefCell;
use std::fmt::Debug;
use std::rc::Rc;
use std::time::{Duration, Instant};
use vantage_msg::services::{ACK, ACK_EVENT, CLOCK, CLOCK_EVENT, CONTROL, STATS};
use vantage_msg::{
    ClockTick, Control, Header, Message, StageAck, StageReport, Topic, ack_kind, clock_mode, control_command, fixed_str,
};

/// The largest encoded stage report.
const MAX_REPORT_BYTES: usize = 64 * 1024;

#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error("transport: {0}")]
    Transport(String),
    #[error("termination requested")]
    Interrupted,
    #[error("the launcher (pid {0}) is gone: this stage stops with it")]
    Orphaned(u32),
    #[error("timed out: {0}")]
    Timeout(String),
}

/// One tick as a stage sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    pub tick: u64,
    pub sim_time_ns: u64,
    pub period_ns: u64,
    /// The last tick of the run: finish it, then call [`Stage::finish`].
    pub shutdown: bool,
    pub lockstep: bool,
    /// Monotonic time at which this stage woke for the tick.
    pub woke_ns: u64,
    /// Monotonic time at which the simulator published the tick, and at which it started it.
    pub clock_publish_ns: u64,
    pub clock_start_ns: u64,
    /// True when the clock woke the stage for this tick; false when an input's arrival did (real
    /// time only), and the step runs again for the same tick with a fresh `woke_ns`. Work that
    /// must happen once per tick (a sensor's reading, a control step) belongs to clock wakes.
    pub by_clock: bool,
}

impl Tick {
    pub fn time_s(&self) -> f64 {
        self.sim_time_ns as f64 * 1e-9
    }

    /// True on ticks where a sensor or stage running at `rate_hz` should produce output, for a
    /// clock at `1 / period_ns`: tick 0 and then every `tick_hz / rate_hz` ticks.
    pub fn is_due(&self, rate_hz: f64) -> bool {
        if rate_hz <= 0.0 || self.period_ns == 0 {
            return false;
        }
        let tick_hz = 1e9 / self.period_ns as f64;
        let every = (tick_hz / rate_hz).round().max(1.0) as u64;
        self.tick.is_multiple_of(every)
    }
}

/// What the launcher's start command told the clock owner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockStart {
    pub participants_mask: u64,
    pub lockstep: bool,
    pub real_time_factor: f64,
}

#[derive(Debug)]
struct ClockOwner {
    clock: Publisher<Svc, ClockTick, ()>,
    notifier: Notifier<Svc>,
    acks: Subscriber<Svc, StageAck, ()>,
    ack_listener: Listener<Svc>,
    control: Subscriber<Svc, Control, ()>,
    sequence: u64,
    start: Option<ClockStart>,
    stop_reason: Option<u32>,
    wall_start: Option<Instant>,
    /// The clock's own entry in the stage report.
    stats: Option<SharedStats>,
}

#[derive(Debug)]
struct Follower {
    clock: Subscriber<Svc, ClockTick, ()>,
    /// The newest clock tick handled: an input's wake-up re-runs it (real time).
    current: Option<ClockTick>,
}

/// The listeners a stage waits on: the clock's event (followers) and each input's topic event.
#[derive(Debug, Default)]
struct Wake {
    clock: Option<Listener<Svc>>,
    inputs: Vec<Listener<Svc>>,
}

impl Wake {
    /// Consumes every pending notification of the inputs' events; true if there was one.
    fn drain_inputs(&self) -> Result<bool, StageError> {
        let mut fired = false;
        for listener in &self.inputs {
            fired |= listener.try_wait(|_| {}).map_err(|e| transport("input wake-up")(&e))? > 0;
        }
        Ok(fired)
    }
}

/// A follower's wait set over the clock's event and its inputs' events, attached once.
struct Waiter<'w, 'a> {
    waitset: &'w WaitSet<Svc>,
    wake: &'a Wake,
    clock_guard: WaitSetGuard<'w, 'a, Svc>,
    input_guards: Vec<WaitSetGuard<'w, 'a, Svc>>,
}

impl<'w, 'a> Waiter<'w, 'a> {
    fn new(waitset: &'w WaitSet<Svc>, wake: &'a Wake) -> Result<Self, StageError> {
        let clock = wake.clock.as_ref().ok_or_else(|| StageError::Transport("only a follower waits".into()))?;
        let clock_guard = waitset.attach_notification(clock).map_err(|e| transport("wait set")(&e))?;
        let input_guards = wake
            .inputs
            .iter()
            .map(|l| waitset.attach_notification(l).map_err(|e| transport("wait set")(&e)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Waiter { waitset, wake, clock_guard, input_guards })
    }

    /// Waits up to `timeout` for the clock's or an input's event; consumes the notifications and
    /// says whether an input's event was among them.
    fn wait(&self, timeout: Duration) -> Result<bool, StageError> {
        let mut input_fired = false;
        let mut failed = None;
        let on_event = |id: WaitSetAttachmentId<Svc>| {
            let listener = if id.has_event_from(&self.clock_guard) {
                self.wake.clock.as_ref()
            } else {
                let i = self.input_guards.iter().position(|g| id.has_event_from(g));
                input_fired |= i.is_some();
                i.map(|i| &self.wake.inputs[i])
            };
            if let Some(Err(e)) = listener.map(|l| l.try_wait(|_| {})) {
                failed = Some(format!("{e:?}"));
            }
            CallbackProgression::Continue
        };
        let result = self
            .waitset
            .wait_and_process_once_with_timeout(on_event, timeout)
            .map_err(|e| transport("wait set")(&e))?;
        if let Some(e) = failed {
            return Err(StageError::Transport(format!("wake-up listener: {e}")));
        }
        match result {
            WaitSetRunResult::TerminationRequest => Err(StageError::Interrupted),
            _ => Ok(input_fired),
        }
    }
}

/// Why a follower runs its step, from what its wait saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WakeReason {
    Clock,
    Input,
}

/// The wake-up rule: a new clock tick always wins; an input's event re-runs the current tick
/// only in real time, after the first tick and before the shutdown tick was handled.
fn wake_reason(new_tick: bool, input_fired: bool, current: Option<&ClockTick>) -> Option<WakeReason> {
    if new_tick {
        return Some(WakeReason::Clock);
    }
    let rerun = input_fired && current.is_some_and(|t| t.mode == clock_mode::REALTIME && t.shutdown == 0);
    rerun.then_some(WakeReason::Input)
}

fn tick_of(t: &ClockTick, woke_ns: u64, by_clock: bool) -> Tick {
    Tick {
        tick: t.header.tick,
        sim_time_ns: t.sim_time_ns,
        period_ns: t.tick_period_ns,
        shutdown: t.shutdown != 0,
        lockstep: t.mode == clock_mode::LOCKSTEP,
        woke_ns,
        clock_publish_ns: t.header.publish_ns,
        clock_start_ns: t.header.compute_start_ns,
        by_clock,
    }
}

#[derive(Debug)]
enum Role {
    Follower(Box<Follower>),
    Owner(Box<ClockOwner>),
}

/// A process's membership in the pipeline: its iceoryx2 node, its ports and its statistics.
#[derive(Debug)]
pub struct Stage {
    node: Node<Svc>,
    stage_id: u32,
    stage_name: String,
    pid: u32,
    /// The process that started this one, when it started.
    parent_pid: u32,
    timeout: Duration,
    ports: Vec<SharedStats>,
    ack: Publisher<Svc, StageAck, ()>,
    ack_notifier: Notifier<Svc>,
    ack_sequence: u64,
    stats: Publisher<Svc, [u8], ()>,
    role: Role,
    wake: Wake,
    signals: SignalHandlingMode,
    ticks: u64,
    /// Real time only: steps run again for a tick because an input arrived.
    input_wakes: u64,
    tick_compute: Histogram,
    /// Real time only: ticks whose compute took longer than the tick period, and clock ticks
    /// that came while the stage was busy and were skipped.
    deadline_misses: u64,
    ticks_skipped: u64,
    /// The last tick handled, to count skipped ones.
    last_tick: Option<u64>,
    extra: Vec<(String, f64)>,
}

fn transport(what: &str) -> impl Fn(&dyn Debug) -> StageError + '_ {
    move |e| StageError::Transport(format!("{what}: {e:?}"))
}

type EventFactory = iceoryx2::service::port_factory::event::PortFactory<Svc>;

/// Opens one of the protocol's events (the clock's, the acknowledgements').
fn open_event(node: &Node<Svc>, name: &str) -> Result<EventFactory, StageError> {
    let max = vantage_msg::MAX_STAGES as usize;
    open_event_with(node, name, max, max)
}

fn open_event_with(
    node: &Node<Svc>,
    name: &str,
    max_listeners: usize,
    max_notifiers: usize,
) -> Result<EventFactory, StageError> {
    let service_name: ServiceName = name.try_into().map_err(|e| transport(name)(&e))?;
    node.service_builder(&service_name)
        .event()
        .max_listeners(max_listeners)
        .max_notifiers(max_notifiers)
        .max_nodes(vantage_msg::MAX_STAGES as usize)
        .open_or_create()
        .map_err(|e| transport(name)(&e))
}

/// Opens a topic's wake-up event, or `None` for a topic without one.
fn open_wake<T: ?Sized>(node: &Node<Svc>, topic: &Topic<T>) -> Result<Option<EventFactory>, StageError> {
    if topic.wake.is_empty() {
        return Ok(None);
    }
    open_event_with(node, topic.wake, topic.wake_max_listeners(), topic.wake_max_notifiers()).map(Some)
}

impl Stage {
    /// Joins the run as a stage that follows the clock.
    pub fn new(args: &StageArgs) -> Result<Stage, StageError> {
        Self::create(args, false, SignalHandlingMode::HandleTerminationRequests)
    }

    /// Joins the run as the clock's owner (the simulator).
    pub fn new_clock_owner(args: &StageArgs) -> Result<Stage, StageError> {
        Self::create(args, true, SignalHandlingMode::HandleTerminationRequests)
    }

    /// Joins the run as a follower inside a process that handles termination itself (the
    /// launcher's recorder): a Ctrl-C does not end this stage's loop.
    pub fn new_embedded(args: &StageArgs) -> Result<Stage, StageError> {
        Self::create(args, false, SignalHandlingMode::Disabled)
    }

    fn create(args: &StageArgs, owner: bool, signals: SignalHandlingMode) -> Result<Stage, StageError> {
        let config = iox_config(&args.run_prefix).map_err(|e| StageError::Transport(e.to_string()))?;
        let node_name: NodeName = args.stage_name.as_str().try_into().map_err(|e| transport("node name")(&e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(signals)
            .create::<Svc>()
            .map_err(|e| transport("cannot create iceoryx2 node")(&e))?;
        let ack = open_service(&node, &ACK)?.publisher_builder().create().map_err(|e| transport(ACK.name)(&e))?;
        let ack_notifier =
            open_event(&node, ACK_EVENT)?.notifier_builder().create().map_err(|e| transport(ACK_EVENT)(&e))?;
        let stats = open_byte_service(&node, &STATS)?
            .publisher_builder()
            // A fixed maximum: iceoryx2 0.10's growing slice allocation lost samples here.
            .initial_max_slice_len(MAX_REPORT_BYTES)
            .create()
            .map_err(|e| transport(STATS.name)(&e))?;
        let mut wake = Wake::default();
        let role = if owner {
            let clock =
                open_service(&node, &CLOCK)?.publisher_builder().create().map_err(|e| transport(CLOCK.name)(&e))?;
            let notifier =
                open_event(&node, CLOCK_EVENT)?.notifier_builder().create().map_err(|e| transport(CLOCK_EVENT)(&e))?;
            let acks = open_service(&node, &ACK)?.subscriber_builder().create().map_err(|e| transport(ACK.name)(&e))?;
            let ack_listener =
                open_event(&node, ACK_EVENT)?.listener_builder().create().map_err(|e| transport(ACK_EVENT)(&e))?;
            let control = open_service(&node, &CONTROL)?
                .subscriber_builder()
                .create()
                .map_err(|e| transport(CONTROL.name)(&e))?;
            Role::Owner(Box::new(ClockOwner {
                clock,
                notifier,
                acks,
                ack_listener,
                control,
                sequence: 0,
                start: None,
                stop_reason: None,
                wall_start: None,
                stats: None,
            }))
        } else {
            let clock =
                open_service(&node, &CLOCK)?.subscriber_builder().create().map_err(|e| transport(CLOCK.name)(&e))?;
            let listener =
                open_event(&node, CLOCK_EVENT)?.listener_builder().create().map_err(|e| transport(CLOCK_EVENT)(&e))?;
            wake.clock = Some(listener);
            Role::Follower(Box::new(Follower { clock, current: None }))
        };
        let mut stage = Stage {
            node,
            stage_id: args.stage_id,
            stage_name: args.stage_name.clone(),
            pid: std::process::id(),
            parent_pid: std::os::unix::process::parent_id(),
            timeout: Duration::from_secs_f64(args.start_timeout_s.max(0.1)),
            ports: Vec::new(),
            ack,
            ack_notifier,
            ack_sequence: 0,
            stats,
            role,
            wake,
            signals,
            ticks: 0,
            input_wakes: 0,
            tick_compute: Histogram::new(),
            deadline_misses: 0,
            ticks_skipped: 0,
            last_tick: None,
            extra: Vec::new(),
        };
        if owner {
            let stats = stage.port_stats(CLOCK.name, false);
            if let Role::Owner(o) = &mut stage.role {
                o.stats = Some(stats);
            }
        }
        Ok(stage)
    }

    pub fn stage_id(&self) -> u32 {
        self.stage_id
    }

    pub fn name(&self) -> &str {
        &self.stage_name
    }

    fn port_stats(&mut self, service: &str, is_input: bool) -> SharedStats {
        let stats = Rc::new(RefCell::new(PortStats { service: service.to_string(), is_input, ..Default::default() }));
        self.ports.push(stats.clone());
        stats
    }

    /// Subscribes to a service, and listens on its wake-up event.
    pub fn input<T: Debug + ZeroCopySend + Message + 'static>(
        &mut self,
        topic: &Topic<T>,
    ) -> Result<Input<T>, StageError> {
        let subscriber =
            open_service(&self.node, topic)?.subscriber_builder().create().map_err(|e| transport(topic.name)(&e))?;
        if let Some(event) = open_wake(&self.node, topic)? {
            self.wake.inputs.push(event.listener_builder().create().map_err(|e| transport(topic.wake)(&e))?);
        }
        let stats = self.port_stats(topic.name, true);
        Ok(Input::new(topic.name, subscriber, stats))
    }

    /// Creates a publisher on a service.
    pub fn output<T: Debug + ZeroCopySend + PlacementDefault + Message + 'static>(
        &mut self,
        topic: &Topic<T>,
    ) -> Result<Output<T>, StageError> {
        let publisher =
            open_service(&self.node, topic)?.publisher_builder().create().map_err(|e| transport(topic.name)(&e))?;
        let notifier = match open_wake(&self.node, topic)? {
            Some(event) => Some(event.notifier_builder().create().map_err(|e| transport(topic.wake)(&e))?),
            None => None,
        };
        let stats = self.port_stats(topic.name, false);
        Ok(Output::new(topic.name, publisher, notifier, self.stage_id, stats))
    }

    /// Adds a stage-specific figure to the final report.
    pub fn report_extra(&mut self, name: &str, value: f64) {
        match self.extra.iter_mut().find(|(n, _)| n == name) {
            Some(entry) => entry.1 = value,
            None => self.extra.push((name.to_string(), value)),
        }
    }

    /// Fails on a termination request, or when the process that started this stage (the
    /// launcher) has died: the stage was handed to another parent, and stops rather than stay an
    /// orphan. Checked at least every 100 ms while the stage waits.
    fn check_termination(&self) -> Result<(), StageError> {
        if std::os::unix::process::parent_id() != self.parent_pid {
            return Err(StageError::Orphaned(self.parent_pid));
        }
        self.node.wait(Duration::ZERO).map_err(|_| StageError::Interrupted)
    }

    fn send_ack(&mut self, kind: u32, tick: u64, compute_ns: u64) -> Result<(), StageError> {
        let now = monotonic_ns();
        let ack = StageAck {
            header: Header {
                tick,
                sequence: self.ack_sequence,
                stamp_ns: 0,
                source_ns: now,
                compute_start_ns: now,
                publish_ns: now,
                stage_id: self.stage_id,
                reserved: 0,
            },
            kind,
            pid: self.pid,
            compute_ns,
            stage_name: fixed_str(&self.stage_name),
        };
        self.ack.send_copy(ack).map_err(|e| transport(ACK.name)(&e))?;
        self.ack_sequence += 1;
        self.ack_notifier.notify().map_err(|e| transport(ACK_EVENT)(&e))?;
        Ok(())
    }

    /// Tells the launcher that every port exists and the stage waits for the first tick.
    pub fn ready(&mut self) -> Result<(), StageError> {
        self.send_ack(ack_kind::READY, 0, 0)
    }

    /// Waits for the next tick (follower). In real time, ticks that arrived while the stage was
    /// busy are skipped and the newest is returned.
    pub fn next_tick(&mut self) -> Result<Tick, StageError> {
        self.next_tick_while(&|| true)?.ok_or(StageError::Interrupted)
    }

    /// Like [`Stage::next_tick`], but gives up with `None` as soon as `keep_waiting` says so
    /// (checked about every 100 ms). It wakes only for clock ticks, in real time too (the inputs'
    /// events are drained); [`Stage::run_loop`] also wakes on inputs.
    pub fn next_tick_while(&mut self, keep_waiting: &dyn Fn() -> bool) -> Result<Option<Tick>, StageError> {
        let deadline = Instant::now() + self.timeout;
        loop {
            if let Some(t) = self.newest_clock_tick()? {
                if t.mode != clock_mode::LOCKSTEP {
                    self.wake.drain_inputs()?;
                }
                return Ok(Some(tick_of(&t, monotonic_ns(), true)));
            }
            let clock =
                self.wake.clock.as_ref().ok_or_else(|| StageError::Transport("only a follower waits".into()))?;
            clock.timed_wait(|_| {}, Duration::from_millis(100)).map_err(|e| transport(CLOCK_EVENT)(&e))?;
            self.wait_checks(keep_waiting, deadline)?;
            if !keep_waiting() {
                return Ok(None);
            }
        }
    }

    /// The newest clock tick received since the last call (follower), remembered as the current one.
    fn newest_clock_tick(&mut self) -> Result<Option<ClockTick>, StageError> {
        let Role::Follower(follower) = &mut self.role else {
            return Err(StageError::Transport("next_tick is for stages that follow the clock".into()));
        };
        let mut newest = None;
        while let Some(sample) = follower.clock.receive().map_err(|e| transport(CLOCK.name)(&e))? {
            newest = Some(*sample.payload());
        }
        if newest.is_some() {
            follower.current = newest;
        }
        Ok(newest)
    }

    fn current_tick(&self) -> Option<&ClockTick> {
        match &self.role {
            Role::Follower(f) => f.current.as_ref(),
            Role::Owner(_) => None,
        }
    }

    /// After a wait: termination, and the clock's timeout.
    fn wait_checks(&self, keep_waiting: &dyn Fn() -> bool, deadline: Instant) -> Result<(), StageError> {
        self.check_termination()?;
        if keep_waiting() && Instant::now() > deadline {
            return Err(StageError::Timeout(format!(
                "no clock tick for {:.0} s: is the simulator running with the same run prefix?",
                self.timeout.as_secs_f64()
            )));
        }
        Ok(())
    }

    /// The next wake-up of [`Stage::run_loop`]: a clock tick, or in real time an input's arrival
    /// during the current tick. In lockstep (and before the first tick) only the clock's event
    /// is waited on; in real time the inputs' events are drained at each tick.
    fn next_wake(&mut self, waiter: &Waiter<'_, '_>) -> Result<Tick, StageError> {
        let deadline = Instant::now() + self.timeout;
        let mut input_fired = false;
        loop {
            let newest = self.newest_clock_tick()?;
            match wake_reason(newest.is_some(), input_fired, self.current_tick()) {
                Some(WakeReason::Clock) => {
                    let t = newest.ok_or(StageError::Interrupted)?;
                    // In lockstep no output notifies (see `Output::publish_stamped`).
                    if t.mode != clock_mode::LOCKSTEP {
                        waiter.wake.drain_inputs()?;
                    }
                    return Ok(tick_of(&t, monotonic_ns(), true));
                }
                Some(WakeReason::Input) => {
                    let t = *self.current_tick().ok_or(StageError::Interrupted)?;
                    return Ok(tick_of(&t, monotonic_ns(), false));
                }
                None => {}
            }
            let realtime = self.current_tick().is_some_and(|t| t.mode == clock_mode::REALTIME);
            if realtime {
                input_fired = waiter.wait(Duration::from_millis(100))?;
            } else {
                let clock = waiter.wake.clock.as_ref().ok_or(StageError::Interrupted)?;
                clock.timed_wait(|_| {}, Duration::from_millis(100)).map_err(|e| transport(CLOCK_EVENT)(&e))?;
            }
            self.wait_checks(&|| true, deadline)?;
        }
    }

    /// Marks the tick as finished: everything of it is published.
    pub fn tick_done(&mut self, tick: &Tick) -> Result<(), StageError> {
        let compute_ns = monotonic_ns().saturating_sub(tick.woke_ns);
        self.tick_compute.record_ns(compute_ns);
        if !tick.lockstep {
            self.deadline_misses += u64::from(compute_ns > tick.period_ns);
        }
        if !tick.by_clock {
            self.input_wakes += 1;
            return Ok(());
        }
        self.ticks += 1;
        if !tick.lockstep {
            let expected = self.last_tick.map_or(tick.tick, |t| t + 1);
            self.ticks_skipped += tick.tick.saturating_sub(expected);
        }
        self.last_tick = Some(tick.tick);
        if tick.lockstep && matches!(self.role, Role::Follower(_)) {
            self.send_ack(ack_kind::TICK_DONE, tick.tick, compute_ns)?;
        }
        Ok(())
    }

    /// The stage's report so far.
    pub fn report(&self) -> StageReport {
        let ports = self.ports.iter().map(|p| p.borrow());
        let (inputs, outputs): (Vec<_>, Vec<_>) = ports.partition(|p| p.is_input);
        StageReport {
            stage: self.stage_name.clone(),
            stage_id: self.stage_id,
            pid: self.pid,
            ticks: self.ticks,
            tick_compute: self.tick_compute.summary(),
            deadline_misses: self.deadline_misses,
            ticks_skipped: self.ticks_skipped,
            input_wakes: self.input_wakes,
            inputs: inputs.iter().map(|p| p.input_report()).collect(),
            outputs: outputs.iter().map(|p| p.output_report()).collect(),
            extra: self.extra.clone(),
        }
    }

    /// Runs a follower's loop: waits for each tick, calls `step`, acknowledges the tick, and after
    /// the shutdown tick (on which `step` can add last figures with [`Stage::report_extra`])
    /// publishes the stage's report. In real time it also wakes when an input arrives and calls
    /// `step` again for the current tick ([`Tick::by_clock`] false).
    pub fn run_loop(mut self, mut step: impl FnMut(&mut Stage, &Tick) -> anyhow::Result<()>) -> anyhow::Result<()> {
        // The listeners leave the stage for the loop, so that the wait set can borrow them while
        // `step` borrows the stage.
        let wake = std::mem::take(&mut self.wake);
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(self.signals)
            .create::<Svc>()
            .map_err(|e| transport("wait set")(&e))?;
        let waiter = Waiter::new(&waitset, &wake)?;
        loop {
            let tick = self.next_wake(&waiter)?;
            step(&mut self, &tick)?;
            self.tick_done(&tick)?;
            if tick.shutdown {
                self.finish(tick.tick)?;
                return Ok(());
            }
        }
    }

    /// Publishes the final report and says goodbye. Call after the shutdown tick.
    pub fn finish(mut self, last_tick: u64) -> Result<(), StageError> {
        let bytes = self.report().encode();
        let sample = self.stats.loan_slice_uninit(bytes.len()).map_err(|e| transport(STATS.name)(&e))?;
        let sample = sample.write_from_slice(&bytes);
        sample.send().map_err(|e| transport(STATS.name)(&e))?;
        self.send_ack(ack_kind::EXITING, last_tick, 0)
    }

    // ---- The clock owner's side. ----

    fn owner(&mut self) -> Result<&mut ClockOwner, StageError> {
        match &mut self.role {
            Role::Owner(owner) => Ok(owner),
            Role::Follower(_) => Err(StageError::Transport("only the clock owner runs the clock".into())),
        }
    }

    /// Reads the launcher's commands; remembers the first start and the first stop.
    fn poll_control(&mut self) -> Result<(), StageError> {
        let owner = self.owner()?;
        while let Some(sample) = owner.control.receive().map_err(|e| transport(CONTROL.name)(&e))? {
            let c = *sample.payload();
            match c.command {
                control_command::START if owner.start.is_none() => {
                    owner.start = Some(ClockStart {
                        participants_mask: c.participants_mask,
                        lockstep: c.mode == clock_mode::LOCKSTEP,
                        real_time_factor: if c.real_time_factor > 0.0 { c.real_time_factor } else { 1.0 },
                    });
                }
                control_command::STOP if owner.stop_reason.is_none() => owner.stop_reason = Some(c.reason),
                _ => {}
            }
        }
        Ok(())
    }

    /// Waits for the launcher's start command (clock owner).
    pub fn wait_for_start(&mut self) -> Result<ClockStart, StageError> {
        let deadline = Instant::now() + self.timeout;
        loop {
            self.poll_control()?;
            if let Some(start) = self.owner()?.start {
                self.owner()?.wall_start = Some(Instant::now());
                return Ok(start);
            }
            self.node.wait(Duration::from_millis(2)).map_err(|_| StageError::Interrupted)?;
            self.check_termination()?;
            if Instant::now() > deadline {
                return Err(StageError::Timeout("no start command from the launcher".into()));
            }
        }
    }

    /// The stop reason, once the launcher asked to stop.
    pub fn stop_requested(&mut self) -> Result<Option<u32>, StageError> {
        self.poll_control()?;
        Ok(self.owner()?.stop_reason)
    }

    /// Starts a tick (clock owner): the returned tick stamps the owner's outputs.
    pub fn begin_tick(&self, tick: u64, period_ns: u64, shutdown: bool) -> Tick {
        let lockstep = match &self.role {
            Role::Owner(o) => o.start.is_none_or(|s| s.lockstep),
            Role::Follower(_) => true,
        };
        Tick {
            tick,
            sim_time_ns: tick * period_ns,
            period_ns,
            shutdown,
            lockstep,
            woke_ns: monotonic_ns(),
            clock_publish_ns: 0,
            clock_start_ns: 0,
            by_clock: true,
        }
    }

    /// Publishes the tick and wakes every stage (clock owner). Call after the owner's own
    /// outputs of the tick are published.
    pub fn publish_tick(&mut self, tick: &Tick) -> Result<(), StageError> {
        let stage_id = self.stage_id;
        let owner = self.owner()?;
        let mut sample =
            loan_default(&owner.clock).map_err(|e| StageError::Transport(format!("{}: {e}", CLOCK.name)))?;
        let now = monotonic_ns();
        *sample.payload_mut() = ClockTick {
            header: Header {
                tick: tick.tick,
                sequence: owner.sequence,
                stamp_ns: tick.sim_time_ns,
                source_ns: tick.woke_ns,
                compute_start_ns: tick.woke_ns,
                publish_ns: now,
                stage_id,
                reserved: 0,
            },
            sim_time_ns: tick.sim_time_ns,
            tick_period_ns: tick.period_ns,
            mode: if tick.lockstep { clock_mode::LOCKSTEP } else { clock_mode::REALTIME },
            shutdown: u8::from(tick.shutdown),
            reserved: [0; 6],
        };
        sample.send().map_err(|e| transport(CLOCK.name)(&e))?;
        owner.sequence += 1;
        if let Some(stats) = &owner.stats {
            let mut stats = stats.borrow_mut();
            stats.count += 1;
            stats.first.record_ns(now.saturating_sub(tick.woke_ns));
        }
        owner.notifier.notify().map_err(|e| transport(CLOCK_EVENT)(&e))?;
        Ok(())
    }

    /// Waits until the next tick may start (clock owner): in lockstep until every participant
    /// acknowledged `tick`, in real time until its wall-clock deadline. A stop command ends the
    /// wait early only in real time; in lockstep the acknowledgements still complete the tick.
    pub fn wait_for_acks(&mut self, tick: &Tick) -> Result<(), StageError> {
        self.wait_for_acks_taking(tick, |_| Ok(()))
    }

    /// Like [`Stage::wait_for_acks`]; in real time, `on_input` runs whenever one of the owner's
    /// inputs arrives before the deadline, with `tick` re-stamped (a fresh `woke_ns`, `by_clock`
    /// false), so that the owner takes its inputs as they come. In lockstep it never runs.
    pub fn wait_for_acks_taking(
        &mut self,
        tick: &Tick,
        mut on_input: impl FnMut(&Tick) -> Result<(), StageError>,
    ) -> Result<(), StageError> {
        let start = self.owner()?.start.ok_or_else(|| StageError::Transport("the clock was not started".into()))?;
        if !start.lockstep {
            let wall_start = self.owner()?.wall_start.unwrap_or_else(Instant::now);
            let due =
                Duration::from_secs_f64((tick.sim_time_ns + tick.period_ns) as f64 * 1e-9 / start.real_time_factor);
            if self.wake.inputs.is_empty() {
                loop {
                    let elapsed = wall_start.elapsed();
                    if elapsed >= due {
                        return Ok(());
                    }
                    self.node
                        .wait((due - elapsed).min(Duration::from_millis(5)))
                        .map_err(|_| StageError::Interrupted)?;
                    self.check_termination()?;
                }
            }
            let waitset = WaitSetBuilder::new()
                .signal_handling_mode(self.signals)
                .create::<Svc>()
                .map_err(|e| transport("wait set")(&e))?;
            let guards = self
                .wake
                .inputs
                .iter()
                .map(|l| waitset.attach_notification(l).map_err(|e| transport("wait set")(&e)))
                .collect::<Result<Vec<_>, _>>()?;
            loop {
                let elapsed = wall_start.elapsed();
                if elapsed >= due {
                    drop(guards);
                    return Ok(());
                }
                let result = waitset
                    .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, due - elapsed)
                    .map_err(|e| transport("wait set")(&e))?;
                if result == WaitSetRunResult::TerminationRequest {
                    return Err(StageError::Interrupted);
                }
                self.check_termination()?;
                if self.wake.drain_inputs()? {
                    on_input(&Tick { woke_ns: monotonic_ns(), by_clock: false, ..*tick })?;
                }
            }
        }
        // Lockstep: the inputs' events are not waited on (and not notified).
        let mut missing = start.participants_mask;
        let mut last_progress = Instant::now();
        loop {
            let owner = self.owner()?;
            while let Some(sample) = owner.acks.receive().map_err(|e| transport(ACK.name)(&e))? {
                let ack = sample.payload();
                if ack.header.tick == tick.tick && ack.kind != ack_kind::READY && ack.header.stage_id < 64 {
                    missing &= !(1u64 << ack.header.stage_id);
                    last_progress = Instant::now();
                }
            }
            if missing == 0 {
                return Ok(());
            }
            owner.ack_listener.timed_wait(|_| {}, Duration::from_millis(100)).map_err(|e| transport(ACK_EVENT)(&e))?;
            self.check_termination()?;
            if last_progress.elapsed() > self.timeout {
                let ids: Vec<String> = (0..64).filter(|i| missing & (1u64 << i) != 0).map(|i| i.to_string()).collect();
                return Err(StageError::Timeout(format!(
                    "lockstep stalled at tick {}: no acknowledgement from stage ids {}",
                    tick.tick,
                    ids.join(", ")
                )));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(n: u64) -> Tick {
        Tick {
            tick: n,
            sim_time_ns: n * 50_000_000,
            period_ns: 50_000_000,
            shutdown: false,
            lockstep: true,
            woke_ns: 0,
            clock_publish_ns: 0,
            clock_start_ns: 0,
            by_clock: true,
        }
    }

    fn clock_tick(n: u64, mode: u8, shutdown: bool) -> ClockTick {
        let mut t = ClockTick::default();
        t.header.tick = n;
        t.mode = mode;
        t.shutdown = u8::from(shutdown);
        t
    }

    #[test]
    fn a_new_clock_tick_wins_over_an_input_in_either_mode() {
        for mode in [clock_mode::LOCKSTEP, clock_mode::REALTIME] {
            let current = clock_tick(3, mode, false);
            assert_eq!(wake_reason(true, true, Some(&current)), Some(WakeReason::Clock));
            assert_eq!(wake_reason(true, false, None), Some(WakeReason::Clock));
        }
    }

    #[test]
    fn an_input_reruns_the_current_tick_only_in_real_time() {
        let realtime = clock_tick(3, clock_mode::REALTIME, false);
        assert_eq!(wake_reason(false, true, Some(&realtime)), Some(WakeReason::Input));
        assert_eq!(wake_reason(false, false, Some(&realtime)), None);
        let lockstep = clock_tick(3, clock_mode::LOCKSTEP, false);
        assert_eq!(wake_reason(false, true, Some(&lockstep)), None);
    }

    #[test]
    fn an_input_wakes_nobody_before_the_first_tick_or_after_the_shutdown_tick() {
        assert_eq!(wake_reason(false, true, None), None);
        let last = clock_tick(9, clock_mode::REALTIME, true);
        assert_eq!(wake_reason(false, true, Some(&last)), None);
    }

    #[test]
    fn sensors_are_due_every_tick_hz_over_rate_ticks_from_tick_zero() {
        // A 20 Hz clock: a 10 Hz laser every 2nd tick, a 5 Hz camera every 4th.
        let due = |rate: f64| (0..9).filter(|n| tick(*n).is_due(rate)).collect::<Vec<_>>();
        assert_eq!(due(10.0), [0, 2, 4, 6, 8]);
        assert_eq!(due(5.0), [0, 4, 8]);
        assert_eq!(due(20.0), (0..9).collect::<Vec<_>>());
        assert_eq!(due(100.0), (0..9).collect::<Vec<_>>());
        assert!(due(0.0).is_empty());
    }
}
