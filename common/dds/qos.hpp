// Named QoS profiles, so that every service agrees on them.
//
// The periodic loop topics (Target, Restoring, ActuatorCommand, DaqSample) are
// reliable, transient-local, with a keep-last history and a deadline of period * factor;
// the offered deadline equals the requested one so the endpoints always match.
// State-like topics are transient-local so a late joiner gets the last value.
#pragma once

#include <string>

#include "common/dds/dds.hpp"

namespace marths::qos {

struct LoopTopic {
  double period_s = 0.0;          // nominal sample period
  double deadline_factor = 4.0;   // deadline = period * factor (0: no deadline)
  int depth = 16;                 // keep-last history
  double lease_s = 1.0;           // automatic liveliness lease
  std::string partition;          // the test's partition
};

dds::Qos loop_topic(const LoopTopic& p);
// ServiceStatus: reliable, keep last 1 per service, transient local.
dds::Qos status(const std::string& partition, double lease_s = 2.0);
// TestControl / TestState: reliable, keep last 1, transient local.
dds::Qos state(const std::string& partition);
// Event: reliable, keep last 256, transient local.
dds::Qos event(const std::string& partition);
// ParameterRequest and ParameterReply: reliable, keep last 32, volatile (a
// request is for the test as it is now: a service that starts later must
// not apply it).
dds::Qos request(const std::string& partition);
// A reader that must keep everything (supervisor, recorder): reliable, keep all.
dds::Qos record(const std::string& partition);
// Only the partition: for a participant-level publisher/subscriber default.
dds::Qos partition_only(const std::string& partition);

// Cyclone configuration that keeps a test on the loopback interface with
// unicast discovery: what tests and the single-host demo use. realtime:
// Cyclone receives on one thread ("recv"), with an 8 MB socket receive
// buffer and a 5 ms heartbeat; with recv_priority > 1 that thread also runs
// SCHED_FIFO at that priority, its timed-event thread one below. In realtime
// mode the loop's samples pass through these threads and sockets, and with
// Cyclone's defaults they are what stalls (see BENCHMARKS.md).
std::string loopback_config(bool realtime = false, int recv_priority = 0);

}  // namespace marths::qos
