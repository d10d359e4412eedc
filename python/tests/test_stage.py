"""The protocol's pure parts: the holding-back rule, the latency summary, the flags."""

import os
import unittest
from unittest import mock

from vantage_stage import StageArgs, Tick, is_ready
from vantage_stage import messages as m
from vantage_stage.stage import _Latencies, wake_reason


def tick(n, lockstep=True):
    return Tick(tick=n, sim_time_ns=n * 50_000_000, period_ns=50_000_000, shutdown=False, lockstep=lockstep, woke_ns=0)


def header(n, stage_id):
    h = m.Header()
    h.tick, h.stage_id = n, stage_id
    return h


class HoldingBack(unittest.TestCase):
    def test_in_lockstep_only_the_simulator_s_messages_of_this_tick_are_ready(self):
        self.assertTrue(is_ready(header(4, 3), tick(5)))
        self.assertTrue(is_ready(header(5, m.SIM_STAGE_ID), tick(5)))
        self.assertFalse(is_ready(header(5, 3), tick(5)))
        self.assertFalse(is_ready(header(6, m.SIM_STAGE_ID), tick(5)))

    def test_in_real_time_everything_is_ready(self):
        self.assertTrue(is_ready(header(5, 3), tick(5, lockstep=False)))

    def test_sensors_are_due_every_tick_rate_over_their_rate(self):
        self.assertEqual([n for n in range(9) if tick(n).is_due(10.0)], [0, 2, 4, 6, 8])
        self.assertEqual([n for n in range(9) if tick(n).is_due(5.0)], [0, 4, 8])
        self.assertFalse(tick(0).is_due(0.0))


class WakeUps(unittest.TestCase):
    def test_a_new_clock_tick_wins_over_an_input_in_either_mode(self):
        for lockstep in (True, False):
            self.assertEqual(wake_reason(True, True, tick(3, lockstep)), "clock")
        self.assertEqual(wake_reason(True, False, None), "clock")

    def test_an_input_reruns_the_current_tick_only_in_real_time(self):
        self.assertEqual(wake_reason(False, True, tick(3, lockstep=False)), "input")
        self.assertIsNone(wake_reason(False, False, tick(3, lockstep=False)))
        self.assertIsNone(wake_reason(False, True, tick(3)))

    def test_an_input_wakes_nobody_before_the_first_tick_or_after_the_shutdown_tick(self):
        self.assertIsNone(wake_reason(False, True, None))
        last = tick(9, lockstep=False)
        last.shutdown = True
        self.assertIsNone(wake_reason(False, True, last))

    def test_every_data_topic_has_its_wake_up_event_and_the_protocol_s_have_none(self):
        self.assertEqual(m.SCAN.wake, m.SCAN_WAKE)
        self.assertEqual(m.SCAN_WAKE.name, "vantage/lrf/scan/wake")
        self.assertEqual(m.SCAN_WAKE.max_listeners, m.SCAN.max_subscribers)
        self.assertIsNone(m.CLOCK.wake)


class Summary(unittest.TestCase):
    def test_an_empty_summary_is_all_zero(self):
        self.assertEqual(_Latencies().summary(), {"count": 0, "mean_ns": 0, "p50_ns": 0, "p99_ns": 0, "max_ns": 0})

    def test_percentiles_are_sample_values(self):
        lat = _Latencies()
        for ns in range(1, 101):
            lat.record(ns)
        self.assertEqual(lat.summary(), {"count": 100, "mean_ns": 50, "p50_ns": 50, "p99_ns": 99, "max_ns": 100})


class Flags(unittest.TestCase):
    def test_flags_win_over_the_environment_and_unknown_flags_are_left(self):
        env = {"VANTAGE_RUN_PREFIX": "p_", "VANTAGE_STAGE_ID": "4", "VANTAGE_STAGE_NAME": "planner"}
        with mock.patch.dict(os.environ, env):
            args = StageArgs.parse(["--stage-id", "5", "--mine", "x"])
        self.assertEqual((args.run_prefix, args.stage_id, args.stage_name), ("p_", 5, "planner"))
        self.assertEqual(args.rest, ["--mine", "x"])
        self.assertEqual(args.load_config(), {})


if __name__ == "__main__":
    unittest.main()
