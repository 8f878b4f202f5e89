#!/usr/bin/python3
"""Markdown report of scripts/bench_loop.sh's output folder: each loop rate's
overruns against the timer's own late wake-ups at that period, where each
realtime run's ticks went (the loops' breakdown in summary.json), and the
lockstep round trip against ddsperf's ping-pong."""
import json
import os
import platform
import re
import statistics
import sys

out = sys.argv[1]
PERIOD_US = {2048: 488, 4096: 244, 8192: 122}
IDLE_LOAD = 0.5


def read(path):
    try:
        return open(path).read().strip()
    except OSError:
        return ""


def cyclictest(path):
    """Wake-up lateness from cyclictest's 1-us histogram: count, quantiles, and
    the number of wake-ups later than `period` us (overflows count as late)."""
    if not os.path.exists(path):
        return None
    hist, mx, overflows = {}, None, 0
    for line in open(path):
        m = re.match(r"^(\d+)\s+(\d+)\s*$", line)
        if m:
            hist[int(m.group(1))] = hist.get(int(m.group(1)), 0) + int(m.group(2))
        m = re.search(r"# Max Latencies:\s+(\d+)", line)
        if m:
            mx = int(m.group(1))
        m = re.search(r"# Histogram Overflows:\s+(\d+)", line)
        if m:
            overflows = int(m.group(1))
    n = sum(hist.values()) + overflows
    if n == 0:
        return None

    def q(p):
        acc = 0
        for us in sorted(hist):
            acc += hist[us]
            if acc >= p * n:
                return us
        return mx

    def late(threshold):
        return sum(c for us, c in hist.items() if us > threshold) + overflows

    def skipped(period):
        # cyclictest, like the loop, skips the periods a late wake-up passed
        # over: floor(lateness / period) of them. An overflow (past the
        # histogram) is taken at the maximum.
        return sum(c * (us // period) for us, c in hist.items() if us > period) + overflows * ((mx or 0) // period)

    return {"n": n, "p50": q(0.5), "p99": q(0.99), "max": mx, "late": late, "skipped": skipped}


def ddsperf(path):
    """ddsperf ping prints each second's latency (half the round trip); this
    returns round trips: the median second's p50 and p99, and the worst."""
    if not os.path.exists(path):
        return None
    p50, p99, mx = [], [], []
    for line in open(path):
        m = re.search(r"50% ([\d.]+)us 90% [\d.]+us 99% ([\d.]+)us max ([\d.]+)us", line)
        if m:
            p50.append(2 * float(m.group(1)))
            p99.append(2 * float(m.group(2)))
            mx.append(2 * float(m.group(3)))
    if not p50:
        return None
    return {"p50": statistics.median(p50), "p99": statistics.median(p99), "p99_worst": max(p99),
            "max": max(mx), "seconds": len(p50)}


def summary(name):
    path = f"{out}/{name}/summary.json"
    return json.load(open(path)) if os.path.exists(path) else None


def cpu():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def ratio(a, b):
    if b == 0:
        return "∞" if a > 0 else "1 (both 0)"
    return f"{a / b:.2f}"


before, after = read(f"{out}/load_before.txt"), read(f"{out}/load_after.txt")
busy = read(f"{out}/busy_before.txt")
idle = before and float(before.split()[0]) <= IDLE_LOAD and not busy
if not idle:
    print(f"**NOT IDLE: load average {before or '?'} before"
          + (f", busy: {busy}" if busy else "") + ". Do not conclude from this report.**\n")
print(f"Machine: {cpu()}, {os.cpu_count()} cores, kernel {platform.release()}; run as uid {os.getuid()}. "
      f"Load average before {before or '?'}, after {after or '?'}.\n")
core = read(f"{out}/core.txt") or "1"
shield = read(f"{out}/shield.txt")
print(f"The loops' core (and cyclictest's): CPU {core}; "
      + (f"the rest of the machine kept off it ({shield})" if shield else "the rest of the machine not kept off it")
      + ".\n")

print("Timer alone (cyclictest, SCHED_FIFO 80, the loop's core):\n")
print("| period µs | wake-ups | lateness p50/p99/max µs | later than one period | rate | periods skipped | rate |")
print("|---|---|---|---|---|---|---|")
timer, timer_skipped, timer_hist = {}, {}, {}
for period in (488, 244, 122):
    c = cyclictest(f"{out}/cyclictest_{period}.txt")
    if not c:
        print(f"| {period} | did not run | | | | | |")
        continue
    late, skipped = c["late"](period), c["skipped"](period)
    timer[period], timer_skipped[period], timer_hist[period] = late / c["n"], skipped / c["n"], c
    print(f"| {period} | {c['n']} | {c['p50']}/{c['p99']}/{c['max']} | {late} | {100 * timer[period]:.4f} % "
          f"| {skipped} | {100 * timer_skipped[period]:.4f} % |")

print("\nDDS loopback ping-pong (ddsperf), round trip, median second (worst second):\n")
print("| rate Hz | p50 µs | p99 µs | max µs |")
print("|---|---|---|---|")
ping = {}
for rate in (2048, 4096, 8192):
    d = ddsperf(f"{out}/ddsperf_ping_{rate}.txt")
    if not d:
        print(f"| {rate} | did not run | | |")
        continue
    ping[rate] = d
    print(f"| {rate} | {d['p50']:.0f} | {d['p99']:.0f} ({d['p99_worst']:.0f}) | {d['max']:.0f} |")
d = ddsperf(f"{out}/ddsperf_ping_4096_waitset.txt")
if d:
    ping["4096_waitset"] = d
    print(f"| 4096, waitset | {d['p50']:.0f} | {d['p99']:.0f} ({d['p99_worst']:.0f}) | {d['max']:.0f} |")

print("\nThe loop (paper example, controller and plant SCHED_FIFO 80 on the same core):\n")
print("| run | steps | RMS % | overruns ctl/plant of ticks | overrun rate | ÷ timer's late rate (periods ÷ wake-ups) "
      "| deadline missed offered/requested (Command, DAQ, Target, Restoring) | ctl wake-up late p99/max µs "
      "| cmd→DAQ round trip p50/p99/max µs |")
print("|---|---|---|---|---|---|---|---|---|")
rows = [("rt2048", 2048), ("rt4096", 4096), ("rt4096_shared", 4096), ("rt8192", 8192), ("rt4096_beside", 4096),
        ("lockstep4096", None)]
for name, rate in rows:
    s = summary(name)
    if not s:
        print(f"| {name} | did not run | | | | | | | |")
        continue
    loops = s.get("loops", {})
    ctl, plant = loops.get("controller", {}), loops.get("plant", {})
    ov = f"{ctl.get('overruns', '-')}/{plant.get('overruns', '-')} of {ctl.get('cycles', '-')}"
    rate_txt, vs = "—", "—"
    if rate and ctl.get("cycles"):
        r = ctl["overruns"] / ctl["cycles"]
        rate_txt = f"{100 * r:.4f} %"
        if name.endswith("_beside"):
            c = cyclictest(f"{out}/cyclictest_beside_244.txt")
            if c:
                br = c["late"](244) / c["n"]
                vs = (f"{ratio(r, timer.get(244, 0))} (timer beside at FIFO 85: "
                      f"{100 * br:.4f} %, max {c['max']} µs; ÷ {ratio(r, br)})")
        elif PERIOD_US[rate] in timer:
            vs = ratio(r, timer[PERIOD_US[rate]])
    dm = s.get("deadline_missed", {})
    miss = ", ".join(f"{dm[t]['offered']}/{dm[t]['requested']}" for t in
                     ("ActuatorCommand", "DaqSample", "Target", "Restoring") if t in dm)
    wl = ctl.get("wake_late_us", {})
    lat = s.get("latency", {}).get("controller/DaqSample")
    l3 = f"{lat['p50_us']:.0f}/{lat['p99_us']:.0f}/{lat['max_us']:.0f}" if lat else "-"
    rms = s.get("rms_error_pct")
    print(f"| {name} (control {s['control_rate_hz']:g} Hz, sim {s['sim_rate_hz']:g} Hz) | "
          f"{s['steps_completed']}/{s['steps_planned']} | {'-' if rms is None else f'{rms:.3f}'} | {ov} | "
          f"{rate_txt} | {vs} | {miss} | {wl.get('p99', '-')}/{wl.get('max', '-')} | {l3} |")

print("\nThe loop against the timer in the same units (the controller; one stall of a millisecond skips "
      "several periods but is one late wake-up, and one tick that ran late). *Skipped*: periods skipped per tick, "
      "the loop's overruns against cyclictest's wake-ups' floor(lateness / period). *Late*: ticks that ran past "
      "their deadline against wake-ups later than one period. *Slack*: the timer's wake-ups later than the period "
      "less the loop's median work (exec p50), the lateness at which a typical tick runs past its deadline:\n")
print("| run | periods skipped | rate | ÷ timer's | ticks late | rate | ÷ timer's | exec p50 µs | timer later than "
      "the slack | ÷ that |")
print("|---|---|---|---|---|---|---|---|---|---|")
for name, rate in rows:
    s = summary(name)
    ctl = (s or {}).get("loops", {}).get("controller", {})
    if not rate or not ctl.get("cycles"):
        continue
    period, n = PERIOD_US[rate], ctl["cycles"]
    c = timer_hist.get(period)
    if name.endswith("_beside"):
        c = cyclictest(f"{out}/cyclictest_beside_244.txt") or c
    late_ticks = ctl.get("breakdown", {}).get("overran_ticks")
    exec50 = ctl.get("exec_us", {}).get("p50")
    r_skip = ctl["overruns"] / n
    cells = [f"{ctl['overruns']}", f"{100 * r_skip:.4f} %", ratio(r_skip, c["skipped"](period) / c["n"]) if c else "-"]
    if late_ticks is None:
        cells += ["-", "-", "-"]
    else:
        r_late = late_ticks / n
        cells += [f"{late_ticks}", f"{100 * r_late:.4f} %", ratio(r_late, c["late"](period) / c["n"]) if c else "-"]
    if exec50 is not None and c and late_ticks is not None:
        slack = period - exec50
        t_slack = c["late"](slack) / c["n"]
        cells += [f"{exec50:.0f}", f"{100 * t_slack:.4f} %", ratio(late_ticks / n, t_slack)]
    else:
        cells += ["-", "-", "-"]
    print(f"| {name}{' (timer beside at FIFO 85)' if name.endswith('_beside') else ''} | " + " | ".join(cells) + " |")

print("\nWhere a tick goes (realtime runs; p50/p99/max µs, to 1 µs; read and write are the DDS take and write, "
      "delivery is a sample's DDS source timestamp to its take, so it includes the wait for the reader's tick (the "
      "plant runs half a period after the controller); the slowest tick's work as read+compute+write):\n")
print("| run | loop | wake-up late | read | compute | write | delivery | slowest tick |")
print("|---|---|---|---|---|---|---|---|")


def fig(f):
    return f"{f['p50']:.0f}/{f['p99']:.0f}/{f['max']:.0f}" if f and f.get("count") else "-"


for name, rate in rows:
    s = summary(name)
    if not s or not rate:
        continue
    for loop in ("controller", "plant"):
        b = s.get("loops", {}).get(loop, {}).get("breakdown")
        if not b:
            print(f"| {name} | {loop} | no breakdown | | | | | |")
            continue
        dl = "; ".join(f"{t} {fig(f)}" for t, f in b.get("delivery_us", {}).items()) or "-"
        sl = b.get("slowest_tick_us", {})
        slow = (f"{sl.get('total', 0):.0f} = {sl.get('read', 0):.0f}+{sl.get('compute', 0):.0f}+"
                f"{sl.get('write', 0):.0f}") if sl else "-"
        print(f"| {name} | {loop} | {fig(b.get('wake_late_us'))} | {fig(b.get('read_us'))} | "
              f"{fig(b.get('compute_us'))} | {fig(b.get('write_us'))} | {dl} | {slow} |")

ls = summary("lockstep4096")
lat = ls and ls.get("latency", {}).get("controller/DaqSample")
if lat and 4096 in ping:
    print(f"\nLockstep round trip (command → DAQ through the plant process) p99 {lat['p99_us']:.0f} µs "
          f"÷ ddsperf ping-pong p99 at 4096 Hz {ping[4096]['p99']:.0f} µs = "
          f"{ratio(lat['p99_us'], ping[4096]['p99'])}.")
    if "4096_waitset" in ping:
        print(f"Against ddsperf on waitsets at 4096 Hz (p99 {ping['4096_waitset']['p99']:.0f} µs): "
              f"{ratio(lat['p99_us'], ping['4096_waitset']['p99'])}.")
