#!/usr/bin/python3
"""Which contexts held a core during a late wake-up, from a tracefs trace of
that core (scripts/trace_stall.sh).

The window is the one cyclictest marked (its latency before the mark of
"hit latency threshold (L > T)"); without a mark, the trace's last 3 ms.
Each stretch between two consecutive events is given to what ran then: the
task switched in, or the interrupt, softirq, timer or IPI entered and not
yet left (nested ones stack). Prints the time per context in the window and
the longest stretches with the events around them; a long stretch with no
event at all is time the trace cannot see (interrupts off, or the virtual
CPU not running).

Usage: trace_stall.py TRACE [CYCLICTEST_OUTPUT]
"""
import collections
import re
import sys

LINE = re.compile(r"^\s*(?P<task>.+?)-(?P<pid>\d+)\s+\[(?P<cpu>\d+)\]\s+\S+\s+(?P<ts>\d+\.\d+):\s+(?P<event>[\w:]+):\s?(?P<rest>.*)$")
MARK = re.compile(r"hit latency threshold \((\d+) > (\d+)\)")

ENTRY_EXIT = {
    "irq_handler_entry": ("irq_handler_exit", lambda r: "irq " + (re.search(r"name=(\S+)", r) or [None, "?"])[1]),
    "softirq_entry": ("softirq_exit", lambda r: "softirq " + (re.search(r"action=(\S+)", r) or [None, "?"])[1]),
    "local_timer_entry": ("local_timer_exit", lambda r: "local timer interrupt"),
    "call_function_entry": ("call_function_exit", lambda r: "function-call IPI"),
    "call_function_single_entry": ("call_function_single_exit", lambda r: "function-call IPI (single)"),
    "reschedule_entry": ("reschedule_exit", lambda r: "reschedule IPI"),
    "irq_work_entry": ("irq_work_exit", lambda r: "irq work"),
    "hrtimer_expire_entry": ("hrtimer_expire_exit", lambda r: "hrtimer " + (re.search(r"function=(\S+)", r) or [None, "?"])[1]),
    "workqueue_execute_start": ("workqueue_execute_end", lambda r: "work " + (re.search(r"function (\S+)", r) or [None, "?"])[1]),
}
EXITS = {v[0] for v in ENTRY_EXIT.values()}


def parse(path):
    events = []
    with open(path, errors="replace") as f:
        for line in f:
            m = LINE.match(line)
            if m:
                events.append((float(m["ts"]), m["task"].strip(), int(m["pid"]), m["event"], m["rest"], line.rstrip()))
    return events


def main():
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    events = parse(sys.argv[1])
    if not events:
        print(f"trace_stall: no events in {sys.argv[1]}")
        return 1
    mark_t, latency_us = None, None
    for ts, _, _, ev, rest, _ in events:
        m = MARK.search(rest)
        if ev == "tracing_mark_write" or m:
            if m:
                mark_t, latency_us = ts, int(m[1])
    if mark_t is None:
        end = events[-1][0]
        start = end - 3e-3
        print(f"trace_stall: no latency mark; the last 3 ms of the trace ({len(events)} events)")
    else:
        end = mark_t
        # cyclictest writes the mark after it woke: the late wake-up began
        # its latency before the mark (less the little it took to write it).
        start = mark_t - latency_us * 1e-6
        print(f"trace_stall: cyclictest woke {latency_us} us late; window {start:.6f}..{end:.6f} s")

    # The context stack at the window's start: replay from the beginning.
    task = "?"
    stack = []
    per = collections.Counter()
    stretches = []
    prev_t, prev_line = None, None
    for ts, tname, pid, ev, rest, line in events:
        if prev_t is not None and ts > start and prev_t < end:
            a, b = max(prev_t, start), min(ts, end)
            ctx = stack[-1] if stack else f"task {task}"
            per[ctx] += b - a
            stretches.append((b - a, ctx, prev_line, line))
        if ev == "sched_switch":
            m = re.search(r"next_comm=(.+?) next_pid=(\d+)", rest)
            if m:
                task = f"{m[1]}-{m[2]}"
        elif ev in ENTRY_EXIT:
            stack.append(ENTRY_EXIT[ev][1](rest))
        elif ev in EXITS and stack:
            stack.pop()
        prev_t, prev_line = ts, line
        if ts > end:
            break
    total = end - start
    print(f"\ntime per context in the window ({total * 1e6:.0f} us):")
    for ctx, t in per.most_common(12):
        print(f"  {t * 1e6:9.1f} us  {100 * t / total:5.1f} %  {ctx}")
    print("\nthe longest stretches between two events:")
    for d, ctx, a, b in sorted(stretches, reverse=True)[:6]:
        print(f"  {d * 1e6:9.1f} us in {ctx}\n      from: {a.strip()}\n        to: {b.strip()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
