#!/usr/bin/env bash
# Keeps the loops' cores for the loops on a host whose kernel was not booted
# with isolcpus=: moves every thread of every process that may move (all but
# the kernel's per-CPU threads) onto the other cores, or back onto all of
# them. The services' loop threads pin themselves onto their cores
# (realtime.controller_cpu, plant_cpu) and keep every other thread of theirs
# off them (realtime.keep_off_loop_cpus); what is started after `on` inherits
# its parent's cores, so start the test from a shell started after it.
#
# Why: a thread of another program that runs on the loops' core delays the
# loop's wake-up for as long as it keeps that core from taking the timer's
# interrupt. Measured on the 2-core VM: its own agent (PID 1) held the core
# for 1.5 ms at a time (scripts/trace_stall.sh), and the loop at 4096 Hz
# overran 37 % less often with the rest of the machine kept off its core
# (BENCHMARKS.md, "The loop against the machine's own timer").
#
# Usage: scripts/rt_shield.sh on [CPUS, default 1]   e.g. on 1  or  on 2,3
#        scripts/rt_shield.sh off
# Root, to move other users' processes. Prints how many processes moved.
set -euo pipefail
all=$(cat /sys/devices/system/cpu/online)  # e.g. 0-1
case "${1:-}" in
  on)
    loops=${2:-1}
    others=$(/usr/bin/python3 - "$all" "$loops" <<'PY'
import sys
def cpus(text):
    out = set()
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.update(range(int(a), int(b or a) + 1))
    return out
rest = sorted(cpus(sys.argv[1]) - cpus(sys.argv[2]))
if not rest:
    sys.exit(f"rt_shield: no core but {sys.argv[2]} is online ({sys.argv[1]}): nothing to move to")
print(",".join(map(str, rest)))
PY
)
    ;;
  off) others=$all ;;
  *) echo "usage: $0 on [CPUS] | off" >&2; exit 2 ;;
esac
moved=0 stayed=0
for p in /proc/[0-9]*; do
  pid=${p#/proc/}
  if taskset -a -p -c "$others" "$pid" >/dev/null 2>&1; then moved=$((moved + 1)); else stayed=$((stayed + 1)); fi
done
echo "rt_shield: $moved processes now on CPU $others; $stayed could not move (the kernel's per-CPU threads, or gone)"
