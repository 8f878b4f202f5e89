// marths-recorder: keeps every sample of every topic of a test in a MATLAB
// v7.3 (HDF5) file. It registers as the service "recorder", so the launcher
// starts the test only once its readers have matched: the loop topics are
// transient-local keep-last, so a reader matched after START would get only
// the last few samples of each.
//
// It survives any other service crashing (it only reads), flushes every
// 0.5 s so nothing received is lost if it is killed in turn, and closes the
// file cleanly on SIGINT/SIGTERM. It stops by itself once every other service
// has reported DONE or FAILED (or lost liveliness) and the topics are quiet.
#include <malloc.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <thread>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/node.hpp"
#include "common/dds/topics.hpp"
#include "services/recorder/recorder_file.hpp"
#include "services/recorder/topic_table.hpp"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

using marths::recorder::ColumnType;
using marths::recorder::Table;

// The record's schema: the fields each topic keeps (see topic_table.hpp).
using marths::recorder::TopicTable;

TopicTable<marths_Target> target_table(Table& t) {
  using S = marths_Target;
  return TopicTable<S>(t)
      .field("site", &S::site).field("step", &S::step).field("last_step", &S::last_step)
      .field("test_hash", &S::test_hash).field("send_time_ns", &S::send_time_ns).field("t", &S::t)
      .field("x", &S::x).field("v", &S::v).field("a", &S::a);
}

TopicTable<marths_Restoring> restoring_table(Table& t) {
  using S = marths_Restoring;
  return TopicTable<S>(t)
      .field("site", &S::site).field("step", &S::step).field("test_hash", &S::test_hash)
      .field("send_time_ns", &S::send_time_ns).field("target_send_time_ns", &S::target_send_time_ns)
      .field("x_meas", &S::x_meas).field("r_meas", &S::r_meas).field("x_cmd", &S::x_cmd);
}

TopicTable<marths_ActuatorCommand> command_table(Table& t) {
  using S = marths_ActuatorCommand;
  return TopicTable<S>(t)
      .field("site", &S::site).field("tick", &S::tick).field("test_hash", &S::test_hash)
      .field("send_time_ns", &S::send_time_ns).field("stroke_cmd", &S::stroke_cmd);
}

TopicTable<marths_DaqSample> daq_table(Table& t) {
  using S = marths_DaqSample;
  return TopicTable<S>(t)
      .field("site", &S::site).field("tick", &S::tick).field("command_tick", &S::command_tick)
      .field("test_hash", &S::test_hash).field("send_time_ns", &S::send_time_ns)
      .field("command_send_time_ns", &S::command_send_time_ns)
      .field("stroke", &S::stroke).field("force", &S::force).field("ext", &S::ext);
}

TopicTable<marths_ServiceStatus> status_table(Table& t) {
  using S = marths_ServiceStatus;
  using L = marths_LoopStats;
  using E = marths_EndpointCounters;
  return TopicTable<S>(t)
      .field("service", &S::service).field("site", &S::site).field("host", &S::host).field("pid", &S::pid)
      .field("test_hash", &S::test_hash).field("send_time_ns", &S::send_time_ns).field("state", &S::state)
      .field("progress", &S::progress).field("total", &S::total)
      .field("loop_cycles", &S::loop, &L::cycles).field("loop_overruns", &S::loop, &L::overruns)
      .field("loop_period_min_ns", &S::loop, &L::period_min_ns)
      .field("loop_period_p50_ns", &S::loop, &L::period_p50_ns)
      .field("loop_period_p99_ns", &S::loop, &L::period_p99_ns)
      .field("loop_period_max_ns", &S::loop, &L::period_max_ns)
      .field("loop_exec_p50_ns", &S::loop, &L::exec_p50_ns).field("loop_exec_p99_ns", &S::loop, &L::exec_p99_ns)
      .field("loop_exec_max_ns", &S::loop, &L::exec_max_ns)
      .field("loop_wake_late_p99_ns", &S::loop, &L::wake_late_p99_ns)
      .field("loop_wake_late_max_ns", &S::loop, &L::wake_late_max_ns)
      .field("n_endpoints", &S::n_endpoints)
      .each("endpoint_topic", &S::endpoints, &E::topic)  // 8 NUL-padded names of 32 bytes
      .each("endpoint_is_writer", &S::endpoints, &E::is_writer)
      .each("endpoint_samples", &S::endpoints, &E::samples)
      .each("endpoint_deadline_missed", &S::endpoints, &E::deadline_missed)
      .each("endpoint_samples_lost", &S::endpoints, &E::samples_lost)
      .each("endpoint_samples_rejected", &S::endpoints, &E::samples_rejected)
      .each("endpoint_index_gaps", &S::endpoints, &E::index_gaps)
      .each("endpoint_matched", &S::endpoints, &E::matched)
      .each("endpoint_latency_p50_ns", &S::endpoints, &E::latency_p50_ns)
      .each("endpoint_latency_p99_ns", &S::endpoints, &E::latency_p99_ns)
      .each("endpoint_latency_max_ns", &S::endpoints, &E::latency_max_ns)
      .field("detail", &S::detail);
}

TopicTable<marths_TestState> state_table(Table& t) {
  using S = marths_TestState;
  return TopicTable<S>(t)
      .field("test", &S::test).field("site", &S::site).field("phase", &S::phase).field("step", &S::step)
      .field("test_hash", &S::test_hash).field("send_time_ns", &S::send_time_ns).field("reason", &S::reason)
      .field("command_seq", &S::command_seq);
}

TopicTable<marths_Event> event_table(Table& t) {
  using S = marths_Event;
  return TopicTable<S>(t)
      .field("source", &S::source).field("site", &S::site).field("severity", &S::severity).field("code", &S::code)
      .field("step", &S::step).field("test_hash", &S::test_hash).field("send_time_ns", &S::send_time_ns)
      .field("message", &S::message);
}

// A reference instrument's poses (calibration): the emulated LBCB's or marths-instrument's.
TopicTable<marths_ReferencePose> reference_table(Table& t) {
  using S = marths_ReferencePose;
  return TopicTable<S>(t)
      .field("site", &S::site).field("instrument", &S::instrument).field("seq", &S::seq).field("tick", &S::tick)
      .field("test_hash", &S::test_hash).field("send_time_ns", &S::send_time_ns).field("time", &S::time)
      .field("pose", &S::pose).field("accuracy_translation", &S::accuracy_translation)
      .field("accuracy_rotation", &S::accuracy_rotation);
}

// The operator's parameters: the values at the start (change_seq 0) and
// every change (its time, step and tick, the old and new values).
TopicTable<marths_Parameter> parameter_table(Table& t) {
  using S = marths_Parameter;
  return TopicTable<S>(t)
      .field("service", &S::service).field("site", &S::site).field("name", &S::name).field("value", &S::value)
      .field("unit", &S::unit).field("min", &S::min).field("max", &S::max).field("when", &S::when)
      .field("change_seq", &S::change_seq).field("previous", &S::previous).field("step", &S::step)
      .field("tick", &S::tick).field("change_time_ns", &S::change_time_ns).field("test_hash", &S::test_hash)
      .field("send_time_ns", &S::send_time_ns);
}

// The loops' per-tick breakdown: each phase's count and p50/p99/max, the
// delivery of each received topic (delivery_topic: 2 NUL-padded names of
// 32 bytes), the slowest tick's phases.
TopicTable<marths_LoopBreakdown> breakdown_table(Table& t) {
  using S = marths_LoopBreakdown;
  using F = marths_PhaseFigures;
  TopicTable<S> tt(t);
  tt.field("service", &S::service).field("site", &S::site).field("test_hash", &S::test_hash)
      .field("send_time_ns", &S::send_time_ns).field("period_ns", &S::period_ns).field("cycles", &S::cycles)
      .field("overruns", &S::overruns).field("overran_ticks", &S::overran_ticks);
  const std::pair<const char*, F S::*> phases[] = {
      {"wake_late", &S::wake_late}, {"read", &S::read}, {"compute", &S::compute}, {"write", &S::write}};
  for (const auto& [name, m] : phases) {
    tt.field(fmt::format("{}_count", name), m, &F::count).field(fmt::format("{}_p50_ns", name), m, &F::p50_ns)
        .field(fmt::format("{}_p99_ns", name), m, &F::p99_ns).field(fmt::format("{}_max_ns", name), m, &F::max_ns);
  }
  constexpr std::size_t kName = sizeof(S{}.delivery_topic[0]);
  tt.column("delivery_topic", ColumnType::u8, 2 * kName, [](Table& tb, int c, const S& s) {
    std::uint8_t bytes[2 * kName] = {};
    for (std::size_t k = 0; k < 2; ++k) std::memcpy(bytes + kName * k, s.delivery_topic[k], strnlen(s.delivery_topic[k], kName - 1));
    tb.put(c, bytes);
  });
  tt.each("delivery_count", &S::delivery, &F::count).each("delivery_p50_ns", &S::delivery, &F::p50_ns)
      .each("delivery_p99_ns", &S::delivery, &F::p99_ns).each("delivery_max_ns", &S::delivery, &F::max_ns)
      .field("slowest_tick_ns", &S::slowest_tick_ns).field("slowest_read_ns", &S::slowest_read_ns)
      .field("slowest_compute_ns", &S::slowest_compute_ns).field("slowest_write_ns", &S::slowest_write_ns);
  return tt;
}

// A topic as the recorder keeps it: its reader, its table, its counters.
template <typename S>
class Channel {
 public:
  Channel(const marths::dds::Reader<S>& reader, TopicTable<S> table, marths::EndpointStats& stats)
      : reader_(reader), table_(std::move(table)), stats_(stats), samples_(kBatch), infos_(kBatch) {
    for (std::size_t k = 0; k < kBatch; ++k) ptrs_[k] = &samples_[k];
  }

  // Records the samples there, at most `max` (so that a backlog still lets
  // the caller flush); `also` sees each one after that, `gone` the dispose
  // and unregister notifications (key fields only: a writer has gone).
  // Returns how many were recorded.
  template <typename Also, typename Gone>
  int drain(int max, Also also, Gone gone) {
    int n = 0;
    while (n < max) {
      // Batches: one take per sample costs more than the recording itself.
      const dds_return_t rc = dds_take(reader_.handle(), ptrs_, infos_.data(), kBatch, kBatch);
      if (rc < 0) throw marths::dds::DdsError("dds_take " + reader_.topic_name(), rc);
      if (rc == 0) break;
      const std::int64_t now = marths::wall_ns();
      for (int k = 0; k < rc; ++k) {
        const S& s = samples_[k];
        if (!infos_[k].valid_data) {
          gone(s, infos_[k]);
          continue;
        }
        table_.add(s, infos_[k], now);
        stats_.samples.fetch_add(1, std::memory_order_relaxed);
        if (s.send_time_ns > 0) stats_.latency.add(now - s.send_time_ns);
        also(s);
        ++n;
      }
    }
    return n;
  }
  int drain(int max) {
    return drain(max, [](const S&) {}, [](const S&, const dds_sample_info_t&) {});
  }

 private:
  static constexpr std::size_t kBatch = 64;
  const marths::dds::Reader<S>& reader_;
  TopicTable<S> table_;
  marths::EndpointStats& stats_;
  std::vector<S> samples_;
  void* ptrs_[kBatch];
  std::vector<dds_sample_info_t> infos_;
};

int run(int argc, char** argv) {
  CLI::App app{"marths-recorder: every sample of a test into a MATLAB v7.3 (HDF5) file"};
  marths::NodeOptions options;
  marths::add_node_options(app, options);
  std::filesystem::path out;
  std::string file_name = "record.mat";
  app.add_option("--out", out, "output folder")->required();
  app.add_option("--file", file_name, "file name in --out");
  CLI11_PARSE(app, argc, argv);

  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);

  marths::Node node("recorder", options);
  const marths::TestDefinition& test = node.test();
  const marths::dds::Participant& pp = node.participant();
  const marths::dds::Qos q = marths::qos::record(test.name);
  marths::dds::Topic<marths_ServiceStatus> status_topic(pp, marths::topic::kServiceStatus);
  marths::dds::Topic<marths_Event> event_topic(pp, marths::topic::kEvent);
  marths::dds::Reader<marths_Target> target_r(pp, node.target_topic, q);
  marths::dds::Reader<marths_Restoring> restoring_r(pp, node.restoring_topic, q);
  marths::dds::Reader<marths_ActuatorCommand> command_r(pp, node.command_topic, q);
  marths::dds::Reader<marths_DaqSample> daq_r(pp, node.daq_topic, q);
  marths::dds::Reader<marths_ServiceStatus> status_r(pp, status_topic, q);
  marths::dds::Reader<marths_TestState> state_r(pp, node.state_topic, q);
  marths::dds::Reader<marths_Event> event_r(pp, event_topic, q);
  marths::dds::Topic<marths_Parameter> parameter_topic(pp, marths::topic::kParameter);
  marths::dds::Reader<marths_Parameter> parameter_r(pp, parameter_topic, q);
  marths::dds::Topic<marths_LoopBreakdown> breakdown_topic(pp, marths::topic::kLoopBreakdown);
  marths::dds::Reader<marths_LoopBreakdown> breakdown_r(pp, breakdown_topic, q);

  std::filesystem::create_directories(out);
  marths::recorder::RecordFile file(out / file_name, test.name);
  // The order of stats[] and kTopics.
  constexpr const char* kTopics[7] = {"Target",        "Restoring", "ActuatorCommand", "DaqSample",
                                      "ServiceStatus", "TestState", "Event"};
  marths::EndpointStats stats[7];
  Channel<marths_Target> target{target_r, target_table(file.table(kTopics[0])), stats[0]};
  Channel<marths_Restoring> restoring{restoring_r, restoring_table(file.table(kTopics[1])), stats[1]};
  Channel<marths_ActuatorCommand> command{command_r, command_table(file.table(kTopics[2])), stats[2]};
  Channel<marths_DaqSample> daq{daq_r, daq_table(file.table(kTopics[3])), stats[3]};
  Channel<marths_ServiceStatus> status{status_r, status_table(file.table(kTopics[4])), stats[4]};
  Channel<marths_TestState> state{state_r, state_table(file.table(kTopics[5])), stats[5]};
  Channel<marths_Event> event{event_r, event_table(file.table(kTopics[6])), stats[6]};
  // Not one of the endpoints reported in ServiceStatus (it has room for the seven above).
  marths::EndpointStats parameter_stats;
  Channel<marths_Parameter> parameter{parameter_r, parameter_table(file.table("Parameter")), parameter_stats};
  marths::EndpointStats breakdown_stats;
  Channel<marths_LoopBreakdown> breakdown{breakdown_r, breakdown_table(file.table("LoopBreakdown")), breakdown_stats};
  // The eighth endpoint of ServiceStatus: its counts are checked against its
  // publishers' like the loop topics' (below).
  marths::dds::Topic<marths_ReferencePose> reference_topic(pp, marths::topic::kReferencePose);
  marths::dds::Reader<marths_ReferencePose> reference_r(pp, reference_topic, q);
  marths::EndpointStats reference_stats;
  Channel<marths_ReferencePose> reference{reference_r, reference_table(file.table("ReferencePose")), reference_stats};
  file.flush();

  const marths::dds::ReaderBase* readers[7] = {&target_r, &restoring_r, &command_r, &daq_r,
                                                &status_r, &state_r, &event_r};
  marths::dds::WaitSet ws(pp);
  for (int i = 0; i < 7; ++i) {
    node.watch(*readers[i], stats[i]);
    ws.attach(*readers[i]);
  }
  ws.attach(parameter_r);
  // Not attached (the wait set holds eight), drained every round:
  // LoopBreakdown comes with each ServiceStatus, whose arrival wakes the
  // loop; ReferencePose comes while the loop runs, whose samples wake the
  // recorder every few ms.
  node.watch(reference_r, reference_stats);
  node.set_progress_unit("Restoring samples recorded");
  node.start_status(0.2);

  // What the other services last said about themselves: their final status
  // carries the counts of samples they published.
  std::map<std::string, marths_ServiceStatus> last_status;
  std::set<std::string> gone;  // lost liveliness without a final state
  std::int64_t last_loop_sample = marths::monotonic_ns();

  // One round over every topic, at most kRound samples each; returns the
  // loop samples recorded (kRound of a topic: more are waiting).
  constexpr int kRound = 8192;
  bool backlog = false;
  auto drain = [&]() -> int {
    int n = 0;
    backlog = false;
    for (int got : {target.drain(kRound), restoring.drain(kRound), command.drain(kRound), daq.drain(kRound),
                    reference.drain(kRound)}) {
      n += got;
      backlog = backlog || got >= kRound;
    }
    if (n > 0) last_loop_sample = marths::monotonic_ns();
    status.drain(
        kRound,
        [&](const marths_ServiceStatus& s) {
          if (std::string(s.service) == node.service()) return;
          last_status[s.service] = s;
          gone.erase(s.service);
        },
        [&](const marths_ServiceStatus& s, const dds_sample_info_t& i) {
          if (i.instance_state != DDS_IST_ALIVE && std::string(s.service) != node.service()) gone.insert(s.service);
        });
    state.drain(kRound);
    event.drain(kRound);
    parameter.drain(kRound);
    breakdown.drain(kRound);
    node.set_progress(stats[1].samples.load(), 0);
    return n;
  };
  // Everyone else has finished (or died) and nothing moved for a while.
  auto all_finished = [&] {
    if (last_status.empty()) return false;
    for (const auto& [name, s] : last_status) {
      const bool final = s.state == marths_SERVICE_DONE || s.state == marths_SERVICE_FAILED;
      if (!final && !gone.count(name)) return false;
    }
    return marths::monotonic_ns() - last_loop_sample > 1'000'000'000;
  };

  // Matched to every loop topic before START (see the top of the file);
  // ServiceStatus, TestState and Event are keep-last with enough depth.
  const bool started = node.wait_for_start({}, {&target_r, &restoring_r, &command_r, &daq_r});
  int exit_code = 0;
  if (started) {
    node.log(fmt::format("recording into {}", file.path().string()));
    std::int64_t last_flush = marths::monotonic_ns();
    while (!g_stop && !all_finished()) {
      if (!backlog) (void)ws.wait(DDS_MSECS(50));
      const bool behind = backlog;
      drain();
      // Caught up after a backlog: give the memory it took back to the
      // system, so that RSS shows what the recorder holds, not its peak.
      if (behind && !backlog) malloc_trim(0);
      if (marths::monotonic_ns() - last_flush > 500'000'000) {
        file.flush();
        last_flush = marths::monotonic_ns();
      }
    }
  } else {
    exit_code = 1;
  }
  // A last look: a SIGTERM from the launcher comes after the others exited,
  // so their final samples are already here; a backlog is written out in
  // full, flushed round by round.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  drain();
  while (backlog) {
    file.flush();
    drain();
  }

  // Samples recorded against samples published (writers' final counts).
  // Only a final status has a final count: a service that died mid-test
  // left a lower bound, which is recorded but not held against the record.
  std::map<std::string, std::uint64_t> published, recorded;
  std::set<std::string> provisional;
  for (const auto& [name, s] : last_status) {
    const bool final = s.state == marths_SERVICE_DONE || s.state == marths_SERVICE_FAILED;
    for (std::uint32_t k = 0; k < s.n_endpoints && k < 8; ++k) {
      const marths_EndpointCounters& c = s.endpoints[k];
      std::string t(c.topic);
      if (t.rfind("marths_", 0) == 0) t = t.substr(7);
      if (!c.is_writer) continue;
      published[t] += c.samples;
      if (!final) provisional.insert(t);
    }
  }
  const char* names[8] = {kTopics[0], kTopics[1], kTopics[2], kTopics[3], kTopics[4], kTopics[5], kTopics[6],
                          "ReferencePose"};
  std::string line;
  for (int i = 0; i < 8; ++i) {
    const marths::EndpointStats& st = i < 7 ? stats[i] : reference_stats;
    if (i == 7 && st.samples.load() == 0 && !published.count(names[i])) continue;  // no instrument in this test
    recorded[names[i]] = st.samples.load();
    auto it = published.find(names[i]);
    const bool bound = provisional.count(names[i]) > 0;
    line += it != published.end()
                ? fmt::format(" {} {}/{}{}", names[i], recorded[names[i]], it->second, bound ? " (publisher lost)" : "")
                : fmt::format(" {} {}", names[i], recorded[names[i]]);
    if (it == published.end() || recorded[names[i]] == it->second) continue;
    if (bound) {
      // The publisher died: what it last counted may include samples that
      // never left its process, so this is a warning, not a lost record.
      node.event(marths_SEVERITY_WARNING, "record_unconfirmed",
                 fmt::format("{}: recorded {} samples; its publisher had counted {} before it was lost", names[i],
                             recorded[names[i]], it->second));
    } else {
      node.event(marths_SEVERITY_ERROR, "record_incomplete",
                 fmt::format("{}: recorded {} samples, publishers report {}", names[i], recorded[names[i]], it->second));
      exit_code = 1;
    }
  }
  file.write_counts("counts_recorded", recorded);
  if (!published.empty()) file.write_counts("counts_published", published);
  file.close();
  node.log(fmt::format("recorded (taken/published):{}", line));
  node.finish(exit_code == 0 ? marths_SERVICE_DONE : marths_SERVICE_FAILED, {});
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    fmt::print(stderr, "[marths-recorder] error: {}\n", e.what());
    return 2;
  }
}
