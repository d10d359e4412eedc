"""A complete stage: drive ahead, turn left while a wall is near, finish after a simulated minute."""

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from vantage_stage import Stage, messages as m  # noqa: E402

stage = Stage()  # joins the run with the flags the launcher passes
scans = stage.input(m.SCAN)
cmd_vel, mission = stage.output(m.CMD_VEL), stage.output(m.MISSION)
stage.ready()
near = False


def step(tick):
    global near
    scan = scans.latest(tick)  # the newest scan of an earlier tick
    if scan is not None:
        angles = (scan.angle_min_rad + i * scan.angle_increment_rad for i in range(scan.n_beams))
        ahead = [r for a, r in zip(angles, scan.ranges_m) if abs(math.remainder(a, math.tau)) < 0.5]
        near = min(ahead, default=0.0) < 0.8

    def drive(cmd):
        cmd.linear_mps, cmd.angular_radps = (0.0, 0.8) if near else (0.4, 0.0)

    def state(s):
        s.phase, s.done = m.MissionPhase.ROUTE, tick.time_s >= 60.0
        s.completed, s.termination = s.done, m.Termination.COMPLETED if s.done else m.Termination.RUNNING

    cmd_vel.publish(tick, drive)
    mission.publish(tick, state)


stage.run(step)  # ticks until the shutdown tick, then the report and EXITING
