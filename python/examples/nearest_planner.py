"""A planner in Python: always drive to the nearest viewpoint, no travelling-salesman tour.

Swap it in for the built-in planner of the mission pipeline:

    vantage run --env A --strategy int --swap planner="python3 python/examples/nearest_planner.py"

It reads the viewpoint sets, the SLAM pose and the navigator's status, and publishes the tour
(the target first, then every other viewpoint by straight-line distance) and the mission state
every tick. It keeps a target until the navigator settles it (arrived, unreachable, stuck) or the
generator drops it; the mission is complete when the generator's completion flags have held for
`phase_settle_s`. The configuration is the planner's (`config/planner.toml`); it uses the keys
below and ignores the rest.
"""

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vantage_stage import Stage, copy_message  # noqa: E402
from vantage_stage import messages as m  # noqa: E402

KINDS = [m.ViewpointKind.EXPLORATION, m.ViewpointKind.COVERAGE, m.ViewpointKind.VERIFICATION]
# Trigger indices of MissionState.n_replans_by_trigger.
REACHED, SET_CHANGED, DROPPED, RETRY = range(4)


class NearestPlanner:
    def __init__(self, config):
        strategy = config.get("strategy", "int")
        if strategy not in ("int", "int-geo"):
            raise SystemExit(f"nearest_planner: strategy {strategy!r}: only int and int-geo (one mixed set)")
        self.verifies = strategy == "int"
        self.time_limit_s = config.get("time_limit_s", 3600.0)
        self.settle_s = config.get("phase_settle_s", 5.0)
        self.grace_s = config.get("no_goal_grace_s", 10.0)
        self.reached_radius_m = config.get("reached_radius_m", 1.0)
        self.blacklist_radius_m = config.get("blacklist_radius_m", 0.3)
        self.viewpoints, self.flags, self.flag_since = [], [False] * 3, [None] * 3
        self.robot = None
        self.target, self.seq, self.handled_seq = None, 0, 0
        self.excluded, self.blacklist = set(), []
        self.reached, self.left, self.dropped = [0] * 4, [0] * 3, 0
        self.replans = [0] * 4
        self.idle_since, self.termination = None, m.Termination.RUNNING

    def eligible(self, v):
        if v.kind == m.ViewpointKind.VERIFICATION and not self.verifies:
            return False
        near_bad = any(k == v.kind and math.dist(p, (v.x_m, v.y_m)) <= self.blacklist_radius_m for k, p in self.blacklist)
        return (v.kind, v.id) not in self.excluded and not near_bad

    def distance(self, v):
        return math.dist(self.robot, (v.x_m, v.y_m))

    def settle(self, nav):
        """Acts on the navigator's final report on the current target."""
        if self.target is None or nav is None or nav.target_seq != self.seq or self.seq <= self.handled_seq:
            return None
        if nav.state not in (m.NavState.ARRIVED, m.NavState.UNREACHABLE, m.NavState.STUCK):
            return None
        t, self.target, self.handled_seq = self.target, None, self.seq
        self.excluded.add((t.kind, t.id))
        if nav.state == m.NavState.ARRIVED:
            self.reached[t.kind - 1] += 1
            return REACHED
        self.dropped += 1
        if t.kind != m.ViewpointKind.EXPLORATION:  # a frontier comes back under a new id
            self.blacklist.append((t.kind, (t.x_m, t.y_m)))
        return DROPPED

    def drop_if_gone(self):
        """A target that left the sets counts as reached when the robot was near it."""
        t = self.target
        if t is None or any((v.kind, v.id) == (t.kind, t.id) for v in self.viewpoints):
            return None
        self.target, self.handled_seq = None, self.seq
        self.excluded.add((t.kind, t.id))
        if self.distance(t) <= self.reached_radius_m:
            self.reached[t.kind - 1] += 1
        else:
            self.left[t.kind - 1] += 1
        return SET_CHANGED

    def complete(self, time_s):
        held = [since is not None and time_s - since >= self.settle_s for since in self.flag_since]
        return held[0] and held[1] and (held[2] or not self.verifies)

    def step(self, time_s, nav):
        if self.termination != m.Termination.RUNNING:
            return
        trigger = self.settle(nav) or self.drop_if_gone()
        if self.complete(time_s):
            self.termination = m.Termination.COMPLETED
        elif time_s >= self.time_limit_s:
            self.termination = m.Termination.TIME_LIMIT
        if self.termination != m.Termination.RUNNING:
            self.target = None
            return
        if self.target is None:
            candidates = [v for v in self.viewpoints if self.eligible(v)]
            if candidates:
                self.target = copy_message(min(candidates, key=lambda v: (self.distance(v), v.id)))
                self.seq += 1
                self.replans[RETRY if trigger is None else trigger] += 1
        if self.target is not None or not self.viewpoints and not any(self.flags):
            self.idle_since = None
        elif self.idle_since is None:
            self.idle_since = time_s
        elif time_s - self.idle_since >= self.grace_s:
            self.termination = m.Termination.NO_REACHABLE_GOAL

    def fill_tour(self, msg):
        rest = sorted((v for v in self.viewpoints if self.eligible(v)), key=self.distance)
        stops = ([self.target] if self.target is not None else []) + [
            v for v in rest if self.target is None or (v.kind, v.id) != (self.target.kind, self.target.id)
        ]
        stops = stops[: m.MAX_VIEWPOINTS]
        msg.n_stops = len(stops)
        for i, v in enumerate(stops):
            msg.stops[i] = v
        points = [self.robot] + [(v.x_m, v.y_m) for v in stops]
        msg.length_m = sum(math.dist(a, b) for a, b in zip(points, points[1:]))
        if self.target is not None:
            msg.has_target, msg.target_seq, msg.target = 1, self.seq, self.target

    def fill_mission(self, msg):
        done = self.termination != m.Termination.RUNNING
        msg.phase = m.MissionPhase.DONE if done else m.MissionPhase.INTEGRATED
        msg.done, msg.completed = done, self.termination == m.Termination.COMPLETED
        msg.termination = self.termination
        msg.n_replans = sum(self.replans)
        msg.n_reached[:3], msg.n_left[:], msg.n_dropped = self.reached[:3], self.left, self.dropped
        msg.n_replans_by_trigger[:] = self.replans


def main():
    stage = Stage()
    planner = NearestPlanner(stage.args.load_config())
    sets_in, poses_in, nav_in = stage.input(m.VIEWPOINTS), stage.input(m.POSE_ESTIMATE), stage.input(m.NAV_STATUS)
    tour_out, mission_out = stage.output(m.TOUR), stage.output(m.MISSION)
    stage.ready()
    source_ns = None

    def step(tick):
        nonlocal source_ns
        sets = sets_in.latest(tick)
        if sets is not None:
            source_ns = sets.header.source_ns
            planner.viewpoints = [copy_message(v) for v in sets.viewpoints[: sets.n_viewpoints]]
            flags = [sets.exploration_complete, sets.coverage_complete, sets.verification_complete]
            planner.flags = [bool(f) for f in flags]
            planner.flag_since = [
                (since if since is not None else tick.time_s) if on else None
                for on, since in zip(planner.flags, planner.flag_since)
            ]
        pose = poses_in.latest(tick)
        if pose is not None:
            planner.robot = (pose.pose.x_m, pose.pose.y_m)
        if planner.robot is None:
            return  # nothing is published before the pose is known
        planner.step(tick.time_s, nav_in.latest(tick))
        tour_out.publish(tick, planner.fill_tour, source_ns=source_ns)
        mission_out.publish(tick, planner.fill_mission, source_ns=source_ns)

    stage.run(step)


if __name__ == "__main__":
    main()
