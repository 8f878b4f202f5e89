#!/usr/bin/env bash
# Loop benchmark (issue: the maRTHS loop end to end). In one invocation, on
# this host: the timer's own limit (cyclictest), the DDS loopback round trip
# (ddsperf ping-pong), then the paper example in realtime mode at control
# rates 1024, 2048 and 4096 Hz and once in lockstep. Prints a markdown report
# and keeps every run under runs/bench/.
# Usage: scripts/bench_loop.sh [seconds of the record, default: all of it]
set -euo pipefail
cd "$(dirname "$0")/.."
dur=${1:-0}
out=runs/bench
rm -rf "$out"; mkdir -p "$out"
bin=build/bin
example=deploy/examples/paper-sdof.yaml

cat > "$out/loopback.xml" <<XML
<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>
<Peers><Peer Address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>
XML

echo "bench: cyclictest (SCHED_FIFO 80, CPU 1, 244 us interval, 30 s)" >&2
cyclictest -m -p 80 -a 1 -i 244 -D 30 -q -h 20000 > "$out/cyclictest.txt" 2>&1 || true

for rate in 1000 4096; do
  echo "bench: ddsperf ping-pong at $rate Hz, 20 s" >&2
  CYCLONEDDS_URI="file://$PWD/$out/loopback.xml" ddsperf -D 22 -i 91 pong > "$out/ddsperf_pong_$rate.txt" 2>&1 &
  pong=$!
  sleep 1
  CYCLONEDDS_URI="file://$PWD/$out/loopback.xml" ddsperf -D 20 -i 91 ping ${rate}Hz > "$out/ddsperf_ping_$rate.txt" 2>&1 || true
  wait $pong || true
done

run() {  # name mode control sim
  echo "bench: marths run $2 control $3 Hz sim $4 Hz" >&2
  $bin/marths run "$example" --out "$out/$1" --mode "$2" --no-progress \
    --set test.domain_id=90 --set rates.control=$3 --set rates.simulation=$4 --set test.duration=$dur \
    > "$out/$1.txt" 2>&1 || true
}
run rt1024 realtime 1024 512
run rt2048 realtime 2048 1024
run rt4096 realtime 4096 1024
run lockstep4096 lockstep 4096 1024

/usr/bin/python3 scripts/bench_report.py "$out"
