#!/bin/sh
# Removes everything run.sh set up, whatever is left of it: stops the tunnels, removes side B's
# mount namespace (and with it its tmpfs), both network namespaces (and with them the veth pair)
# and the side-A shared-memory files of the run's prefix. Safe to run any number of times.
. "$(dirname "$0")/common.sh"
[ "$(id -u)" = 0 ] || { echo "down.sh: needs root" >&2; exit 2; }

for pidfile in "$STATE"/tunnel-*.pid; do
    [ -f "$pidfile" ] || continue
    pid=$(cat "$pidfile")
    # Only a tunnel this script started: the pid may have been reused since.
    if [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = iox2-link-tunne ]; then
        kill -TERM "$pid" 2>/dev/null
        for _ in 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20; do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.1
        done
        kill -KILL "$pid" 2>/dev/null
    fi
    rm -f "$pidfile"
done

if [ -f "$STATE/prefix" ]; then
    prefix=$(cat "$STATE/prefix")
    case $prefix in
        vtun*_) # Side A's leftovers of the run (the launcher removes its own; the tunnel's remain).
            rm -rf /dev/shm/"$prefix"*
            [ -d "$IOX2_ROOT" ] && find "$IOX2_ROOT" -name "$prefix*" -prune -exec rm -rf {} +
            ;;
    esac
fi
mountpoint -q "$STATE/mnt-b" 2>/dev/null && umount "$STATE/mnt-b"
for ns in "$NETNS_A" "$NETNS_B"; do
    ip netns list | grep -qw "^$ns" && ip netns delete "$ns"
done
if [ -d "$STATE" ]; then
    mountpoint -q "$STATE" && umount "$STATE"
    rm -rf "$STATE"
fi
exit 0
