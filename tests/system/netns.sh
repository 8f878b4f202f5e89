#!/usr/bin/env bash
# Three test hosts on this machine as network namespaces, joined by veth
# links to a bridge that lives in a fourth namespace; every address exists
# only inside the namespaces.
#   site 10.211.0.1  (the remote numerical site)
#   lab  10.211.0.2  (controller and plant)
#   ops  10.211.0.3  (supervisor, recorder, monitor)
# Usage: netns.sh up DIR | down | delay DELAY_MS JITTER_MS LOSS_PCT
# `up` writes one Cyclone DDS configuration per host into DIR (unicast
# discovery to the other two hosts, no multicast: the WAN profile).
set -euo pipefail
P=${MARTHS_NETNS_PREFIX:-mr}
hosts=(site lab ops)
declare -A addr=([site]=10.211.0.1 [lab]=10.211.0.2 [ops]=10.211.0.3)

down() {
  for h in "${hosts[@]}" net; do
    ip netns pids "$P-$h" 2>/dev/null | xargs -r kill -9 2>/dev/null || true
    ip netns del "$P-$h" 2>/dev/null || true
  done
}

up() {
  local dir=$1
  down
  mkdir -p "$dir"
  ip netns add "$P-net"
  ip -n "$P-net" link add br0 type bridge
  ip -n "$P-net" link set br0 up
  for h in "${hosts[@]}"; do
    ip netns add "$P-$h"
    ip -n "$P-$h" link set lo up
    ip -n "$P-$h" link add eth0 type veth peer name "v-$h" netns "$P-net"
    ip -n "$P-$h" addr add "${addr[$h]}/24" dev eth0
    ip -n "$P-$h" link set eth0 up
    ip -n "$P-net" link set "v-$h" master br0 up
    peers=""
    for o in "${hosts[@]}"; do peers+="<Peer Address=\"${addr[$o]}\"/>"; done
    cat > "$dir/$h.xml" <<XML
<CycloneDDS><Domain id="any">
  <General><Interfaces><NetworkInterface address="${addr[$h]}"/></Interfaces>
    <AllowMulticast>false</AllowMulticast></General>
  <Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
    <Peers>$peers</Peers></Discovery>
  <Internal><SocketReceiveBufferSize min="8MB"/></Internal>
</Domain></CycloneDDS>
XML
  done
}

# Delay (FIFO, with jitter) and loss on the site's link, both directions,
# with iptables inside the site namespace and netdelay on its queue.
delay() {
  local d=$1 j=$2 loss=$3 bin=$4
  ip netns exec "$P-site" iptables -A INPUT -i eth0 -p udp -m statistic --mode random \
    --probability "$(awk "BEGIN{print $loss/100}")" -j DROP
  ip netns exec "$P-site" iptables -A INPUT -i eth0 -p udp -j NFQUEUE --queue-num 7
  ip netns exec "$P-site" iptables -A OUTPUT -o eth0 -p udp -j NFQUEUE --queue-num 8
  ip netns exec "$P-site" "$bin" --queue 7 --delay-ms "$d" --jitter-ms "$j" --seed 7 &
  ip netns exec "$P-site" "$bin" --queue 8 --delay-ms "$d" --jitter-ms "$j" --seed 8 &
  sleep 0.5
}

case ${1:-} in
  up) up "${2:?DIR}" ;;
  down) down ;;
  delay) delay "${2:?}" "${3:?}" "${4:?}" "${5:?netdelay binary}" ;;
  *) echo "usage: $0 up DIR | down | delay MS JITTER_MS LOSS_PCT NETDELAY" >&2; exit 2 ;;
esac
