#!/usr/bin/env bash
# A stage on another host, on one machine: runs the mission with one stage (the planner by
# default) on "side B", joined to the rest of the run on "side A" only through two iceoryx2 Zenoh
# tunnels (iceoryx2 0.10's `iox2-link-tunnel-zenoh`) over a veth pair.
#
#   sudo scripts/tunnel/run.sh [--stage NAME] [--pipeline NAME] [--out DIR] [-- VANTAGE_RUN_ARGS...]
#   sudo scripts/tunnel/down.sh          # what run.sh removes on exit, for after a crash
#
# e.g. sudo scripts/tunnel/run.sh --out runs/A-int-s1-tunnel -- --env A --strategy int --seed 1
#
# The two sides:
# - A: the launcher and every other stage, in the machine's own mount namespace (its /dev/shm and
#   iceoryx2 root path), and tunnel A, which runs in network namespace vtun-a.
# - B: network namespace vtun-b and a mount namespace of its own with empty tmpfs on /dev/shm and on
#   iceoryx2's root path (/tmp/iceoryx2), so no shared memory is common to the two sides. The
#   swapped stage and tunnel B run there (side-b.sh enters it).
# Tunnel A listens on 10.250.66.1:7447 (vtun-a0), tunnel B connects from 10.250.66.2 (vtun-b0);
# zenoh's multicast scouting is off, so nothing leaves the two namespaces.
#
# Both tunnels bridge only what the stage uses (read from `vantage contract --json` by
# services.py), wake on the two vantage events and on zenoh data, and poll every 50 ms for
# discovery. The run's iceoryx2 prefix is fixed with `vantage run --run-prefix`, so that the
# tunnels can start before the run.
#
# Needs: root, iproute2, util-linux (unshare, nsenter), python3, the workspace's release binaries
# (cargo build --release --workspace --bins) and the tunnel, built outside the repository:
#   cargo install --locked --root TOOLS iceoryx2-integrations-zenoh-link-tunnel-cli@0.10.0
# TOOLS is $VANTAGE_TUNNEL_TOOLS (default: ../tools beside the repository); without
# TOOLS/bin/iox2-link-tunnel-zenoh the tunnel is looked up on PATH. $VANTAGE_BIN_DIR is where
# `vantage` and the stages are (default: target/release). Logs and configurations of the tunnels
# go to OUT/tunnel/; $VANTAGE_TUNNEL_LOG is their iceoryx2 log level (default Info),
# $VANTAGE_TUNNEL_ARGS more options for both (e.g. --monitor, with VANTAGE_TUNNEL_LOG=Trace).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
# shellcheck source=scripts/tunnel/common.sh
. "$here/common.sh"

stage=planner
pipeline=mission
out=
while [ $# -gt 0 ]; do
    case $1 in
        --stage) stage=$2; shift 2 ;;
        --pipeline) pipeline=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --) shift; break ;;
        *) echo "run.sh: unknown option $1 (the run's own options go after --)" >&2; exit 2 ;;
    esac
done
[ "$(id -u)" = 0 ] || { echo "run.sh: needs root (network and mount namespaces)" >&2; exit 2; }

bin_dir=${VANTAGE_BIN_DIR:-$repo/target/release}
tools=${VANTAGE_TUNNEL_TOOLS:-$repo/../tools}
tunnel_bin=$tools/bin/iox2-link-tunnel-zenoh
[ -x "$tunnel_bin" ] || tunnel_bin=$(command -v iox2-link-tunnel-zenoh) || {
    echo "run.sh: no iox2-link-tunnel-zenoh in $tools/bin or on PATH; install it with" >&2
    echo "  cargo install --locked --root $tools iceoryx2-integrations-zenoh-link-tunnel-cli@0.10.0" >&2
    exit 2
}
[ -x "$bin_dir/vantage" ] && [ -x "$bin_dir/$stage" ] || {
    echo "run.sh: no $bin_dir/vantage or $bin_dir/$stage: cargo build --release --workspace --bins" >&2
    exit 2
}
out=${out:-$repo/runs/tunnel-$stage}
mkdir -p "$out/tunnel"
out=$(cd "$out" && pwd)

"$here/down.sh" >/dev/null
trap '"$here/down.sh"' EXIT
trap 'exit 130' INT TERM

prefix="vtun$$_"
mkdir -p "$STATE"
mount --bind "$STATE" "$STATE"
mount --make-private "$STATE"
echo "$prefix" >"$STATE/prefix"

# The network: two namespaces joined by a veth pair, nothing else.
ip netns add "$NETNS_A"
ip netns add "$NETNS_B"
ip link add "$VETH_A" netns "$NETNS_A" type veth peer name "$VETH_B" netns "$NETNS_B"
ip -n "$NETNS_A" addr add "$ADDR_A/30" dev "$VETH_A"
ip -n "$NETNS_B" addr add "$ADDR_B/30" dev "$VETH_B"
for ns in "$NETNS_A" "$NETNS_B"; do ip -n "$ns" link set lo up; done
ip -n "$NETNS_A" link set "$VETH_A" up
ip -n "$NETNS_B" link set "$VETH_B" up

# Side B's own shared memory: a mount namespace kept alive by a bind mount on $STATE/mnt-b.
mkdir -p "$IOX2_ROOT"
touch "$STATE/mnt-b"
unshare --mount="$STATE/mnt-b" --propagation private \
    sh -c "mount -t tmpfs vtun-shm /dev/shm && mount -t tmpfs vtun-iox2 $IOX2_ROOT"

# The tunnels' configurations: iceoryx2 reads ./config/iceoryx2.toml from the working directory.
contract=$("$bin_dir/vantage" contract --json)
allow=()
while read -r service; do allow+=(--allow "$service"); done \
    < <(python3 "$here/services.py" "$pipeline" "$stage" allow "$prefix" <<<"$contract")
for side in a b; do
    mkdir -p "$out/tunnel/$side/config"
    python3 "$here/services.py" "$pipeline" "$stage" config "$prefix" <<<"$contract" \
        >"$out/tunnel/$side/config/iceoryx2.toml"
done
scouting='scouting: { multicast: { enabled: false }, gossip: { enabled: false } }'
# The carrier's publishers leave congestion control at zenoh's default, Drop: a frame that meets a
# full transmission queue (behind a 1.4 MB grid) is dropped, and lockstep stalls on the lost tick
# or acknowledgement. Block makes every frame arrive.
scouting="$scouting, qos: { publication: [{ key_exprs: [\"**\"], config: { congestion_control: \"block\" } }] }"
cat >"$out/tunnel/a/zenoh.json5" <<EOF
{ mode: "peer", listen: { endpoints: ["tcp/$ADDR_A:$PORT"] }, $scouting }
EOF
cat >"$out/tunnel/b/zenoh.json5" <<EOF
{ mode: "peer", listen: { endpoints: [] }, connect: { endpoints: ["tcp/$ADDR_A:$PORT"] }, $scouting }
EOF

start_tunnel() { # side, then the namespaces to enter (nsenter's options)
    local side=$1 dir=$out/tunnel/$1
    shift
    IOX2_LOG_LEVEL=${VANTAGE_TUNNEL_LOG:-Info} nsenter "$@" --wd="$dir" -- "$tunnel_bin" --zenoh-config zenoh.json5 "${allow[@]}" \
        --reactive --listener vantage/clock/wake --listener vantage/ack/wake --poll 50 \
        ${VANTAGE_TUNNEL_ARGS:-} >"$dir/tunnel.log" 2>&1 &
    echo $! >"$STATE/tunnel-$side.pid"
}
start_tunnel a --net="/run/netns/$NETNS_A"
start_tunnel b --net="/run/netns/$NETNS_B" --mount="$STATE/mnt-b"

# Wait for the zenoh session between the two.
for _ in $(seq 100); do
    if ip netns exec "$NETNS_A" ss -Htn state established "( sport = :$PORT )" | grep -q .; then
        break
    fi
    sleep 0.1
done
ip netns exec "$NETNS_A" ss -Htn state established "( sport = :$PORT )" | grep -q . || {
    echo "run.sh: the tunnels did not connect; see $out/tunnel/*/tunnel.log" >&2
    exit 1
}
echo "[tunnel] prefix $prefix, $stage on side B, tunnels connected ($out/tunnel)" >&2

status=0
VANTAGE_TUNNEL_STATE=$STATE "$bin_dir/vantage" run --pipeline "$pipeline" --out "$out" \
    --run-prefix "$prefix" --swap "$stage=$here/side-b.sh $bin_dir/$stage" "$@" || status=$?
python3 "$here/compare.py" "$out" "$stage" || true
exit $status
