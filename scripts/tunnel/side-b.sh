#!/bin/sh
# The command of the swapped stage (run.sh passes it to `vantage run --swap NAME=...`): runs
# "$@" (the stage's binary with the flags the launcher appends) on side B, in its network and
# mount namespaces. nsenter execs, so the launcher supervises the stage itself.
#
# It first waits $VANTAGE_TUNNEL_SETTLE_S seconds (default 2): the launcher creates the run's
# services on side A just before it starts the stages, and tunnel B must have bridged vantage/ack
# before the stage publishes READY there, since the service keeps no history (a READY sent
# earlier is lost and the run never starts).
. "$(dirname "$0")/common.sh"
state=${VANTAGE_TUNNEL_STATE:-$STATE}
sleep "${VANTAGE_TUNNEL_SETTLE_S:-2}"
exec nsenter --net="/run/netns/$NETNS_B" --mount="$state/mnt-b" --wd="$PWD" -- "$@"
