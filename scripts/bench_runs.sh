#!/usr/bin/env bash
# Repeated whole-record realtime runs: does every one complete, and how do
# its overruns and deadline misses compare? The paper example at a control
# rate (default 4096 Hz, simulation 1024 Hz), N times in a row, then a table
# per run: result, steps, RMS, the controller's overruns (periods skipped) and
# ticks late, and each loop topic's deadline misses (offered/requested) against
# the overruns of the loop that writes it. The load average is read before and
# after; a report taken on a busy machine says so in its first line. Runs are
# kept under runs/bench_runs/.
# Usage: scripts/bench_runs.sh [N, default 10] [control rate Hz, default 4096]
#   BENCH_SHIELD  1: the rest of the machine kept off the loops' core (CPU 1)
#                 for the whole invocation (scripts/rt_shield.sh)
#   BENCH_BIN     where the marths binaries are (default build/bin)
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-10}
rate=${2:-4096}
out=runs/bench_runs
bin=${BENCH_BIN:-build/bin}
rm -rf "$out"; mkdir -p "$out"
cut -d' ' -f1-3 /proc/loadavg > "$out/load_before.txt"
if [ "${BENCH_SHIELD:-0}" = 1 ]; then
  scripts/rt_shield.sh on 1 > "$out/shield.txt"
  trap 'scripts/rt_shield.sh off >/dev/null' EXIT
fi
for i in $(seq 1 "$n"); do
  echo "bench_runs: run $i of $n, realtime control $rate Hz" >&2
  "$bin/marths" run deploy/examples/paper-sdof.yaml --out "$out/run$i" --mode realtime --no-progress \
    --set test.domain_id=94 --set rates.control="$rate" > "$out/run$i.txt" 2>&1 || true
done
cut -d' ' -f1-3 /proc/loadavg > "$out/load_after.txt"

/usr/bin/python3 - "$out" "$n" <<'PY'
import json, os, sys
out, n = sys.argv[1], int(sys.argv[2])
before, after = (open(os.path.join(out, f)).read().strip() for f in ("load_before.txt", "load_after.txt"))
if float(before.split()[0]) > 0.5:
    print(f"**NOT IDLE: load average {before} before. Do not conclude from this report.**\n")
shield = os.path.join(out, "shield.txt")
print(f"Load average before {before}, after {after}; "
      + ("the rest of the machine kept off the loops' core" if os.path.exists(shield) else "not shielded") + ".\n")
topics = ("ActuatorCommand", "DaqSample", "Target", "Restoring")
# Each topic against the loop that writes it (numsub's Target keeps the
# controller's pace, so against the controller's).
writer = {"ActuatorCommand": "controller", "DaqSample": "plant", "Target": "controller", "Restoring": "controller"}
print("| run | result | steps | RMS % | ctl overruns (periods) / ticks late of ticks | plant overruns | "
      + " | ".join(f"{t} missed off/req" for t in topics) + " | misses ≤ the writer's overruns |")
print("|---|---|---|---|---|---|" + "---|" * len(topics) + "---|")
done = 0
for i in range(1, n + 1):
    p = os.path.join(out, f"run{i}", "summary.json")
    if not os.path.exists(p):
        print(f"| {i} | no summary (see {out}/run{i}.txt) |")
        continue
    s = json.load(open(p))
    done += s["result"] == "completed"
    ctl = s.get("loops", {}).get("controller", {})
    late = ctl.get("breakdown", {}).get("overran_ticks", "-")
    dm = s.get("deadline_missed", {})
    overruns = {loop: s.get("loops", {}).get(loop, {}).get("overruns", 0) for loop in ("controller", "plant")}
    over = [t for t in topics if t in dm and max(dm[t]["offered"], dm[t]["requested"]) > overruns[writer[t]]]
    print(f"| {i} | {s['result']} | {s['steps_completed']}/{s['steps_planned']} | {s.get('rms_error_pct') or 0:.3f} | "
          f"{ctl.get('overruns', '-')} / {late} of {ctl.get('cycles', '-')} | {overruns['plant']} | "
          + " | ".join(f"{dm[t]['offered']}/{dm[t]['requested']}" if t in dm else "-" for t in topics)
          + f" | {'yes' if not over else 'no: ' + ', '.join(over)} |")
print(f"\n{done} of {n} runs completed.")
PY
