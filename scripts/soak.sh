#!/usr/bin/env bash
# Soak benchmark: the paper example in realtime mode at the default
# rates (simulation 1024 Hz, control 4096 Hz) for SECONDS (default 600) of
# record, with the recorder. The 53.7-s El Centro record is repeated end to
# end in a csv (in g, 0.01 s) to cover the run. In the same invocation: the
# timer's own limit first (cyclictest, 60 s, the controller's CPU and
# priority), then the run, sampling every service's resident memory (VmRSS)
# every 5 s. Prints a markdown report; everything stays under runs/soak/.
# Usage: scripts/soak.sh [SECONDS] [--set key=value ...]
#   controller.target_late_hold is 1 s here (100 ms by default): a VM's DDS
#   stalls of 40-100 ms would otherwise end the test early, and the soak is
#   about what accumulates (loss, memory, misses), which the report counts.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-600}
shift || true
out=runs/soak
rm -rf "$out"; mkdir -p "$out"
bin=build/bin

/usr/bin/python3 - "$out/long_record.csv" "$secs" <<'PY'
import re, sys, math
# The NGA-West2 El Centro (g, 0.01 s), repeated until the record is long enough.
src = "data/ground_motions/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"
lines = open(src).read().splitlines()
vals = [float(v) for l in lines[4:] for v in l.split()]
n = math.ceil((float(sys.argv[2]) + 1) / (len(vals) * 0.01))
with open(sys.argv[1], "w") as f:
    f.write("time,acc (g)\n")
    for i, a in enumerate(vals * n):
        f.write(f"{i * 0.01:.2f},{a}\n")
PY

echo "soak: cyclictest (SCHED_FIFO 80, CPU 1, 244 us interval, ${CT_SECS:-60} s)" >&2
cyclictest -m -p 80 -a 1 -i 244 -D "${CT_SECS:-60}" -q -h 20000 > "$out/cyclictest.txt" 2>&1 || true

echo "soak: marths run realtime, $secs s" >&2
$bin/marths run deploy/examples/paper-sdof.yaml --out "$out/run" --mode realtime --no-progress \
  --set test.domain_id=92 --set test.duration="$secs" --set ground_motion.file="$PWD/$out/long_record.csv" \
  --set controller.target_late_hold=1s "$@" > "$out/run.txt" 2>&1 &
run=$!
# The sampler on CPU 0: the loop threads run SCHED_FIFO on CPU 1 and would
# starve a shell there.
taskset -c 0 /usr/bin/python3 - "$run" "$out/rss.csv" <<'PY'
import os, sys, time
run, path = int(sys.argv[1]), sys.argv[2]
t0 = time.monotonic()
with open(path, "w") as f:
    f.write("t_s,service,pid,vmrss_kb\n")
    while True:
        try:
            if open(f"/proc/{run}/stat").read().rsplit(")", 1)[1].split()[0] == "Z":
                break  # marths run has exited (a zombie until the script waits)
        except OSError:
            break
        try:
            kids = open(f"/proc/{run}/task/{run}/children").read().split()
        except OSError:
            break
        for k in kids:
            try:
                name = os.path.basename(open(f"/proc/{k}/cmdline", "rb").read().split(b"\0")[0].decode())
                rss = [l.split()[1] for l in open(f"/proc/{k}/status") if l.startswith("VmRSS")][0]
                f.write(f"{time.monotonic() - t0:.0f},{name},{k},{rss}\n")
            except (OSError, IndexError):
                pass
        f.flush()
        time.sleep(5)
PY
wait $run && rc=0 || rc=$?
echo "soak: marths run exited $rc" >&2

/usr/bin/python3 - "$out" "$rc" <<'PY'
import csv, json, os, re, sys
out, rc = sys.argv[1], int(sys.argv[2])
s = json.load(open(os.path.join(out, "run", "summary.json")))
print(f"### Soak: {s['simulated_time_s']:.0f} s realtime, control {s['control_rate_hz']:g} Hz, "
      f"sim {s['sim_rate_hz']:g} Hz (marths run exit {rc}, result {s['result']})\n")
print(f"- steps {s['steps_completed']} of {s['steps_planned']}, wall {s['wall_time_s']:.1f} s, "
      f"RMS error {s['rms_error_pct']:.3f} %")
lost = {t: v.get("requested", 0) for t, v in s["samples_lost"].items()}
print(f"- samples lost (DDS, reader side): {lost}; index gaps: {s['index_gaps']}")
rec = s.get("recorder", {})
if rec:
    print("- recorder (recorded/published): " + ", ".join(
        f"{t} {v.get('recorded')}/{v.get('published')}" for t, v in rec.get("topics", {}).items()))
dm = {t: (v["offered"], v["requested"]) for t, v in s["deadline_missed"].items()}
print(f"- deadline misses (offered, requested): {dm}")
for name, l in s.get("loops", {}).items():
    print(f"- loop {name}: {l.get('cycles')} cycles, {l.get('overruns')} overruns, "
          f"wake-up late p99/max {l.get('wake_late_us', {}).get('p99')}/{l.get('wake_late_us', {}).get('max')} us")
rows = list(csv.DictReader(open(os.path.join(out, "rss.csv"))))
by = {}
for r in rows:
    by.setdefault(r["service"], []).append((int(r["t_s"]), int(r["vmrss_kb"])))
for name, v in sorted(by.items()):
    # Growth after the first minute (start-up, history buffers filling).
    later = [x for x in v if x[0] >= 60] or v
    print(f"- RSS {name}: {v[0][1]} kB at {v[0][0]} s, {later[0][1]} kB at {later[0][0]} s, "
          f"{v[-1][1]} kB at {v[-1][0]} s (growth after 60 s: {v[-1][1] - later[0][1]} kB)")
ct = open(os.path.join(out, "cyclictest.txt")).read()
m = re.findall(r"# (Min|Avg|Max) Latencies: *(\d+)", ct)
print(f"- cyclictest (60 s before the run, same CPU and priority): {dict(m)} us")
PY
