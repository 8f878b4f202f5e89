#!/usr/bin/env bash
# The cost of the UDP hop to a real-time target: the command -> scan round
# trip through marths-rig (lockstep: it answers each command at once, so the
# figure is the hop plus one emulator step; realtime: its own clock, so the
# figure includes the wait for its next tick, the plant sending half a period
# after it, as the plant node does) against a bare UDP echo on the
# same machine, in one invocation, at 2048 and 4096 Hz. Pinned to CPU 1 at
# SCHED_FIFO 80 where allowed (as the plant). Prints one line per run.
# Usage: scripts/bench_udp.sh [round trips per run, default 20000]
set -euo pipefail
cd "$(dirname "$0")/.."
count=${1:-20000}
out=runs/bench_udp
rm -rf "$out"; mkdir -p "$out"
bin=build/bin
example=deploy/examples/paper-sdof-udp.yaml
port=25490

stop() { kill -TERM "$1" 2>/dev/null || true; wait "$1" 2>/dev/null || true; }

for rate in 2048 4096; do
  "$bin/bench_udp" echo --port "$port" > "$out/echo_$rate.log" 2>&1 &
  echo_pid=$!
  sleep 0.3
  "$bin/bench_udp" ping --target "127.0.0.1:$port" --local-port $((port + 1)) --rate "$rate" --count "$count" \
    | tee "$out/bare_$rate.txt"
  stop "$echo_pid"
  for mode in lockstep realtime; do
    "$bin/marths-rig" --test "$example" --mode "$mode" --set "rates.control=$rate" \
      --set "plant.udp.target=127.0.0.1:$port" --set "plant.udp.local_port=$((port + 1))" \
      > "$out/rig_${mode}_$rate.log" 2>&1 &
    rig_pid=$!
    sleep 0.3
    stream=()
    [ "$mode" = realtime ] && stream=(--stream)
    printf '%s: ' "$mode" | tee "$out/rig_${mode}_$rate.txt"
    "$bin/bench_udp" ping --rig "${stream[@]}" --target "127.0.0.1:$port" --local-port $((port + 1)) --rate "$rate" \
      --count "$count" | tee -a "$out/rig_${mode}_$rate.txt"
    stop "$rig_pid"
  done
done
echo "bench_udp: logs in $out"
