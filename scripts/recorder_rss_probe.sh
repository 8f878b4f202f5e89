#!/usr/bin/env bash
# The recorder's memory over a realtime run of the paper example: its RSS at
# 20 s and at 50 s, and the recorded/published counts.
# Usage: scripts/recorder_rss_probe.sh OUT_DIR   (run inside a network namespace of its own)
set -euo pipefail
cd "$(dirname "$0")/.."
out=$1
build/bin/marths run deploy/examples/paper-sdof.yaml --out "$out" --mode realtime \
  --set controller.target_late_hold=60s --no-progress > "$out.log" 2>&1 &
sleep 20
pid=$(pgrep -f "marths-recorder.*$out" | head -1)
a=$(awk '/VmRSS/{print $2}' /proc/"$pid"/status)
sleep 30
b=$(awk '/VmRSS/{print $2}' /proc/"$pid"/status)
wait || true
echo "recorder RSS at 20 s: $a kB, at 50 s: $b kB, growth $((b - a)) kB over 30 s"
tail -1 "$out.log"
