#!/usr/bin/env bash
# Loop benchmark: how often the loop misses against how often the machine's
# own timer does, in one invocation on this host.
#   1. cyclictest alone on the controller's core at each loop period
#      (488, 244, 122 us): the rate of wake-ups later than one period;
#   2. ddsperf ping-pong on loopback at 2048, 4096 and 8192 Hz (and at 4096
#      Hz with waitsets, the loops' way of waiting);
#   3. the paper example in realtime at control 2048, 4096 and 8192 Hz
#      (simulation 1024 Hz), at 4096 Hz once more with the services' other
#      threads allowed on the loops' core (realtime.keep_off_loop_cpus false),
#      and once in lockstep at 4096 Hz;
#   4. the 4096 Hz run again with cyclictest beside it on the same core at a
#      higher priority (what the loop makes the kernel do to a thread above it).
# The report also says where each realtime run's ticks went (the loops' breakdown
# in summary.json: wake-up, read, compute, write, delivery per topic).
# The load average is read before and after; a report taken on a busy machine
# says so in its first line. Every run is kept under runs/bench/.
# Usage: scripts/bench_loop.sh [seconds of the record, default: all of it]
#   BENCH_TIMER_S   seconds of each cyclictest alone (default 30)
#   BENCH_PING_S    seconds of each ddsperf ping (default 20)
#   BENCH_BIN       where the marths binaries are (default build/bin)
#   BENCH_CORE      the loops' core (realtime.controller_cpu and plant_cpu, default 1)
#   BENCH_OUT       where the runs go (default runs/bench)
#   BENCH_SHIELD    1: the rest of the machine kept off the loops' core for the
#                   whole invocation (scripts/rt_shield.sh on CORE, off at the end)
set -euo pipefail
cd "$(dirname "$0")/.."
dur=${1:-0}
timer_s=${BENCH_TIMER_S:-30}
ping_s=${BENCH_PING_S:-20}
out=${BENCH_OUT:-runs/bench}
rm -rf "$out"; mkdir -p "$out"
bin=${BENCH_BIN:-build/bin}
example=deploy/examples/paper-sdof.yaml
core=${BENCH_CORE:-1}   # the controller's and the plant's core

busy() {  # other processes using CPU now: the reason a report is not idle
  ps -eo pcpu=,pid=,comm= --sort=-pcpu | awk -v self=$$ '$1 > 5 && $2 != self && $3 != "ps" {print $3 " " $1 "%"}' | head -5 | paste -sd, -
}
cut -d' ' -f1-3 /proc/loadavg > "$out/load_before.txt"
busy > "$out/busy_before.txt" || true
echo "$core" > "$out/core.txt"
if [ "${BENCH_SHIELD:-0}" = 1 ]; then
  scripts/rt_shield.sh on "$core" > "$out/shield.txt"
  trap 'scripts/rt_shield.sh off >/dev/null' EXIT
fi

cat > "$out/loopback.xml" <<XML
<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>
<Peers><Peer Address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>
XML

# -h: a histogram in 1-us bins up to 100 ms, so that wake-ups later than one
# period can be counted, not only the maximum.
for period in 488 244 122; do
  echo "bench: cyclictest alone (SCHED_FIFO 80, CPU $core, $period us interval, $timer_s s)" >&2
  cyclictest -m -p 80 -a $core -i $period -D "$timer_s" -q -h 100000 > "$out/cyclictest_$period.txt" 2>&1 || true
done

for rate in 2048 4096 8192; do
  echo "bench: ddsperf ping-pong at $rate Hz, $ping_s s" >&2
  CYCLONEDDS_URI="file://$PWD/$out/loopback.xml" ddsperf -D $((ping_s + 2)) -i 91 pong > "$out/ddsperf_pong_$rate.txt" 2>&1 &
  pong=$!
  sleep 1
  CYCLONEDDS_URI="file://$PWD/$out/loopback.xml" ddsperf -D "$ping_s" -i 91 ping ${rate}Hz > "$out/ddsperf_ping_$rate.txt" 2>&1 || true
  wait $pong || true
done

# The same at 4096 Hz with both ends on a waitset, as the loops wait
# (ddsperf's default is a listener, called on Cyclone's receive thread).
echo "bench: ddsperf ping-pong at 4096 Hz, waitset, $ping_s s" >&2
CYCLONEDDS_URI="file://$PWD/$out/loopback.xml" ddsperf -D $((ping_s + 2)) -i 91 pong waitset > "$out/ddsperf_pong_4096_waitset.txt" 2>&1 &
pong=$!
sleep 1
CYCLONEDDS_URI="file://$PWD/$out/loopback.xml" ddsperf -D "$ping_s" -i 91 ping 4096Hz waitset > "$out/ddsperf_ping_4096_waitset.txt" 2>&1 || true
wait $pong || true

run() {  # name mode control sim [more marths run options]
  local name=$1 mode=$2 control=$3 sim=$4
  shift 4
  echo "bench: marths run $mode control $control Hz sim $sim Hz $*" >&2
  $bin/marths run "$example" --out "$out/$name" --mode "$mode" --no-progress \
    --set test.domain_id=90 --set realtime.controller_cpu=$core --set realtime.plant_cpu=$core \
    --set rates.control=$control --set rates.simulation=$sim --set test.duration=$dur "$@" \
    > "$out/$name.txt" 2>&1 || true
}
run rt2048 realtime 2048 1024
run rt4096 realtime 4096 1024
# The same with the other threads free to run on the loops' core, as before
# realtime.keep_off_loop_cpus: what keeping them off gives.
run rt4096_shared realtime 4096 1024 --set realtime.keep_off_loop_cpus=false
run rt8192 realtime 8192 1024
run lockstep4096 lockstep 4096 1024

# cyclictest above the loop (SCHED_FIFO 85 against the loop's 80), for the
# length of the run; SIGINT makes it print its histogram.
echo "bench: marths run realtime 4096 Hz with cyclictest beside it (SCHED_FIFO 85, CPU $core)" >&2
cyclictest -m -p 85 -a $core -i 244 -q -h 100000 > "$out/cyclictest_beside_244.txt" 2>&1 &
ct=$!
run rt4096_beside realtime 4096 1024
kill -INT $ct 2>/dev/null || true
wait $ct || true

cut -d' ' -f1-3 /proc/loadavg > "$out/load_after.txt"
busy > "$out/busy_after.txt" || true
/usr/bin/python3 scripts/bench_report.py "$out"
