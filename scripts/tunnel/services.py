#!/usr/bin/env python3
"""What the iceoryx2 tunnels of a stage on another host need, read from `vantage contract --json`.

Usage: vantage contract --json | services.py PIPELINE STAGE allow|config PREFIX

`allow` prints one service name a line: the services STAGE publishes or subscribes in PIPELINE
(which include vantage/ack and vantage/stats) and the two wake-up events. The tunnels bridge
these and nothing else.

`config` prints the tunnels' iceoryx2.toml: the run's PREFIX, and as the defaults the largest
setting of each kind among those services. A tunnel creates the copy of a service that the other
side offers with the defaults of its configuration; a stage that opens the copy afterwards asks
for the service's own settings, which iceoryx2 grants only if the copy has at least as many
subscribers, publishers, nodes, buffer slots and borrowed samples.
"""

import json
import sys


def stage_services(contract, pipeline, stage):
    pipelines = [p for p in contract["pipelines"] if p["name"] == pipeline]
    if not pipelines:
        names = ", ".join(p["name"] for p in contract["pipelines"])
        sys.exit(f"services.py: no pipeline {pipeline!r} in the contract (it has: {names})")
    used = [
        s["service"]
        for s in pipelines[0]["services"]
        if stage in s["publishers"] or stage in s["subscribers"]
    ]
    if not used:
        sys.exit(f"services.py: {stage!r} uses no service in the {pipeline} pipeline")
    return used


def main():
    if len(sys.argv) != 5 or sys.argv[3] not in ("allow", "config"):
        sys.exit(__doc__.strip().splitlines()[2])
    pipeline, stage, what, prefix = sys.argv[1:]
    contract = json.load(sys.stdin)
    used = stage_services(contract, pipeline, stage)
    events = contract["events"]
    if what == "allow":
        for name in used + [e["name"] for e in events]:
            print(name)
        return
    services = [s for s in contract["services"] if s["name"] in used]

    def largest(key, among):
        return max(entry[key] for entry in among)

    print("# Written by scripts/tunnel from `vantage contract --json`.")
    print("[global]")
    print(f'prefix = "{prefix}"')
    print()
    print("[defaults.publish-subscribe]")
    print(f"max-subscribers = {largest('max_subscribers', services)}")
    print(f"max-publishers = {largest('max_publishers', services)}")
    print(f"max-nodes = {largest('max_nodes', services)}")
    print(f"subscriber-max-buffer-size = {largest('subscriber_buffer', services)}")
    print(f"subscriber-max-borrowed-samples = {largest('max_borrowed', services)}")
    print(f"publisher-history-size = {largest('history', services)}")
    print()
    print("[defaults.event]")
    print(f"max-listeners = {largest('max_listeners', events)}")
    print(f"max-notifiers = {largest('max_notifiers', events)}")
    print(f"max-nodes = {largest('max_nodes', events)}")


if __name__ == "__main__":
    main()
