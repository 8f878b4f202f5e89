#!/usr/bin/python3
"""Markdown report of scripts/bench_loop.sh's output folder."""
import json
import os
import platform
import re
import subprocess
import sys

out = sys.argv[1]


def cyclictest(path):
    hist, mx = {}, None
    for line in open(path):
        m = re.match(r"^(\d+)\s+(\d+)", line)
        if m:
            hist[int(m.group(1))] = int(m.group(2))
        m = re.search(r"# Max Latencies:\s+(\d+)", line)
        if m:
            mx = int(m.group(1))
    n = sum(hist.values())
    if n == 0:
        return None

    def q(p):
        acc = 0
        for us in sorted(hist):
            acc += hist[us]
            if acc >= p * n:
                return us
        return max(hist)

    return {"n": n, "p50": q(0.5), "p99": q(0.99), "max": mx}


def ddsperf(path):
    # ddsperf prints half of the round trip; report the round trip.
    p50, p99, mx = [], [], []
    for line in open(path):
        m = re.search(r"50% ([\d.]+)us 90% [\d.]+us 99% ([\d.]+)us max ([\d.]+)us", line)
        if m:
            p50.append(float(m.group(1)))
            p99.append(float(m.group(2)))
            mx.append(float(m.group(3)))
    if not p50:
        return None
    p50.sort()
    return {"p50": 2 * p50[len(p50) // 2], "p99": 2 * max(p99), "max": 2 * max(mx), "seconds": len(p50)}


def cpu():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


print(f"Machine: {cpu()}, {os.cpu_count()} cores, kernel {platform.release()}; "
      f"run as uid {os.getuid()}.\n")
c = cyclictest(f"{out}/cyclictest.txt")
if c:
    print(f"- cyclictest (SCHED_FIFO 80, CPU 1, 244 us interval, {c['n']} wake-ups): "
          f"lateness p50 {c['p50']} us, p99 {c['p99']} us, max {c['max']} us")
for rate in (1000, 4096):
    d = ddsperf(f"{out}/ddsperf_ping_{rate}.txt")
    if d:
        print(f"- ddsperf ping-pong at {rate} Hz, loopback, round trip: p50 {d['p50']:.0f} us, "
              f"p99 (worst second) {d['p99']:.0f} us, max {d['max']:.0f} us")
print()
print("| run | steps | RMS % | J1 ms | overruns (ctl/plant) | deadline missed offered/requested: Command, DAQ, Target, Restoring "
      "| ctl wake-up late p99/max us | cmd->DAQ round trip p50/p99/max us | Restoring->Target p50/p99/max us |")
print("|---|---|---|---|---|---|---|---|---|")
for name in ("rt1024", "rt2048", "rt4096", "lockstep4096"):
    path = f"{out}/{name}/summary.json"
    if not os.path.exists(path):
        print(f"| {name} | did not run | | | | | | | |")
        continue
    s = json.load(open(path))
    dm = s["deadline_missed"]
    miss = ", ".join(f"{dm[t]['offered']}/{dm[t]['requested']}" for t in
                     ("ActuatorCommand", "DaqSample", "Target", "Restoring") if t in dm)
    loops = s.get("loops", {})
    ov = "/".join(str(loops[k]["overruns"]) if k in loops else "-" for k in ("controller", "plant"))
    wl = loops.get("controller", {}).get("wake_late_us", {})
    lat = s.get("latency", {})

    def l3(key):
        v = lat.get(key)
        return f"{v['p50_us']:.0f}/{v['p99_us']:.0f}/{v['max_us']:.0f}" if v else "-"

    rms = s["rms_error_pct"]
    j1 = s["j1_delay_ms"]
    print(f"| {name} (control {s['control_rate_hz']:g} Hz, sim {s['sim_rate_hz']:g} Hz) | "
          f"{s['steps_completed']}/{s['steps_planned']} | {rms if rms is None else f'{rms:.3f}'} | "
          f"{j1 if j1 is None else f'{j1:.2f}'} | {ov} | {miss} | "
          f"{wl.get('p99', '-')}/{wl.get('max', '-')} | {l3('controller/DaqSample')} | {l3('controller/Target')} |")
