//! The launcher's side of the protocol: readiness, start, stop, and the stages' final reports.

use crate::iox::{iox_config, monotonic_ns};
use crate::ports::{Svc, open_byte_service, open_service};
use crate::stage::StageError;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::time::Duration;
use vantage_msg::services::{ACK, CONTROL, STATS};
use vantage_msg::{Control, Header, LAUNCHER_STAGE_ID, StageAck, StageReport, ack_kind, clock_mode, control_command};

/// What the launcher heard from one stage.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageSeen {
    pub ready: bool,
    pub exiting: bool,
    pub last_tick_done: Option<u64>,
    pub pid: u32,
    pub report: Option<StageReport>,
}

/// The launcher's ports: it commands the clock and collects acknowledgements and reports.
#[derive(Debug)]
pub struct RunControl {
    node: Node<Svc>,
    control: Publisher<Svc, Control, ()>,
    acks: Subscriber<Svc, StageAck, ()>,
    stats: Subscriber<Svc, [u8], ()>,
    sequence: u64,
    /// By stage id.
    pub seen: BTreeMap<u32, StageSeen>,
    /// Reports that could not be decoded, with the reason.
    pub bad_reports: Vec<String>,
    /// Every `TICK_DONE` read, when asked for ([`RunControl::keep_tick_acks`]).
    tick_acks: Option<Vec<StageAck>>,
}

impl RunControl {
    pub fn new(run_prefix: &str) -> Result<RunControl, StageError> {
        let config = iox_config(run_prefix).map_err(|e| StageError::Transport(e.to_string()))?;
        let name: NodeName = "launcher".try_into().map_err(|e| StageError::Transport(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .create::<Svc>()
            .map_err(|e| StageError::Transport(format!("cannot create iceoryx2 node: {e:?}")))?;
        let err = |what: &'static str| move |e: &dyn std::fmt::Debug| StageError::Transport(format!("{what}: {e:?}"));
        let control = open_service(&node, &CONTROL)?.publisher_builder().create().map_err(|e| err(CONTROL.name)(&e))?;
        let acks = open_service(&node, &ACK)?.subscriber_builder().create().map_err(|e| err(ACK.name)(&e))?;
        let stats = open_byte_service(&node, &STATS)?.subscriber_builder().create().map_err(|e| err(STATS.name)(&e))?;
        Ok(RunControl {
            node,
            control,
            acks,
            stats,
            sequence: 0,
            seen: BTreeMap::new(),
            bad_reports: Vec::new(),
            tick_acks: None,
        })
    }

    /// From now on, keeps every `TICK_DONE` acknowledgement [`RunControl::poll`] reads, for
    /// [`RunControl::take_tick_acks`].
    pub fn keep_tick_acks(&mut self) {
        self.tick_acks.get_or_insert_with(Vec::new);
    }

    /// The `TICK_DONE` acknowledgements kept since the last call, in the order they came.
    pub fn take_tick_acks(&mut self) -> Vec<StageAck> {
        self.tick_acks.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Reads every pending acknowledgement and report.
    pub fn poll(&mut self) -> Result<(), StageError> {
        while let Some(sample) = self.acks.receive().map_err(|e| StageError::Transport(format!("{e:?}")))? {
            let ack = *sample.payload();
            let seen = self.seen.entry(ack.header.stage_id).or_default();
            seen.pid = ack.pid;
            match ack.kind {
                ack_kind::READY => seen.ready = true,
                ack_kind::TICK_DONE => {
                    seen.last_tick_done = Some(ack.header.tick);
                    if let Some(kept) = &mut self.tick_acks {
                        kept.push(ack);
                    }
                }
                ack_kind::EXITING => seen.exiting = true,
                _ => {}
            }
        }
        while let Some(sample) = self.stats.receive().map_err(|e| StageError::Transport(format!("{e:?}")))? {
            match StageReport::decode(sample.payload()) {
                Ok(report) => {
                    let id = report.stage_id;
                    self.seen.entry(id).or_default().report = Some(report);
                }
                Err(e) => self.bad_reports.push(e),
            }
        }
        Ok(())
    }

    /// True when every stage id in `ids` said it is ready.
    pub fn all_ready(&self, ids: &[u32]) -> bool {
        ids.iter().all(|id| self.seen.get(id).is_some_and(|s| s.ready))
    }

    fn send(&mut self, command: u32, reason: u32, mask: u64, lockstep: bool, rtf: f64) -> Result<(), StageError> {
        let now = monotonic_ns();
        let c = Control {
            header: Header {
                tick: 0,
                sequence: self.sequence,
                stamp_ns: 0,
                source_ns: now,
                compute_start_ns: now,
                publish_ns: now,
                stage_id: LAUNCHER_STAGE_ID,
                reserved: 0,
            },
            command,
            reason,
            participants_mask: mask,
            mode: if lockstep { clock_mode::LOCKSTEP } else { clock_mode::REALTIME },
            reserved: [0; 7],
            real_time_factor: rtf,
        };
        self.control.send_copy(c).map_err(|e| StageError::Transport(format!("{}: {e:?}", CONTROL.name)))?;
        self.sequence += 1;
        Ok(())
    }

    /// Starts the clock; in lockstep it waits for the stages in `participants` every tick.
    pub fn start(&mut self, participants: &[u32], lockstep: bool, real_time_factor: f64) -> Result<(), StageError> {
        let mask = participants.iter().filter(|id| **id < 64).fold(0u64, |m, id| m | (1u64 << id));
        self.send(control_command::START, 0, mask, lockstep, real_time_factor)
    }

    /// Asks the clock to end the run with a `vantage_msg::StopReason` code.
    pub fn stop(&mut self, reason: u32) -> Result<(), StageError> {
        self.send(control_command::STOP, reason, 0, true, 0.0)
    }

    /// Sleeps a little, returning early on a termination request.
    pub fn pause(&self, duration: Duration) -> Result<(), StageError> {
        self.node.wait(duration).map_err(|_| StageError::Interrupted)
    }
}
