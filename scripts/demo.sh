#!/usr/bin/env bash
# Sets up marths and runs the paper's example on this host over DDS on
# loopback. Extra arguments go to `marths run` (e.g. --mode realtime).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
out=${MARTHS_DEMO_OUT:-runs/paper-sdof}
build/bin/marths run deploy/examples/paper-sdof.yaml --out "$out" "$@"
echo
echo "summary: $out/summary.json   per-step record: $out/timeseries.csv"
