//! Typed input and output ports over iceoryx2 publish-subscribe services, with the lockstep
//! filtering and per-port statistics. In real time every output notifies its topic's wake-up event
//! after each message, and the stage listens on the events of its inputs (see
//! [`crate::Stage::run_loop`]); in lockstep stages wake only on the clock, so nothing is notified.

use crate::iox::monotonic_ns;
use crate::stage::{StageError, Tick};
use crate::stats::Histogram;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::fmt::Debug;
use std::rc::Rc;
use vantage_msg::{Header, InputReport, Message, OutputReport, SIM_STAGE_ID, Topic};

pub type Svc = ipc::Service;

/// Statistics of one port, shared with the stage that reports them.
#[derive(Debug, Default)]
pub(crate) struct PortStats {
    pub service: String,
    pub is_input: bool,
    pub count: u64,
    /// Inputs: hop latency. Outputs: compute time.
    pub first: Histogram,
    /// Inputs: end-to-end latency.
    pub second: Histogram,
}

impl PortStats {
    pub fn input_report(&self) -> InputReport {
        InputReport {
            service: self.service.clone(),
            received: self.count,
            hop_latency: self.first.summary(),
            end_to_end_latency: self.second.summary(),
        }
    }

    pub fn output_report(&self) -> OutputReport {
        OutputReport { service: self.service.clone(), published: self.count, compute_time: self.first.summary() }
    }
}

pub(crate) type SharedStats = Rc<RefCell<PortStats>>;

type PubSubBuilder<T> = iceoryx2::service::builder::publish_subscribe::Builder<T, (), Svc>;

fn service_name<T: ?Sized>(topic: &Topic<T>) -> Result<ServiceName, StageError> {
    topic.name.try_into().map_err(|e| StageError::Transport(format!("invalid service name {}: {e:?}", topic.name)))
}

/// Applies the topic's settings to a service builder.
fn configure<T: Debug + IceoryxSend + ?Sized>(builder: PubSubBuilder<T>, topic: &Topic<T>) -> PubSubBuilder<T> {
    builder
        .subscriber_max_buffer_size(topic.subscriber_buffer)
        .subscriber_max_borrowed_samples(topic.max_borrowed)
        .max_subscribers(topic.max_subscribers)
        .max_publishers(topic.max_publishers)
        .max_nodes(vantage_msg::MAX_STAGES as usize)
        .history_size(topic.history)
}

/// Opens (or creates) a publish-subscribe service with the topic's settings.
pub fn open_service<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Svc>,
    topic: &Topic<T>,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>, StageError> {
    configure(node.service_builder(&service_name(topic)?).publish_subscribe::<T>(), topic)
        .open_or_create()
        .map_err(|e| StageError::Transport(format!("cannot open service {}: {e:?}", topic.name)))
}

/// Opens (or creates) a publish-subscribe service of byte slices with the topic's settings.
pub(crate) fn open_byte_service(
    node: &Node<Svc>,
    topic: &Topic<[u8]>,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [u8], ()>, StageError> {
    configure(node.service_builder(&service_name(topic)?).publish_subscribe::<[u8]>(), topic)
        .open_or_create()
        .map_err(|e| StageError::Transport(format!("cannot open service {}: {e:?}", topic.name)))
}

/// A subscription to one service.
///
/// In lockstep, [`Input::take`] returns the messages of earlier ticks and the simulator's
/// messages of the current tick, and holds back anything else of the current tick for the next
/// one. In real time it returns everything that has arrived.
#[derive(Debug)]
pub struct Input<T: Debug + ZeroCopySend + 'static> {
    name: &'static str,
    subscriber: Subscriber<Svc, T, ()>,
    deferred: VecDeque<Sample<Svc, T, ()>>,
    stats: SharedStats,
}

impl<T: Debug + ZeroCopySend + Message + 'static> Input<T> {
    pub(crate) fn new(name: &'static str, subscriber: Subscriber<Svc, T, ()>, stats: SharedStats) -> Self {
        Input { name, subscriber, deferred: VecDeque::new(), stats }
    }

    /// The messages ready at `tick`, oldest first.
    pub fn take(&mut self, tick: &Tick) -> Result<Vec<Sample<Svc, T, ()>>, StageError> {
        let mut ready = Vec::new();
        let mut still_deferred = VecDeque::new();
        for sample in self.deferred.drain(..) {
            if is_ready(sample.payload().header(), tick) {
                ready.push(sample);
            } else {
                still_deferred.push_back(sample);
            }
        }
        self.deferred = still_deferred;
        loop {
            let received = self
                .subscriber
                .receive()
                .map_err(|e| StageError::Transport(format!("receive on {} failed: {e:?}", self.name)))?;
            let Some(sample) = received else { break };
            let now = monotonic_ns();
            {
                let header = sample.payload().header();
                let mut stats = self.stats.borrow_mut();
                stats.count += 1;
                stats.first.record_ns(now.saturating_sub(header.publish_ns));
                stats.second.record_ns(now.saturating_sub(header.source_ns));
            }
            if is_ready(sample.payload().header(), tick) {
                ready.push(sample);
            } else {
                self.deferred.push_back(sample);
            }
        }
        Ok(ready)
    }

    /// The newest message ready at `tick`, dropping older ones.
    pub fn latest(&mut self, tick: &Tick) -> Result<Option<Sample<Svc, T, ()>>, StageError> {
        Ok(self.take(tick)?.pop())
    }
}

fn is_ready(header: &Header, tick: &Tick) -> bool {
    !tick.lockstep || header.tick < tick.tick || (header.tick == tick.tick && header.stage_id == SIM_STAGE_ID)
}

/// A publisher on one service, which stamps the header of every message it sends and then, in
/// real time, notifies the topic's wake-up event.
#[derive(Debug)]
pub struct Output<T: Debug + ZeroCopySend + 'static> {
    name: &'static str,
    publisher: Publisher<Svc, T, ()>,
    /// The topic's wake-up event (none for a topic without one).
    notifier: Option<Notifier<Svc>>,
    stage_id: u32,
    sequence: u64,
    stats: SharedStats,
}

impl<T: Debug + ZeroCopySend + PlacementDefault + Message + 'static> Output<T> {
    pub(crate) fn new(
        name: &'static str,
        publisher: Publisher<Svc, T, ()>,
        notifier: Option<Notifier<Svc>>,
        stage_id: u32,
        stats: SharedStats,
    ) -> Self {
        Output { name, publisher, notifier, stage_id, sequence: 0, stats }
    }

    /// Builds a message in shared memory with `fill` and sends it. `source_ns` is the monotonic
    /// time at which the oldest input of this message was published (use [`Tick::woke_ns`] for
    /// data that originates here).
    pub fn publish(&mut self, tick: &Tick, source_ns: u64, fill: impl FnOnce(&mut T)) -> Result<(), StageError> {
        self.publish_stamped(tick, tick.sim_time_ns, source_ns, fill)
    }

    /// Like [`Output::publish`], for data whose simulated time `stamp_ns` is not the tick's (a
    /// pose estimate computed from an earlier scan carries the scan's stamp).
    pub fn publish_stamped(
        &mut self,
        tick: &Tick,
        stamp_ns: u64,
        source_ns: u64,
        fill: impl FnOnce(&mut T),
    ) -> Result<(), StageError> {
        let compute_start_ns = tick.woke_ns;
        let mut sample = loan_default(&self.publisher)
            .map_err(|e| StageError::Transport(format!("loan on {} failed: {e}", self.name)))?;
        fill(sample.payload_mut());
        let publish_ns = monotonic_ns();
        *sample.payload_mut().header_mut() = Header {
            tick: tick.tick,
            sequence: self.sequence,
            stamp_ns,
            source_ns,
            compute_start_ns,
            publish_ns,
            stage_id: self.stage_id,
            reserved: 0,
        };
        sample.send().map_err(|e| StageError::Transport(format!("send on {} failed: {e:?}", self.name)))?;
        // In lockstep nobody waits on the event: a notification would only cost a system call here
        // and one in every subscriber to drain it.
        if let Some(notifier) = self.notifier.as_ref().filter(|_| !tick.lockstep) {
            notifier.notify().map_err(|e| StageError::Transport(format!("notify on {} failed: {e:?}", self.name)))?;
        }
        self.sequence += 1;
        let mut stats = self.stats.borrow_mut();
        stats.count += 1;
        stats.first.record_ns(publish_ns.saturating_sub(compute_start_ns));
        Ok(())
    }
}

/// Loans a sample and initialises its payload in place with `PlacementDefault`, so that large
/// messages are never built on the stack.
#[allow(unsafe_code)]
pub fn loan_default<T: Debug + ZeroCopySend + PlacementDefault + 'static>(
    publisher: &Publisher<Svc, T, ()>,
) -> Result<SampleMut<Svc, T, ()>, String> {
    let mut sample = publisher.loan_uninit().map_err(|e| format!("{e:?}"))?;
    // SAFETY: `placement_default` writes a default value into every field of the payload, which
    // the pointer addresses exclusively; after it the payload is a valid `T`.
    unsafe {
        T::placement_default(sample.payload_mut().as_mut_ptr());
        Ok(sample.assume_init())
    }
}
