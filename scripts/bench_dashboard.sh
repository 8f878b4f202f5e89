#!/usr/bin/env bash
# What the operator station costs the loop: the paper example in realtime
# at control 2048 Hz (simulation 1024 Hz) for SECONDS of record, once without
# and once with `marths run --dashboard` open in headless Chromium, in one
# invocation. Prints a markdown table: the controller's wake-up lateness
# p99/max, overruns and the RMS error of each run side by side, and the
# dashboard process's own CPU (utime+stime from /proc/PID/stat) and memory
# (VmRSS, VmHWM from /proc/PID/status), sampled every second over the run.
# The 53.7-s El Centro record is repeated end to end to cover the run (as
# scripts/soak.sh does); controller.target_late_hold is 1 s, as there, so
# that a stall of a VM's DDS does not end a long run early.
# The browser and the sampler run on CPU 0: the loop threads run SCHED_FIFO
# on CPU 1 (realtime.controller_cpu). The load average is read before and
# after; a report taken on a busy machine says so in its first line.
# Usage: scripts/bench_dashboard.sh [SECONDS, default 600]
#   BENCH_BIN   where the marths binaries are (default build/bin)
#   BENCH_DOMAIN  the DDS domain of both runs (default 89)
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-600}
bin=${BENCH_BIN:-build/bin}
domain=${BENCH_DOMAIN:-89}
out=runs/bench_dashboard
rm -rf "$out"; mkdir -p "$out"
example=deploy/examples/paper-sdof.yaml

busy() {  # other processes using CPU now: the reason a report is not idle
  ps -eo pcpu=,pid=,comm= --sort=-pcpu | awk -v self=$$ '$1 > 5 && $2 != self && $3 != "ps" {print $3 " " $1 "%"}' | head -5 | paste -sd, -
}
cut -d' ' -f1-3 /proc/loadavg > "$out/load_before.txt"
busy > "$out/busy_before.txt" || true

/usr/bin/python3 - "$out/long_record.csv" "$secs" <<'PY'
import math, sys
# The NGA-West2 El Centro (g, 0.01 s), repeated until the record is long enough.
lines = open("data/ground_motions/RSN6_IMPVALL.I_I-ELC180-hor1.AT2").read().splitlines()
vals = [float(v) for l in lines[4:] for v in l.split()]
n = math.ceil((float(sys.argv[2]) + 1) / (len(vals) * 0.01))
with open(sys.argv[1], "w") as f:
    f.write("time,acc (g)\n")
    for i, a in enumerate(vals * n):
        f.write(f"{i * 0.01:.2f},{a}\n")
PY

run() {  # name [extra options]
  local name=$1; shift
  $bin/marths run "$example" --out "$out/$name" --mode realtime --no-progress \
    --set test.domain_id="$domain" --set rates.control=2048 --set rates.simulation=1024 --set test.duration="$secs" \
    --set ground_motion.file="$PWD/$out/long_record.csv" --set controller.target_late_hold=1s "$@" \
    > "$out/$name.txt" 2>&1
}

echo "bench_dashboard: realtime 2048 Hz without the dashboard, $secs s" >&2
run plain || true

port=$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
echo "bench_dashboard: realtime 2048 Hz with the dashboard on port $port open in headless Chromium, $secs s" >&2
run dashboard --dashboard "$port" &
runpid=$!
taskset -c 0 /usr/bin/python3 - "$runpid" "$port" "$out/dashboard_proc.csv" "$out/page.json" <<'PY' || true
"""Opens the page in headless Chromium once it answers and keeps it open
while the run lasts; samples the dashboard process (`marths dashboard`,
started by `marths run --dashboard`) every second."""
import json, os, sys, time
run, port, path, page = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
tick = os.sysconf("SC_CLK_TCK")


def alive(pid):
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def dashboard_pid():
    """The `marths dashboard` under the run (the run is a subshell's child)."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                parent[int(d)] = int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    for pid in parent:
        p, depth = pid, 0
        while p in parent and p != run and depth < 8:
            p, depth = parent[p], depth + 1
        if p != run or pid == run:
            continue
        try:
            argv = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
        except OSError:
            continue
        if len(argv) > 1 and argv[1] == b"dashboard":
            return pid
    return None


def sample(pid):
    stat = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    cpu_s = (int(stat[11]) + int(stat[12])) / tick  # utime, stime
    status = dict(l.split(":", 1) for l in open(f"/proc/{pid}/status") if ":" in l)
    kb = lambda k: int(status[k].split()[0]) if k in status else 0
    return cpu_s, kb("VmRSS"), kb("VmHWM"), int(status.get("Threads", "0"))


pid = None
while pid is None and alive(run):
    pid = dashboard_pid()
    time.sleep(0.2)
if pid is None:
    sys.exit("bench_dashboard: no dashboard process beside the run")

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
o = webdriver.ChromeOptions()
o.binary_location = "/usr/bin/chromium"
for a in ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,1500"]:
    o.add_argument(a)
driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)
updates = {"first": None, "last": None}
try:
    end = time.monotonic() + 30
    while True:
        try:
            driver.get(f"http://127.0.0.1:{port}/")
            break
        except Exception:
            if time.monotonic() > end or not alive(run):
                raise
            time.sleep(0.3)
    t0 = time.monotonic()
    with open(path, "w") as f:
        f.write("t_s,cpu_s,vmrss_kb,vmhwm_kb,threads,page_updates\n")
        while alive(run) and alive(pid):
            try:
                cpu_s, rss, hwm, threads = sample(pid)
            except (OSError, ValueError):
                break
            try:
                n = driver.execute_script("return window.marths ? window.marths.updates : 0")
            except Exception:
                n = -1
            t = time.monotonic() - t0
            if n > 0 and updates["first"] is None:
                updates["first"] = (t, n)
            if n > 0:
                updates["last"] = (t, n)
            f.write(f"{t:.1f},{cpu_s:.2f},{rss},{hwm},{threads},{n}\n")
            f.flush()
            time.sleep(1.0)
finally:
    driver.quit()
    json.dump(updates, open(page, "w"))
PY
wait $runpid || true

cut -d' ' -f1-3 /proc/loadavg > "$out/load_after.txt"
busy > "$out/busy_after.txt" || true

/usr/bin/python3 - "$out" <<'PY'
import csv, json, os, sys
out = sys.argv[1]
read = lambda p: open(p).read().strip() if os.path.exists(p) else ""
before, after, busy = read(f"{out}/load_before.txt"), read(f"{out}/load_after.txt"), read(f"{out}/busy_before.txt")
if not before or float(before.split()[0]) > 0.5 or busy:
    print(f"**NOT IDLE: load average {before or '?'} before" + (f", busy: {busy}" if busy else "")
          + ". Do not conclude from this report.**\n")
print(f"Load average before {before or '?'}, after {after or '?'}.\n")
print("| run | steps | RMS % | ctl wake-up late p99 / max µs | ctl overruns of ticks | plant overruns |")
print("|---|---|---|---|---|---|")
for name in ("plain", "dashboard"):
    p = f"{out}/{name}/summary.json"
    if not os.path.exists(p):
        print(f"| {name} | failed, see {out}/{name}.txt | | | | |")
        continue
    s = json.load(open(p))
    ctl, plant = s.get("loops", {}).get("controller", {}), s.get("loops", {}).get("plant", {})
    wl = ctl.get("wake_late_us", {})
    rms = s.get("rms_error_pct")
    print(f"| {'with the dashboard open' if name == 'dashboard' else 'without'} | "
          f"{s['steps_completed']}/{s['steps_planned']} | {'-' if rms is None else f'{rms:.3f}'} | "
          f"{wl.get('p99', '-')} / {wl.get('max', '-')} | {ctl.get('overruns', '-')} of {ctl.get('cycles', '-')} | "
          f"{plant.get('overruns', '-')} |")
rows = list(csv.DictReader(open(f"{out}/dashboard_proc.csv"))) if os.path.exists(f"{out}/dashboard_proc.csv") else []
if len(rows) < 2:
    print("\nThe dashboard process was not sampled (see the run's output).")
    sys.exit(0)
t = [float(r["t_s"]) for r in rows]
cpu = [float(r["cpu_s"]) for r in rows]
rss = [int(r["vmrss_kb"]) for r in rows]
mean = 100 * (cpu[-1] - cpu[0]) / (t[-1] - t[0])
worst, j = 0.0, 0
for i in range(len(rows)):  # the busiest 10 s
    while t[i] - t[j] > 10.0:
        j += 1
    if t[i] - t[j] >= 5.0:
        worst = max(worst, 100 * (cpu[i] - cpu[j]) / (t[i] - t[j]))
first10 = [r for r, x in zip(rss, t) if x <= 10.0] or rss[:1]
page = json.load(open(f"{out}/page.json")) if os.path.exists(f"{out}/page.json") else {}
rate = "-"
if page.get("first") and page.get("last") and page["last"][0] > page["first"][0]:
    rate = f"{(page['last'][1] - page['first'][1]) / (page['last'][0] - page['first'][0]):.1f}"
print(f"\nThe dashboard process over {t[-1] - t[0]:.0f} s with the page open ({len(rows)} samples, "
      f"page updates a second: {rate}):\n")
print("| CPU mean % of one core | CPU busiest 10 s % | VmRSS first 10 s / last / max kB | VmHWM kB | threads |")
print("|---|---|---|---|---|")
print(f"| {mean:.2f} | {worst:.2f} | {max(first10)} / {rss[-1]} / {max(rss)} | {rows[-1]['vmhwm_kb']} | "
      f"{rows[-1]['threads']} |")
PY
