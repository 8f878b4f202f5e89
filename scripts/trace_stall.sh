#!/usr/bin/env bash
# What holds the loop's core when even a thread above the loop wakes late.
# Runs the paper example in realtime (control RATE Hz, simulation 1024 Hz)
# with cyclictest beside it on the loop's core at SCHED_FIFO 85 (the loop
# runs at 80), and the kernel's trace of that core (scheduling, interrupts,
# softirqs, timers, IPIs, system calls) in tracefs. The first time
# cyclictest wakes later than THRESHOLD us it stops the trace (-b); the
# trace's last milliseconds before that are kept in runs/trace_stall/ and
# scripts/trace_stall.py says which contexts held the core then.
# Root only (tracefs, SCHED_FIFO). Take it on an idle machine.
# Usage: scripts/trace_stall.sh [THRESHOLD us, default 1000] [RATE, default 4096] [SECONDS, default 30]
#   BENCH_BIN   where the marths binaries are (default build/bin)
set -euo pipefail
cd "$(dirname "$0")/.."
threshold=${1:-1000}
rate=${2:-4096}
secs=${3:-30}
bin=${BENCH_BIN:-build/bin}
core=1  # realtime.controller_cpu and realtime.plant_cpu
out=runs/trace_stall
tr=/sys/kernel/tracing
rm -rf "$out"; mkdir -p "$out"
# A fresh VM may not have tracefs mounted yet.
[ -e "$tr/tracing_on" ] || mount -t tracefs nodev "$tr" 2>/dev/null || true
[ -w "$tr/tracing_on" ] || { echo "trace_stall: $tr is not writable (root, tracefs mounted?)" >&2; exit 2; }
cut -d' ' -f1-3 /proc/loadavg > "$out/load_before.txt"

cpumask=$(cat "$tr/tracing_cpumask")
buffer_kb=$(cut -d" " -f1 "$tr/buffer_size_kb")  # "7 (expanded: 1408)" before first use
reset() {  # tracing off, and tracefs as it was
  echo 0 > "$tr/tracing_on"
  echo 0 > "$tr/events/enable"
  echo > "$tr/trace"
  echo "$cpumask" > "$tr/tracing_cpumask"
  echo "$buffer_kb" > "$tr/buffer_size_kb"
}
reset
trap reset EXIT
printf '%x\n' $((1 << core)) > "$tr/tracing_cpumask"
echo 65536 > "$tr/buffer_size_kb"  # per CPU: some seconds of these events at 4096 Hz
for e in sched/sched_switch sched/sched_wakeup sched/sched_waking sched/sched_migrate_task \
         irq/irq_handler_entry irq/irq_handler_exit irq/softirq_entry irq/softirq_exit \
         irq_vectors/local_timer_entry irq_vectors/local_timer_exit \
         irq_vectors/call_function_entry irq_vectors/call_function_exit \
         irq_vectors/call_function_single_entry irq_vectors/call_function_single_exit \
         irq_vectors/reschedule_entry irq_vectors/reschedule_exit \
         irq_vectors/irq_work_entry irq_vectors/irq_work_exit \
         timer/hrtimer_expire_entry timer/hrtimer_expire_exit \
         raw_syscalls/sys_enter raw_syscalls/sys_exit \
         exceptions/page_fault_user exceptions/page_fault_kernel \
         workqueue/workqueue_execute_start workqueue/workqueue_execute_end rcu/rcu_utilization; do
  [ -e "$tr/events/$e/enable" ] && echo 1 > "$tr/events/$e/enable"
done
echo 1 > "$tr/tracing_on"

cyclictest -m -p 85 -a $core -i 244 -q -b "$threshold" --tracemark > "$out/cyclictest.txt" 2>&1 &
ct=$!
echo "trace_stall: realtime $rate Hz for $secs s, cyclictest beside it breaks at $threshold us" >&2
$bin/marths run deploy/examples/paper-sdof.yaml --out "$out/run" --mode realtime --no-progress \
  --set test.domain_id=92 --set rates.control="$rate" --set rates.simulation=1024 --set test.duration="$secs" \
  > "$out/run.txt" 2>&1 || true
kill -INT $ct 2>/dev/null || true
wait $ct || true
echo 0 > "$tr/tracing_on"
cat "$tr/per_cpu/cpu$core/trace" > "$out/trace_cpu$core.txt"
cut -d' ' -f1-3 /proc/loadavg > "$out/load_after.txt"
if grep -q "tracing_mark_write\|hit latency threshold" "$out/trace_cpu$core.txt" "$out/cyclictest.txt"; then
  echo "trace_stall: cyclictest passed $threshold us; the trace is in $out/trace_cpu$core.txt" >&2
else
  echo "trace_stall: cyclictest never passed $threshold us in $secs s (its trace is the run's last seconds)" >&2
fi
/usr/bin/python3 scripts/trace_stall.py "$out/trace_cpu$core.txt" "$out/cyclictest.txt" || true
