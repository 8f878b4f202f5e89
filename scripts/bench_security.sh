#!/usr/bin/env bash
# The cost of DDS Security on the marths loop: the paper example in realtime
# mode at the default rates, alternately without and with --security (every
# service certified, payload encryption as make_security.sh writes it), and
# the loop's latencies from each run's summary.json. Prints a markdown table.
# controller.target_late_hold=60s: on a loaded machine a late Target holds
# instead of stopping the run, so that every run completes and is compared.
# Usage: scripts/bench_security.sh [seconds of record, default 20] [pairs, default 2]
set -euo pipefail
cd "$(dirname "$0")/.."
dur=${1:-20}
pairs=${2:-2}
out=runs/bench_security
rm -rf "$out"; mkdir -p "$out"
scripts/make_security.sh "$out/certs" >/dev/null

for i in $(seq 1 "$pairs"); do
  for mode in plain secure; do
    sec=()
    [ "$mode" = secure ] && sec=(--security "$out/certs")
    echo "bench_security: $mode run $i (${dur} s of record)" >&2
    build/bin/marths run deploy/examples/paper-sdof.yaml --out "$out/$mode$i" --mode realtime --no-progress \
      --set test.domain_id=93 --set test.duration="$dur" --set controller.target_late_hold=60s "${sec[@]}" > "$out/$mode$i.txt" 2>&1 || true
  done
done

/usr/bin/python3 - "$out" "$pairs" <<'PY'
import json, os, sys
out, pairs = sys.argv[1], int(sys.argv[2])
keys = ["controller/DaqSample", "controller/Target", "plant/ActuatorCommand", "numsub/Restoring"]
print("| run | steps | RMS % | " + " | ".join(f"{k} p50 / p99 us" for k in keys) + " | deadline misses |")
print("|---|---|---|" + "---|" * len(keys) + "---|")
for i in range(1, pairs + 1):
    for mode in ("plain", "secure"):
        p = os.path.join(out, f"{mode}{i}", "summary.json")
        if not os.path.exists(p):
            print(f"| {mode} {i} | failed, see {out}/{mode}{i}.txt |")
            continue
        s = json.load(open(p))
        lat = s.get("latency", {})
        cells = [f"{lat[k]['p50_us']:.0f} / {lat[k]['p99_us']:.0f}" if k in lat else "-" for k in keys]
        dm = s.get("deadline_missed", {})
        misses = sum(v.get("requested", 0) for v in dm.values()) if isinstance(dm, dict) else dm
        print(f"| {mode} {i} | {s['steps_completed']}/{s['steps_planned']} | {s['rms_error_pct']:.3f} | "
              + " | ".join(cells) + f" | {misses} |")
PY
