"""A stage's side of the vantage lockstep protocol, on the iceoryx2 Python binding.

The rules are those of shared/msg/contract.md; `vantage_runtime::Stage` implements the same in
Rust. A stage joins the run with the prefix, id and name the launcher passes, opens its inputs and
outputs, says READY, then handles one tick after another until the shutdown tick, after which it
publishes its report (JSON on vantage/stats) and says EXITING.

In real time every output notifies its topic's wake-up event after each message, and `Stage.run` also
wakes when an input's event fires and calls the step again for the current tick (`Tick.by_clock`
False), as the Rust stage does; in lockstep outputs do not notify and only the clock is waited on.
"""

import argparse
import ctypes
import json
import math
import os
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Type

import iceoryx2 as iox2

from . import messages as m

# The largest report a stage can publish, bytes (as in the Rust runtime).
MAX_REPORT_BYTES = 64 * 1024


def monotonic_ns() -> int:
    """The machine's monotonic clock (CLOCK_MONOTONIC) in nanoseconds, as every stage reads it."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class StageError(RuntimeError):
    """The transport failed, the clock stopped coming, or the process was asked to terminate."""


@dataclass
class StageArgs:
    """The flags the launcher appends to every command, each with its environment variable."""

    run_prefix: str = "vantage_"
    stage_id: int = 1
    stage_name: str = "stage"
    seed: int = 1
    env: str = "A"
    config: Optional[Path] = None
    robot: Optional[Path] = None
    out_dir: Optional[Path] = None
    start_timeout_s: float = 60.0
    # The command line's other arguments, for the program's own flags.
    rest: List[str] = field(default_factory=list)

    @staticmethod
    def parse(argv: Optional[List[str]] = None) -> "StageArgs":
        """Reads the common flags from `argv` (default: the command line); unknown flags are left
        to the program in `rest`."""
        env = os.environ.get
        p = argparse.ArgumentParser(add_help=False)
        p.add_argument("--run-prefix", default=env("VANTAGE_RUN_PREFIX", "vantage_"))
        p.add_argument("--stage-id", type=int, default=int(env("VANTAGE_STAGE_ID", "1")))
        p.add_argument("--stage-name", default=env("VANTAGE_STAGE_NAME", "stage"))
        p.add_argument("--seed", type=int, default=int(env("VANTAGE_SEED", "1")))
        p.add_argument("--env", default=env("VANTAGE_ENV", "A"))
        p.add_argument("--config", type=Path, default=env("VANTAGE_CONFIG"))
        p.add_argument("--robot", type=Path, default=env("VANTAGE_ROBOT"))
        p.add_argument("--out-dir", type=Path, default=env("VANTAGE_OUT_DIR"))
        p.add_argument("--start-timeout-s", type=float, default=60.0)
        known, rest = p.parse_known_args(sys.argv[1:] if argv is None else argv)
        common = {k: getattr(known, k) for k in StageArgs.__dataclass_fields__ if k != "rest"}
        return StageArgs(**common, rest=rest)

    def load_config(self) -> Dict[str, Any]:
        """The stage's TOML configuration (`--config`), or an empty table."""
        return _load_toml(self.config)

    def load_robot(self) -> Dict[str, Any]:
        """The run's robot description (`--robot`, TOML), or an empty table (the default robot)."""
        return _load_toml(self.robot)


def _load_toml(path: Optional[Path]) -> Dict[str, Any]:
    if path is None:
        return {}
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise StageError(f"{path}: {e}") from e


@dataclass
class Tick:
    """One tick as a stage sees it."""

    tick: int
    sim_time_ns: int
    period_ns: int
    # The last tick of the run: handle it like any other; the stage then reports and exits.
    shutdown: bool
    lockstep: bool
    # Monotonic time at which this stage woke for the tick.
    woke_ns: int
    # False when an input's arrival woke the stage (real time): the step runs again for the same
    # tick. Work due once per tick (a sensor reading, a control step) belongs to clock wakes.
    by_clock: bool = True

    @property
    def time_s(self) -> float:
        return self.sim_time_ns * 1e-9

    def is_due(self, rate_hz: float) -> bool:
        """True on tick 0 and then every `tick rate / rate_hz` ticks."""
        if rate_hz <= 0 or self.period_ns == 0:
            return False
        every = max(1, round(1e9 / self.period_ns / rate_hz))
        return self.tick % every == 0


class _Latencies:
    """Every sample of one latency, summarised as the report's LatencySummary."""

    def __init__(self) -> None:
        self.samples: List[int] = []

    def record(self, ns: int) -> None:
        self.samples.append(max(ns, 1))

    def summary(self) -> Dict[str, int]:
        s = sorted(self.samples)
        if not s:
            return {"count": 0, "mean_ns": 0, "p50_ns": 0, "p99_ns": 0, "max_ns": 0}

        def quantile(q: float) -> int:
            return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))]

        return {
            "count": len(s),
            "mean_ns": round(sum(s) / len(s)),
            "p50_ns": quantile(0.5),
            "p99_ns": quantile(0.99),
            "max_ns": s[-1],
        }


def is_ready(header: m.Header, tick: Tick) -> bool:
    """The holding-back rule: in lockstep a message of the current tick is ready only when the
    simulator sent it; everything else of this tick waits for the next one."""
    if not tick.lockstep or header.tick < tick.tick:
        return True
    return header.tick == tick.tick and header.stage_id == m.SIM_STAGE_ID


def wake_reason(new_tick: bool, input_fired: bool, current: Optional[Tick]) -> Optional[str]:
    """The wake-up rule: a new ClockTick always wins ("clock"); an input's event re-runs the current
    tick ("input") only in real time, after the first tick and before the shutdown tick."""
    if new_tick:
        return "clock"
    if input_fired and current is not None and not current.lockstep and not current.shutdown:
        return "input"
    return None


class Input:
    """A subscription to one service. Messages are views into shared memory: read them during
    the tick; a message kept for later must be copied (`copy_message`)."""

    def __init__(self, service: m.Service, subscriber: Any, listener: Any = None) -> None:
        self.service = service
        self._subscriber = subscriber
        # The listener on the topic's wake-up event (the stage waits on it).
        self.listener = listener
        self._deferred: List[Any] = []
        self.received = 0
        self.hop = _Latencies()
        self.end_to_end = _Latencies()

    def take(self, tick: Tick) -> List[Any]:
        """The messages ready at `tick`, oldest first (the holding-back rule applied)."""
        ready, still = [], []
        for sample in self._deferred:
            (ready if is_ready(sample.payload().contents.header, tick) else still).append(sample)
        while True:
            sample = self._subscriber.receive()
            if sample is None:
                break
            now = monotonic_ns()
            header = sample.payload().contents.header
            self.received += 1
            self.hop.record(now - header.publish_ns)
            self.end_to_end.record(now - header.source_ns)
            (ready if is_ready(header, tick) else still).append(sample)
        self._deferred = still
        return [_view(sample) for sample in ready]

    def latest(self, tick: Tick) -> Optional[Any]:
        """The newest message ready at `tick` (older ones are dropped), or None."""
        ready = self.take(tick)
        return ready[-1] if ready else None

    def report(self) -> Dict[str, Any]:
        return {
            "service": self.service.name,
            "received": self.received,
            "hop_latency": self.hop.summary(),
            "end_to_end_latency": self.end_to_end.summary(),
        }


def _view(sample: Any) -> Any:
    """The message of a sample, in shared memory; it keeps the sample (and its memory) alive."""
    message = sample.payload().contents
    message._sample = sample
    return message


def copy_message(message: ctypes.Structure) -> ctypes.Structure:
    """A copy of a message on the heap, safe to keep after the tick."""
    copy = type(message)()
    ctypes.memmove(ctypes.byref(copy), ctypes.byref(message), ctypes.sizeof(message))
    return copy


class Output:
    """A publisher on one service; it fills in the header of every message it sends."""

    def __init__(self, service: m.Service, publisher: Any, stage_id: int, notifier: Any = None) -> None:
        self.service = service
        self._publisher = publisher
        # The notifier of the topic's wake-up event, notified after each message.
        self._notifier = notifier
        self._stage_id = stage_id
        self.sequence = 0
        self.compute = _Latencies()

    def publish(
        self,
        tick: Tick,
        fill: Callable[[Any], None],
        source_ns: Optional[int] = None,
        stamp_ns: Optional[int] = None,
    ) -> None:
        """Builds a message in shared memory, zeroed, with `fill(message)` and sends it.

        `source_ns` is the monotonic time at which the oldest input of this message was published
        (its header's `source_ns`); by default the tick's wake-up, for data that starts here.
        `stamp_ns` is the simulated time of the data (by default the tick's)."""
        sample = self._publisher.loan_uninit()
        ctypes.memset(sample.payload_ptr, 0, ctypes.sizeof(self.service.message))
        message = sample.payload().contents
        fill(message)
        h = message.header
        h.tick = tick.tick
        h.sequence = self.sequence
        h.stamp_ns = tick.sim_time_ns if stamp_ns is None else stamp_ns
        h.source_ns = tick.woke_ns if source_ns is None else source_ns
        h.compute_start_ns = tick.woke_ns
        h.stage_id = self._stage_id
        h.publish_ns = monotonic_ns()
        self.compute.record(h.publish_ns - h.compute_start_ns)
        sample.assume_init().send()
        # In lockstep stages wake only on the clock: nobody waits on the event.
        if self._notifier is not None and not tick.lockstep:
            self._notifier.notify()
        self.sequence += 1

    def report(self) -> Dict[str, Any]:
        return {"service": self.service.name, "published": self.sequence, "compute_time": self.compute.summary()}


class Stage:
    """A process's membership in the run: its iceoryx2 node, its ports and its statistics."""

    def __init__(self, args: Optional[StageArgs] = None) -> None:
        self.args = args or StageArgs.parse()
        config = iox2.config.default()
        config.global_cfg.prefix = iox2.FileName.new(self.args.run_prefix)
        self._node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(self.args.stage_name))
            .config(config)
            .signal_handling_mode(iox2.SignalHandlingMode.HandleTerminationRequests)
            .create(iox2.ServiceType.Ipc)
        )
        self.stage_id = self.args.stage_id
        self.name = self.args.stage_name
        self.pid = os.getpid()
        # The launcher; when it dies this process is handed to another parent and stops.
        self._parent_pid = os.getppid()
        self._inputs: List[Input] = []
        self._outputs: List[Output] = []
        self._extra: Dict[str, float] = {}
        self._ticks = 0
        self._input_wakes = 0
        # The newest clock tick handled: an input's wake-up re-runs it (real time).
        self._current: Optional[Tick] = None
        self._waitset: Any = None
        self._guards: List[Any] = []
        self._tick_compute = _Latencies()
        self._deadline_misses = 0
        self._ticks_skipped = 0
        self._last_tick: Optional[int] = None
        self._ack = self._service(m.ACK, m.StageAck).publisher_builder().create()
        self._ack_sequence = 0
        self._ack_notifier = self._event(m.ACK_EVENT).notifier_builder().create()
        self._stats = (
            self._service(m.STATS, iox2.Slice[ctypes.c_uint8])
            .publisher_builder()
            .initial_max_slice_len(MAX_REPORT_BYTES)
            .create()
        )
        self._clock = self._service(m.CLOCK, m.ClockTick).subscriber_builder().create()
        self._clock_listener = self._event(m.CLOCK_EVENT).listener_builder().create()

    def _service(self, service: m.Service, payload: Type[Any]) -> Any:
        return (
            self._node.service_builder(iox2.ServiceName.new(service.name))
            .publish_subscribe(payload)
            .subscriber_max_buffer_size(service.subscriber_buffer)
            .subscriber_max_borrowed_samples(service.max_borrowed)
            .max_subscribers(service.max_subscribers)
            .max_publishers(service.max_publishers)
            .max_nodes(service.max_nodes)
            .history_size(service.history)
            .open_or_create()
        )

    def _event(self, event: m.Event) -> Any:
        return (
            self._node.service_builder(iox2.ServiceName.new(event.name))
            .event()
            .max_listeners(event.max_listeners)
            .max_notifiers(event.max_notifiers)
            .max_nodes(event.max_nodes)
            .open_or_create()
        )

    def input(self, service: m.Service) -> Input:
        """Subscribes to a service of `messages` (for example `messages.SCAN`) and listens on its
        wake-up event."""
        subscriber = self._service(service, service.message).subscriber_builder().create()
        listener = self._event(service.wake).listener_builder().create() if service.wake else None
        port = Input(service, subscriber, listener)
        self._inputs.append(port)
        return port

    def output(self, service: m.Service) -> Output:
        """Creates a publisher on a service of `messages`; it notifies the topic's wake-up event."""
        publisher = self._service(service, service.message).publisher_builder().create()
        notifier = self._event(service.wake).notifier_builder().create() if service.wake else None
        port = Output(service, publisher, self.stage_id, notifier)
        self._outputs.append(port)
        return port

    def report_extra(self, name: str, value: float) -> None:
        """Adds (or replaces) a stage-specific figure of the final report."""
        self._extra[name] = value

    def _send_ack(self, kind: m.AckKind, tick: int, compute_ns: int) -> None:
        now = monotonic_ns()
        ack = m.StageAck()
        ack.header.tick = tick
        ack.header.sequence = self._ack_sequence
        ack.header.source_ns = ack.header.compute_start_ns = ack.header.publish_ns = now
        ack.header.stage_id = self.stage_id
        ack.kind = kind
        ack.pid = self.pid
        ack.compute_ns = compute_ns
        name = self.name.encode()[: len(ack.stage_name)]
        ctypes.memmove(ack.stage_name, name, len(name))
        self._ack.send_copy(ack)
        self._ack_sequence += 1
        self._ack_notifier.notify()

    def ready(self) -> None:
        """Tells the launcher that every port exists: call it after opening them all."""
        self._send_ack(m.AckKind.READY, 0, 0)

    def _newest_clock_tick(self) -> Optional[Tick]:
        """The newest ClockTick received since the last call, remembered as the current tick."""
        newest = None
        while (sample := self._clock.receive()) is not None:
            t = sample.payload().contents
            newest = Tick(
                tick=t.header.tick,
                sim_time_ns=t.sim_time_ns,
                period_ns=t.tick_period_ns,
                shutdown=t.shutdown != 0,
                lockstep=t.mode == m.ClockMode.LOCKSTEP,
                woke_ns=0,
            )
        if newest is not None:
            self._current = newest
        return newest

    def _drain_inputs(self) -> bool:
        """Consumes the inputs' pending wake-up notifications; True if there was one."""
        fired = False
        for port in self._inputs:
            if port.listener is not None and port.listener.try_wait():
                fired = True
        return fired

    def _wait_checks(self, deadline: float) -> None:
        if os.getppid() != self._parent_pid:
            raise StageError(f"{self.name}: the launcher (pid {self._parent_pid}) is gone: this stage stops with it")
        try:
            self._node.wait(iox2.Duration.from_millis(0))
        except iox2.NodeWaitFailure as e:
            raise StageError(f"{self.name}: termination requested") from e
        if time.monotonic() > deadline:
            raise StageError(
                f"{self.name}: no clock tick for {self.args.start_timeout_s:.0f} s: "
                "is the simulator running with the same run prefix?"
            )

    def next_tick(self) -> Tick:
        """Waits for the next ClockTick and returns the newest one received (clock only)."""
        deadline = time.monotonic() + max(self.args.start_timeout_s, 0.1)
        while True:
            newest = self._newest_clock_tick()
            if newest is not None:
                if not newest.lockstep:
                    self._drain_inputs()
                newest.woke_ns = monotonic_ns()
                return newest
            self._clock_listener.timed_wait(iox2.Duration.from_millis(100))
            self._wait_checks(deadline)

    def next_wake(self) -> Tick:
        """The next wake-up: a new ClockTick, or in real time an input's arrival during the current
        tick (the current tick again, with a fresh `woke_ns` and `by_clock` False). In lockstep and
        before the first tick only the clock's event is waited on."""
        deadline = time.monotonic() + max(self.args.start_timeout_s, 0.1)
        input_fired = False
        while True:
            newest = self._newest_clock_tick()
            current = self._current
            reason = wake_reason(newest is not None, input_fired, current)
            if reason == "clock" and newest is not None:
                if not newest.lockstep:
                    self._drain_inputs()
                newest.woke_ns = monotonic_ns()
                return newest
            if reason == "input" and current is not None:
                return Tick(**{**current.__dict__, "woke_ns": monotonic_ns(), "by_clock": False})
            if current is not None and not current.lockstep:
                input_fired = self._wait_for_events()
            else:
                self._clock_listener.timed_wait(iox2.Duration.from_millis(100))
            self._wait_checks(deadline)

    def _wait_for_events(self) -> bool:
        """Waits up to 100 ms on the clock's and the inputs' events; consumes the notifications and
        says whether an input's was among them."""
        if self._waitset is None:
            self._waitset = iox2.WaitSetBuilder.new().create(iox2.ServiceType.Ipc)
            listeners = [self._clock_listener] + [p.listener for p in self._inputs if p.listener is not None]
            self._guards = [(self._waitset.attach_notification(l), l) for l in listeners]
        ids, result = self._waitset.wait_and_process_with_timeout(iox2.Duration.from_millis(100))
        if result == iox2.WaitSetRunResult.TerminationRequest:
            raise StageError(f"{self.name}: termination requested")
        input_fired = False
        for i, (guard, listener) in enumerate(self._guards):
            if any(id_.has_event_from(guard) for id_ in ids):
                listener.try_wait()
                input_fired |= i > 0
        return input_fired

    def tick_done(self, tick: Tick) -> None:
        """Marks the tick as finished (everything of it is published) and acknowledges it."""
        compute_ns = monotonic_ns() - tick.woke_ns
        self._tick_compute.record(compute_ns)
        if not tick.by_clock:
            self._input_wakes += 1
            self._deadline_misses += compute_ns > tick.period_ns
            return
        self._ticks += 1
        if tick.lockstep:
            self._send_ack(m.AckKind.TICK_DONE, tick.tick, compute_ns)
        else:
            self._deadline_misses += compute_ns > tick.period_ns
            expected = tick.tick if self._last_tick is None else self._last_tick + 1
            self._ticks_skipped += max(0, tick.tick - expected)
        self._last_tick = tick.tick

    def report(self) -> Dict[str, Any]:
        """The stage report so far, as the JSON object of the contract's StageReport."""
        finite = {k: (v if v == v and abs(v) != float("inf") else None) for k, v in self._extra.items()}
        return {
            "stage": self.name,
            "stage_id": self.stage_id,
            "pid": self.pid,
            "ticks": self._ticks,
            "tick_compute": self._tick_compute.summary(),
            "deadline_misses": self._deadline_misses,
            "ticks_skipped": self._ticks_skipped,
            "input_wakes": self._input_wakes,
            "inputs": [p.report() for p in self._inputs],
            "outputs": [p.report() for p in self._outputs],
            "extra": finite,
        }

    def finish(self, last_tick: int) -> None:
        """Publishes the final report and says goodbye: call it after the shutdown tick."""
        data = json.dumps(self.report()).encode()
        sample = self._stats.loan_slice_uninit(len(data))
        ctypes.memmove(sample.payload_ptr, data, len(data))
        sample.assume_init().send()
        self._send_ack(m.AckKind.EXITING, last_tick, 0)

    def run(self, step: Callable[[Tick], None]) -> None:
        """The whole protocol after READY: waits for each tick, calls `step(tick)`, acknowledges
        the tick, and after the shutdown tick reports and returns. In real time it also calls
        `step` when an input arrives (`tick.by_clock` False)."""
        while True:
            tick = self.next_wake()
            step(tick)
            self.tick_done(tick)
            if tick.shutdown:
                self.finish(tick.tick)
                return
