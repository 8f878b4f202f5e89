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
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <set>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/node.hpp"
#include "common/topics.hpp"
#include "services/recorder/recorder_file.hpp"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

using marths::recorder::ColumnType;
using marths::recorder::Table;

// Per-sample timestamps every table carries besides the topic's fields.
struct Stamps {
  int source = -1, recv = -1;
  void add(Table& t) {
    source = t.add_column("source_time_ns", ColumnType::i64);  // DDS source timestamp
    recv = t.add_column("recv_time_ns", ColumnType::i64);      // CLOCK_REALTIME when taken
  }
  void put(Table& t, const dds_sample_info_t& info, std::int64_t recv_ns) const {
    t.put1<std::int64_t>(source, info.source_timestamp);
    t.put1<std::int64_t>(recv, recv_ns);
  }
};

struct TargetTable {
  Table& t;
  int site, step, last_step, send, time, x, v, a;
  Stamps st;
  explicit TargetTable(Table& tb)
      : t(tb), site(t.add_column("site", ColumnType::i32)), step(t.add_column("step", ColumnType::u64)),
        last_step(t.add_column("last_step", ColumnType::u64)), send(t.add_column("send_time_ns", ColumnType::i64)),
        time(t.add_column("t", ColumnType::f64)), x(t.add_column("x", ColumnType::f64, 6)),
        v(t.add_column("v", ColumnType::f64, 6)), a(t.add_column("a", ColumnType::f64, 6)) {
    st.add(t);
  }
  void add(const marths_Target& s, const dds_sample_info_t& i, std::int64_t now) {
    t.begin_row();
    t.put1<std::int32_t>(site, s.site);
    t.put1<std::uint64_t>(step, s.step);
    t.put1<std::uint64_t>(last_step, s.last_step);
    t.put1<std::int64_t>(send, s.send_time_ns);
    t.put1<double>(time, s.t);
    t.put(x, s.x);
    t.put(v, s.v);
    t.put(a, s.a);
    st.put(t, i, now);
  }
};

struct RestoringTable {
  Table& t;
  int site, step, send, tsend, x_meas, r_meas, x_cmd;
  Stamps st;
  explicit RestoringTable(Table& tb)
      : t(tb), site(t.add_column("site", ColumnType::i32)), step(t.add_column("step", ColumnType::u64)),
        send(t.add_column("send_time_ns", ColumnType::i64)),
        tsend(t.add_column("target_send_time_ns", ColumnType::i64)),
        x_meas(t.add_column("x_meas", ColumnType::f64, 6)), r_meas(t.add_column("r_meas", ColumnType::f64, 6)),
        x_cmd(t.add_column("x_cmd", ColumnType::f64, 6)) {
    st.add(t);
  }
  void add(const marths_Restoring& s, const dds_sample_info_t& i, std::int64_t now) {
    t.begin_row();
    t.put1<std::int32_t>(site, s.site);
    t.put1<std::uint64_t>(step, s.step);
    t.put1<std::int64_t>(send, s.send_time_ns);
    t.put1<std::int64_t>(tsend, s.target_send_time_ns);
    t.put(x_meas, s.x_meas);
    t.put(r_meas, s.r_meas);
    t.put(x_cmd, s.x_cmd);
    st.put(t, i, now);
  }
};

struct CommandTable {
  Table& t;
  int site, tick, send, stroke_cmd;
  Stamps st;
  explicit CommandTable(Table& tb)
      : t(tb), site(t.add_column("site", ColumnType::i32)), tick(t.add_column("tick", ColumnType::u64)),
        send(t.add_column("send_time_ns", ColumnType::i64)), stroke_cmd(t.add_column("stroke_cmd", ColumnType::f64, 6)) {
    st.add(t);
  }
  void add(const marths_ActuatorCommand& s, const dds_sample_info_t& i, std::int64_t now) {
    t.begin_row();
    t.put1<std::int32_t>(site, s.site);
    t.put1<std::uint64_t>(tick, s.tick);
    t.put1<std::int64_t>(send, s.send_time_ns);
    t.put(stroke_cmd, s.stroke_cmd);
    st.put(t, i, now);
  }
};

struct DaqTable {
  Table& t;
  int site, tick, command_tick, send, csend, stroke, force, ext;
  Stamps st;
  explicit DaqTable(Table& tb)
      : t(tb), site(t.add_column("site", ColumnType::i32)), tick(t.add_column("tick", ColumnType::u64)),
        command_tick(t.add_column("command_tick", ColumnType::u64)),
        send(t.add_column("send_time_ns", ColumnType::i64)),
        csend(t.add_column("command_send_time_ns", ColumnType::i64)),
        stroke(t.add_column("stroke", ColumnType::f64, 6)), force(t.add_column("force", ColumnType::f64, 6)),
        ext(t.add_column("ext", ColumnType::f64, 6)) {
    st.add(t);
  }
  void add(const marths_DaqSample& s, const dds_sample_info_t& i, std::int64_t now) {
    t.begin_row();
    t.put1<std::int32_t>(site, s.site);
    t.put1<std::uint64_t>(tick, s.tick);
    t.put1<std::uint64_t>(command_tick, s.command_tick);
    t.put1<std::int64_t>(send, s.send_time_ns);
    t.put1<std::int64_t>(csend, s.command_send_time_ns);
    t.put(stroke, s.stroke);
    t.put(force, s.force);
    t.put(ext, s.ext);
    st.put(t, i, now);
  }
};

struct StatusTable {
  Table& t;
  int service, site, host, pid, hash, send, state, progress, total;
  int cycles, overruns, pmin, p50, p99, pmax, e50, e99, emax, w99, wmax;
  int n_ep, ep_topic, ep_writer, ep_samples, ep_missed, ep_lost, ep_rejected, ep_gaps, ep_matched, ep_l50, ep_l99,
      ep_lmax, detail;
  Stamps st;
  explicit StatusTable(Table& tb) : t(tb) {
    service = t.add_column("service", ColumnType::text, 32);
    site = t.add_column("site", ColumnType::i32);
    host = t.add_column("host", ColumnType::text, 64);
    pid = t.add_column("pid", ColumnType::i32);
    hash = t.add_column("test_hash", ColumnType::u64);
    send = t.add_column("send_time_ns", ColumnType::i64);
    state = t.add_column("state", ColumnType::i32);
    progress = t.add_column("progress", ColumnType::u64);
    total = t.add_column("total", ColumnType::u64);
    cycles = t.add_column("loop_cycles", ColumnType::u64);
    overruns = t.add_column("loop_overruns", ColumnType::u64);
    pmin = t.add_column("loop_period_min_ns", ColumnType::i64);
    p50 = t.add_column("loop_period_p50_ns", ColumnType::i64);
    p99 = t.add_column("loop_period_p99_ns", ColumnType::i64);
    pmax = t.add_column("loop_period_max_ns", ColumnType::i64);
    e50 = t.add_column("loop_exec_p50_ns", ColumnType::i64);
    e99 = t.add_column("loop_exec_p99_ns", ColumnType::i64);
    emax = t.add_column("loop_exec_max_ns", ColumnType::i64);
    w99 = t.add_column("loop_wake_late_p99_ns", ColumnType::i64);
    wmax = t.add_column("loop_wake_late_max_ns", ColumnType::i64);
    n_ep = t.add_column("n_endpoints", ColumnType::u32);
    ep_topic = t.add_column("endpoint_topic", ColumnType::u8, 8 * 32);  // 8 NUL-padded names of 32 bytes
    ep_writer = t.add_column("endpoint_is_writer", ColumnType::logical, 8);
    ep_samples = t.add_column("endpoint_samples", ColumnType::u64, 8);
    ep_missed = t.add_column("endpoint_deadline_missed", ColumnType::u32, 8);
    ep_lost = t.add_column("endpoint_samples_lost", ColumnType::u32, 8);
    ep_rejected = t.add_column("endpoint_samples_rejected", ColumnType::u32, 8);
    ep_gaps = t.add_column("endpoint_index_gaps", ColumnType::u32, 8);
    ep_matched = t.add_column("endpoint_matched", ColumnType::u32, 8);
    ep_l50 = t.add_column("endpoint_latency_p50_ns", ColumnType::i64, 8);
    ep_l99 = t.add_column("endpoint_latency_p99_ns", ColumnType::i64, 8);
    ep_lmax = t.add_column("endpoint_latency_max_ns", ColumnType::i64, 8);
    detail = t.add_column("detail", ColumnType::text, 128);
    st.add(t);
  }
  void add(const marths_ServiceStatus& s, const dds_sample_info_t& i, std::int64_t now) {
    t.begin_row();
    t.put_text(service, s.service);
    t.put1<std::int32_t>(site, s.site);
    t.put_text(host, s.host);
    t.put1<std::int32_t>(pid, s.pid);
    t.put1<std::uint64_t>(hash, s.test_hash);
    t.put1<std::int64_t>(send, s.send_time_ns);
    t.put1<std::int32_t>(state, static_cast<std::int32_t>(s.state));
    t.put1<std::uint64_t>(progress, s.progress);
    t.put1<std::uint64_t>(total, s.total);
    const marths_LoopStats& l = s.loop;
    t.put1<std::uint64_t>(cycles, l.cycles);
    t.put1<std::uint64_t>(overruns, l.overruns);
    for (auto [col, v] : {std::pair{pmin, l.period_min_ns}, {p50, l.period_p50_ns}, {p99, l.period_p99_ns},
                          {pmax, l.period_max_ns}, {e50, l.exec_p50_ns}, {e99, l.exec_p99_ns}, {emax, l.exec_max_ns},
                          {w99, l.wake_late_p99_ns}, {wmax, l.wake_late_max_ns}})
      t.put1<std::int64_t>(col, v);
    t.put1<std::uint32_t>(n_ep, s.n_endpoints);
    std::uint8_t names[8 * 32] = {};
    bool writer[8];
    std::uint64_t samples[8];
    std::uint32_t missed[8], lost[8], rejected[8], gaps[8], matched[8];
    std::int64_t l50[8], l99[8], lmax[8];
    for (int k = 0; k < 8; ++k) {
      const marths_EndpointCounters& c = s.endpoints[k];
      std::memcpy(names + 32 * k, c.topic, strnlen(c.topic, 31));
      writer[k] = c.is_writer;
      samples[k] = c.samples;
      missed[k] = c.deadline_missed;
      lost[k] = c.samples_lost;
      rejected[k] = c.samples_rejected;
      gaps[k] = c.index_gaps;
      matched[k] = c.matched;
      l50[k] = c.latency_p50_ns;
      l99[k] = c.latency_p99_ns;
      lmax[k] = c.latency_max_ns;
    }
    t.put(ep_topic, names);
    t.put_bool(ep_writer, writer);
    t.put(ep_samples, samples);
    t.put(ep_missed, missed);
    t.put(ep_lost, lost);
    t.put(ep_rejected, rejected);
    t.put(ep_gaps, gaps);
    t.put(ep_matched, matched);
    t.put(ep_l50, l50);
    t.put(ep_l99, l99);
    t.put(ep_lmax, lmax);
    t.put_text(detail, s.detail);
    st.put(t, i, now);
  }
};

struct StateTable {
  Table& t;
  int test, phase, step, hash, send, reason;
  Stamps st;
  explicit StateTable(Table& tb)
      : t(tb), test(t.add_column("test", ColumnType::text, 32)), phase(t.add_column("phase", ColumnType::i32)),
        step(t.add_column("step", ColumnType::u64)), hash(t.add_column("test_hash", ColumnType::u64)),
        send(t.add_column("send_time_ns", ColumnType::i64)), reason(t.add_column("reason", ColumnType::text, 128)) {
    st.add(t);
  }
  void add(const marths_TestState& s, const dds_sample_info_t& i, std::int64_t now) {
    t.begin_row();
    t.put_text(test, s.test);
    t.put1<std::int32_t>(phase, static_cast<std::int32_t>(s.phase));
    t.put1<std::uint64_t>(step, s.step);
    t.put1<std::uint64_t>(hash, s.test_hash);
    t.put1<std::int64_t>(send, s.send_time_ns);
    t.put_text(reason, s.reason);
    st.put(t, i, now);
  }
};

struct EventTable {
  Table& t;
  int source, site, severity, code, step, hash, send, message;
  Stamps st;
  explicit EventTable(Table& tb)
      : t(tb), source(t.add_column("source", ColumnType::text, 32)), site(t.add_column("site", ColumnType::i32)),
        severity(t.add_column("severity", ColumnType::i32)), code(t.add_column("code", ColumnType::text, 32)),
        step(t.add_column("step", ColumnType::u64)), hash(t.add_column("test_hash", ColumnType::u64)),
        send(t.add_column("send_time_ns", ColumnType::i64)), message(t.add_column("message", ColumnType::text, 256)) {
    st.add(t);
  }
  void add(const marths_Event& s, const dds_sample_info_t& i, std::int64_t now) {
    t.begin_row();
    t.put_text(source, s.source);
    t.put1<std::int32_t>(site, s.site);
    t.put1<std::int32_t>(severity, static_cast<std::int32_t>(s.severity));
    t.put_text(code, s.code);
    t.put1<std::uint64_t>(step, s.step);
    t.put1<std::uint64_t>(hash, s.test_hash);
    t.put1<std::int64_t>(send, s.send_time_ns);
    t.put_text(message, s.message);
    st.put(t, i, now);
  }
};

// Takes every sample there, valid or not; `on_invalid` sees the dispose and
// unregister notifications (key fields only), which tell a writer has gone.
template <typename T, typename Valid, typename Invalid>
int take_all(const marths::dds::ReaderBase& r, Valid on_valid, Invalid on_invalid) {
  int n = 0;
  for (;;) {
    T sample{};
    void* buf[1] = {&sample};
    dds_sample_info_t info;
    const dds_return_t rc = dds_take(r.handle(), buf, &info, 1, 1);
    if (rc < 0) throw marths::dds::DdsError("dds_take " + r.topic_name(), rc);
    if (rc == 0) return n;
    if (info.valid_data) {
      on_valid(sample, info);
      ++n;
    } else {
      on_invalid(sample, info);
    }
  }
}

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

  std::filesystem::create_directories(out);
  marths::recorder::RecordFile file(out / file_name, test.name);
  TargetTable target_t(file.table("Target"));
  RestoringTable restoring_t(file.table("Restoring"));
  CommandTable command_t(file.table("ActuatorCommand"));
  DaqTable daq_t(file.table("DaqSample"));
  StatusTable status_t(file.table("ServiceStatus"));
  StateTable state_t(file.table("TestState"));
  EventTable event_t(file.table("Event"));
  file.flush();

  marths::EndpointStats stats[7];
  const marths::dds::ReaderBase* readers[7] = {&target_r, &restoring_r, &command_r, &daq_r,
                                                &status_r, &state_r, &event_r};
  marths::dds::WaitSet ws(pp);
  for (int i = 0; i < 7; ++i) {
    node.watch(*readers[i], stats[i]);
    ws.attach(*readers[i]);
  }
  node.start_status(0.2);

  // What the other services last said about themselves: their final status
  // carries the counts of samples they published.
  std::map<std::string, marths_ServiceStatus> last_status;
  std::set<std::string> gone;  // lost liveliness without a final state
  std::int64_t last_loop_sample = marths::monotonic_ns();

  auto drain = [&]() -> int {
    int n = 0;
    auto count = [&](int i, std::int64_t send_ns, std::int64_t now) {
      stats[i].samples.fetch_add(1, std::memory_order_relaxed);
      if (send_ns > 0) stats[i].latency.add(now - send_ns);
    };
    auto none = [](const auto&, const dds_sample_info_t&) {};
    n += take_all<marths_Target>(target_r, [&](const marths_Target& s, const dds_sample_info_t& i) {
      const std::int64_t now = marths::wall_ns();
      target_t.add(s, i, now);
      count(0, s.send_time_ns, now);
    }, none);
    n += take_all<marths_Restoring>(restoring_r, [&](const marths_Restoring& s, const dds_sample_info_t& i) {
      const std::int64_t now = marths::wall_ns();
      restoring_t.add(s, i, now);
      count(1, s.send_time_ns, now);
    }, none);
    n += take_all<marths_ActuatorCommand>(command_r, [&](const marths_ActuatorCommand& s, const dds_sample_info_t& i) {
      const std::int64_t now = marths::wall_ns();
      command_t.add(s, i, now);
      count(2, s.send_time_ns, now);
    }, none);
    n += take_all<marths_DaqSample>(daq_r, [&](const marths_DaqSample& s, const dds_sample_info_t& i) {
      const std::int64_t now = marths::wall_ns();
      daq_t.add(s, i, now);
      count(3, s.send_time_ns, now);
    }, none);
    if (n > 0) last_loop_sample = marths::monotonic_ns();
    take_all<marths_ServiceStatus>(status_r, [&](const marths_ServiceStatus& s, const dds_sample_info_t& i) {
      const std::int64_t now = marths::wall_ns();
      status_t.add(s, i, now);
      count(4, s.send_time_ns, now);
      if (std::string(s.service) != node.service()) {
        last_status[s.service] = s;
        gone.erase(s.service);
      }
    }, [&](const marths_ServiceStatus& s, const dds_sample_info_t& i) {
      if (i.instance_state != DDS_IST_ALIVE && std::string(s.service) != node.service()) gone.insert(s.service);
    });
    take_all<marths_TestState>(state_r, [&](const marths_TestState& s, const dds_sample_info_t& i) {
      const std::int64_t now = marths::wall_ns();
      state_t.add(s, i, now);
      count(5, s.send_time_ns, now);
    }, none);
    take_all<marths_Event>(event_r, [&](const marths_Event& s, const dds_sample_info_t& i) {
      const std::int64_t now = marths::wall_ns();
      event_t.add(s, i, now);
      count(6, s.send_time_ns, now);
    }, none);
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
      (void)ws.wait(DDS_MSECS(50));
      drain();
      if (marths::monotonic_ns() - last_flush > 500'000'000) {
        file.flush();
        last_flush = marths::monotonic_ns();
      }
    }
  } else {
    exit_code = 1;
  }
  // A last look: a SIGTERM from the launcher comes after the others exited,
  // so their final samples are already here.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  drain();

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
  const char* names[7] = {"Target", "Restoring", "ActuatorCommand", "DaqSample", "ServiceStatus", "TestState", "Event"};
  std::string line;
  for (int i = 0; i < 7; ++i) {
    recorded[names[i]] = stats[i].samples.load();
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
