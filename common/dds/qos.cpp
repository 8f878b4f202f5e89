#include "common/dds/qos.hpp"

#include <cmath>

#include <fmt/format.h>

namespace marths::qos {
namespace {

void set_partition(dds::Qos& q, const std::string& partition) {
  if (partition.empty()) return;
  const char* parts[1] = {partition.c_str()};
  dds_qset_partition(q.get(), 1, parts);
}

dds_duration_t seconds(double s) { return static_cast<dds_duration_t>(std::llround(s * 1e9)); }

}  // namespace

dds::Qos loop_topic(const LoopTopic& p) {
  dds::Qos q;
  // A keep-last writer never blocks, so max_blocking_time only bounds the
  // case of full resource limits; keep it short for the real-time writer.
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_MSECS(1));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, p.depth);
  // Transient-local: a reader that matches a moment after the writer's first
  // sample (discovery is not symmetric in time) still gets it from history.
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  if (p.deadline_factor > 0.0 && p.period_s > 0.0) {
    dds_qset_deadline(q.get(), seconds(p.period_s * p.deadline_factor));
  }
  dds_qset_liveliness(q.get(), DDS_LIVELINESS_AUTOMATIC, seconds(p.lease_s));
  set_partition(q, p.partition);
  return q;
}

dds::Qos status(const std::string& partition, double lease_s) {
  dds::Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_liveliness(q.get(), DDS_LIVELINESS_AUTOMATIC, seconds(lease_s));
  set_partition(q, partition);
  return q;
}

dds::Qos state(const std::string& partition) {
  dds::Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  set_partition(q, partition);
  return q;
}

dds::Qos event(const std::string& partition) {
  dds::Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 256);
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  set_partition(q, partition);
  return q;
}

dds::Qos request(const std::string& partition) {
  dds::Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 32);
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  set_partition(q, partition);
  return q;
}

dds::Qos record(const std::string& partition) {
  dds::Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  set_partition(q, partition);
  return q;
}

dds::Qos partition_only(const std::string& partition) {
  dds::Qos q;
  set_partition(q, partition);
  return q;
}

std::string loopback_config(bool realtime, int recv_priority) {
  std::string settings;
  if (realtime) {
    settings =
        // A larger socket buffer: with Cyclone's default, loopback drops
        // packets in bursts and reliable repair stalls delivery for ~40 ms.
        "<Internal><MultipleReceiveThreads>false</MultipleReceiveThreads>"
        "<SocketReceiveBufferSize min=\"8MB\"/>"
        "<HeartbeatInterval min=\"1ms\" minsched=\"1ms\">5ms</HeartbeatInterval></Internal>";
  }
  if (realtime && recv_priority > 1) {
    settings += fmt::format(
        "<Threads><Thread Name=\"recv\"><Scheduling><Class>realtime</Class><Priority>{}</Priority></Scheduling></Thread>"
        "<Thread Name=\"tev\"><Scheduling><Class>realtime</Class><Priority>{}</Priority></Scheduling></Thread></Threads>",
        recv_priority, recv_priority - 1);
  }
  // No multicast on lo: unicast discovery to the local participant ports.
  return R"(<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
  </General>
  <Discovery>
    <ParticipantIndex>auto</ParticipantIndex>
    <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
    <Peers><Peer Address="127.0.0.1"/></Peers>
  </Discovery>)" + settings + R"(
</Domain></CycloneDDS>)";
}

}  // namespace marths::qos
