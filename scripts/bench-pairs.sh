#!/bin/bash
# Paired bench runs of two tether binaries, alternated round by round on the same machine, as
# the code-health issue (#28) compared e7e4fd2 with its result:
#   scripts/bench-pairs.sh OLD_BINARY NEW_BINARY [ROUNDS]
# One JSON line per round and binary: plant steps/s; linear, model-based, sliding-mode PID,
# allocation and EKF-predict ns; pilot input→command p50/p99 and tick lateness p99 µs; Zenoh and
# MAVLink round trips p50/p99 µs (each against `tether sim` of the same binary on loopback).
set -euo pipefail
old=$1 new=$2 rounds=${3:-3}
for round in $(seq "$rounds"); do
  for which in old new; do
    b=${!which}
    plant=$($b bench plant --json --runs 5 | python3 -c 'import json,sys; print(json.load(sys.stdin)["plant_steps_per_s"])')
    ctl=$($b bench controller --json --runs 5 | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["linear_step_ns"], d["model_based_step_ns"], d["sliding_mode_step_ns"], d["allocation_ns"], d["ekf_predict_ns"])')
    pilot=$($b bench pilot --json --seconds 8 | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["input_to_command"]["p50_us"], d["input_to_command"]["p99_us"], d["tick_jitter"]["p99_us"])')
    $b sim --zenoh --vehicle-id pairs --listen tcp/127.0.0.1:7461 > /dev/null 2>&1 & sim=$!
    sleep 2
    zen=$($b bench link --link zenoh:pairs --zenoh-connect tcp/127.0.0.1:7461 --exchanges 1500 --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["round_trip"]["p50_us"], d["round_trip"]["p99_us"])')
    kill "$sim"; wait "$sim" 2>/dev/null || true
    $b sim --mavlink udpin:127.0.0.1:14661 > /dev/null 2>&1 & sim=$!
    sleep 1
    mav=$($b bench link --link mavlink:udpout:127.0.0.1:14661 --exchanges 1000 --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["round_trip"]["p50_us"], d["round_trip"]["p99_us"])')
    kill "$sim"; wait "$sim" 2>/dev/null || true
    echo "{\"round\":$round,\"bin\":\"$which\",\"plant\":\"$plant\",\"controller\":\"$ctl\",\"pilot\":\"$pilot\",\"zenoh\":\"$zen\",\"mavlink\":\"$mav\"}"
  done
done
