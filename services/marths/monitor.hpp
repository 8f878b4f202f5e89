// `marths monitor`: a live view of one test's services and topics, from
// their ServiceStatus, Event and TestState samples, across hosts.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <string>
#include <vector>

#include "marths.h"

namespace marths::launcher {

struct MonitorOptions {
  std::string test;                // TEST.yaml, or --domain and --partition
  std::vector<std::string> sets;
  int domain = -1;
  std::string partition;
  std::string dds_config = "auto";
  std::string security;            // scripts/make_security.sh DIR (identity "monitor"); empty: off
  bool json = false;               // one JSON object per refresh, one per line
  bool fail_on_miss = false;       // exit 3 at the first deadline miss seen
  double duration_s = 0.0;         // 0: no limit
  bool follow = false;             // keep watching after the test has ended
  double refresh_hz = 2.0;
};

int monitor(const MonitorOptions& options);

// What one refresh shows; computed from the samples alone (no DDS), so that
// it is tested without a running test.
struct ServiceView {
  marths_ServiceStatus status{};
  bool alive = false;              // instance alive and status younger than the stale limit
  double age_s = 0.0;              // since the last status was received
};

struct TopicView {
  std::uint64_t written = 0, taken = 0, recorded = 0;
  bool has_writer = false;
  double rate_hz = 0.0;            // written per second since the previous refresh
  std::uint64_t offered_missed = 0, requested_missed = 0;
  std::uint64_t missed_recent = 0; // offered + requested over the last 5 s
  std::uint64_t lost = 0, rejected = 0, gaps = 0;
  std::int64_t latency_p50_ns = 0, latency_p99_ns = 0, latency_max_ns = 0;
};

struct MonitorView {
  std::map<std::string, ServiceView> services;
  std::map<std::string, TopicView> topics;
  std::uint64_t missed_total = 0, missed_recent = 0;
};

// Keeps the counter history that rates and recent misses need.
class MonitorModel {
 public:
  explicit MonitorModel(double recent_window_s = 5.0) : window_ns_(static_cast<std::int64_t>(recent_window_s * 1e9)) {}
  // `now_ns`: a monotonic time; `last_seen_ns`/`alive` per service as observed.
  MonitorView update(std::int64_t now_ns, const std::map<std::string, ServiceView>& services);

 private:
  struct Snapshot {
    std::int64_t t_ns;
    std::map<std::string, std::uint64_t> written, missed;
  };
  std::int64_t window_ns_;
  std::deque<Snapshot> history_;
};

std::string to_json(const MonitorView& v, double elapsed_s, const std::string& test, int domain,
                    const marths_TestState* state, const std::vector<marths_Event>& new_events);
std::string to_table(const MonitorView& v, double elapsed_s, const std::string& test, int domain,
                     const marths_TestState* state, const std::vector<marths_Event>& recent_events);

}  // namespace marths::launcher
