#!/usr/bin/env python3
"""The hops that crossed the tunnel in a run, next to the same hops of a local run.

Usage: compare.py RUN STAGE [LOCAL_RUN]

RUN and LOCAL_RUN are output folders of `vantage run`; STAGE is the stage that ran on side B.
Prints each run's outcome, then the hop latency (p50 and p99, µs) of every input that crossed:
STAGE's own inputs (side A to B) and the other stages' inputs of the services STAGE publishes
(B to A). With LOCAL_RUN, also whether the two trajectories are the same byte for byte.
"""

import json
import sys
from pathlib import Path


def load(run):
    return json.loads((Path(run) / "report.json").read_text())


def crossing_inputs(report, stage):
    """(direction, receiving stage, service) of every input that crossed the tunnel."""
    stages = {s["name"]: s for s in report.get("stages", [])}
    if stage not in stages:
        return []
    published = {o["service"] for o in stages[stage]["outputs"]}
    hops = [("A->B", stage, i["service"]) for i in stages[stage]["inputs"]]
    for name, entry in stages.items():
        if name != stage:
            hops += [("B->A", name, i["service"]) for i in entry["inputs"] if i["service"] in published]
    return hops


def hop(report, stage, service):
    for s in report.get("stages", []):
        if s["name"] == stage:
            for i in s["inputs"]:
                if i["service"] == service:
                    return i
    return None


def outcome(label, report):
    return (
        f"{label}: {report['status']}, {report['termination']}, sim {report['sim_time_s']:.1f} s, "
        f"distance {report['distance_m']:.2f} m, wall {report['wall_time_s']:.1f} s "
        f"({report['speedup']:.1f}x)"
    )


def first_difference(a, b):
    lines_a, lines_b = a.read_text().splitlines(), b.read_text().splitlines()
    for n, (x, y) in enumerate(zip(lines_a, lines_b), start=1):
        if x != y:
            return f"first difference at line {n}"
    return f"{len(lines_a)} against {len(lines_b)} lines"


def main():
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__.strip().splitlines()[2])
    run, stage = sys.argv[1], sys.argv[2]
    local = sys.argv[3] if len(sys.argv) == 4 else None
    report = load(run)
    reports = [("tunnel" if local else "run", report)] + ([("local", load(local))] if local else [])
    for label, r in reports:
        print(outcome(label, r))
    names = [label for label, _ in reports]
    header = f"{'hop':5} {'receiver':11} {'service':26} " + " ".join(
        f"{n + ' n':>8} {n + ' p50':>12} {n + ' p99':>12}" for n in names
    )
    print(header)
    for direction, receiver, service in crossing_inputs(report, stage):
        row = f"{direction:5} {receiver:11} {service:26}"
        for _, r in reports:
            entry = hop(r, receiver, service)
            if entry is None:
                row += f" {'-':>8} {'-':>12} {'-':>12}"
            else:
                h = entry["hop_latency"]
                row += f" {entry['received']:>8} {h['p50_us']:>12.1f} {h['p99_us']:>12.1f}"
        print(row)
    for label, r in reports:
        entry = next((s for s in r.get("stages", []) if s["name"] == stage), None)
        if entry:
            t = entry["tick_compute"]
            print(f"{label}: {stage} tick (wake to acknowledgement) p50 {t['p50_us']:.1f} µs, p99 {t['p99_us']:.1f} µs")
        else:
            print(f"{label}: no report from {stage}")
    if local:
        a, b = Path(run) / "trajectory.csv", Path(local) / "trajectory.csv"
        if a.read_bytes() == b.read_bytes():
            print("trajectory.csv: byte-identical")
        else:
            print(f"trajectory.csv: differs ({first_difference(a, b)})")


if __name__ == "__main__":
    main()
