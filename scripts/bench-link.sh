#!/usr/bin/env bash
# `make bench`'s link benchmarks: a `tether sim --zenoh` on a loopback port, `tether bench link`
# against it (command → telemetry round trip, telemetry rate), and the same round trip from the
# Python peer (eclipse-zenoh) for comparison. The vehicle is stopped by its PID on every exit.
set -euo pipefail
cd "$(dirname "$0")/.."
tether=target/release/tether
cargo build --release --quiet --bin tether
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
ep="tcp/127.0.0.1:$port"
"$tether" sim --zenoh --vehicle-id bench --listen "$ep" 2>/dev/null &
sim=$!
trap 'kill "$sim" 2>/dev/null; wait "$sim" 2>/dev/null || true' EXIT
for _ in $(seq 50); do
  "$tether" vehicles --zenoh-connect "$ep" --json --timeout 0.2 | grep -q '"bench"' && break
  sleep 0.1
done
"$tether" bench link --link zenoh:bench --zenoh-connect "$ep" "$@"
if [ -x .venv/bin/python ]; then
  .venv/bin/python tests/peers/zenoh_peer.py rtt "$ep" bench 3000 | python3 -c '
import json, sys
r = sorted(json.load(sys.stdin)["rtt_us"])
print(f"python peer (eclipse-zenoh): round trip p50 {r[len(r)//2]:.0f} µs, p99 {r[int(len(r)*0.99)]:.0f} µs ({len(r)} exchanges)")'
fi

# MAVLink: `tether sim --mavlink` on a loopback UDP port, `tether bench link` (COMMAND_LONG →
# COMMAND_ACK) against it, and pymavlink's own round trip on the same vehicle.
mport=$(python3 -c 'import socket; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
"$tether" sim --mavlink "udpin:127.0.0.1:$mport" 2>/dev/null &
msim=$!
trap 'kill "$sim" "$msim" 2>/dev/null; wait "$sim" "$msim" 2>/dev/null || true' EXIT
sleep 0.5
"$tether" bench link --link "mavlink:udpout:127.0.0.1:$mport" "$@"
if [ -x .venv/bin/python ]; then
  .venv/bin/python tests/peers/mav_peer.py rtt "$mport" 3000 | python3 -c '
import json, sys
r = json.load(sys.stdin)
c, t = r["command_ack"], r["timesync"]
cp50, cp99, tp50, tp99, n = c["p50_us"], c["p99_us"], t["p50_us"], t["p99_us"], c["n"]
print(f"python peer (pymavlink): COMMAND_LONG → COMMAND_ACK p50 {cp50:.0f} µs, p99 {cp99:.0f} µs; TIMESYNC p50 {tp50:.0f} µs, p99 {tp99:.0f} µs ({n} exchanges)")'
fi
