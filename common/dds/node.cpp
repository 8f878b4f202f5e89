#include "common/dds/node.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/security.hpp"

namespace marths {

void add_node_options(CLI::App& app, NodeOptions& o) {
  app.add_option("--test", o.test, "test definition (YAML)")->required();
  app.add_option("--set", o.sets, "override a test field: key.path=value (repeatable)");
  app.add_option("--mode", o.mode, "realtime | lockstep")->check(CLI::IsMember({"realtime", "lockstep"}));
  app.add_option("--dds-config", o.dds_config,
                 "auto (CYCLONEDDS_URI if set, else loopback) | loopback | env | PATH.xml");
  app.add_option("--security", o.security, "DDS Security on, with the certificates of scripts/make_security.sh DIR");
}

int service_main(int argc, char** argv, const char* service, const char* description,
                 const std::function<int(Node&)>& run) {
  CLI::App app{description};
  NodeOptions options;
  add_node_options(app, options);
  CLI11_PARSE(app, argc, argv);
  try {
    Node node(service, options);
    return run(node);
  } catch (const std::exception& e) {
    fmt::print(stderr, "[marths-{}] error: {}\n", service, e.what());
    return 1;
  }
}

std::string resolve_dds_config(const std::string& choice, bool realtime, int recv_priority) {
  if (choice == "env") return {};
  if (choice == "loopback") return qos::loopback_config(realtime, recv_priority);
  if (choice == "auto") {
    const char* uri = std::getenv("CYCLONEDDS_URI");
    return (uri && *uri) ? std::string() : qos::loopback_config(realtime, recv_priority);
  }
  std::ifstream in(choice);
  if (!in) throw ConfigError(fmt::format("--dds-config '{}': cannot open", choice));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Just below the loop threads, so that a sample is delivered as soon as the
// loop sleeps; only where SCHED_FIFO is allowed (Cyclone fails otherwise).
// Only for the services a tick waits on: the controller, the plant, and what
// answers Restoring with Target (numsub, the OpenFresco adapter, excite).
// Not for the services off the loop's path (recorder, launcher, instrument):
// a receive thread of theirs at the same priority takes every sample of the
// test, and SCHED_FIFO does not share the CPU among equals, so numsub's
// receive thread would wait behind the recorder's for its Restoring.
int dds_recv_priority(Mode mode, const TestDefinition& t, std::string_view service) {
  static constexpr std::array<std::string_view, 5> kOnTheLoopsPath{"controller", "plant", "numsub", "openfresco",
                                                                   "excite"};
  if (std::find(kOnTheLoopsPath.begin(), kOnTheLoopsPath.end(), service) == kOnTheLoopsPath.end()) return 0;
  if (mode != Mode::realtime || t.realtime.priority < 10 || !rt::fifo_allowed()) return 0;
  return t.realtime.priority - 5;
}

// Why: the kernel's default preemption model is "none" (Debian's and this
// VM's), so a SCHED_FIFO loop woken on a CPU where a thread of normal
// priority is inside a long system call (a file write of the recorder, a
// page fault, a large copy) waits until that call reaches a preemption
// point. With nothing else on the loops' CPUs there is no such call there.
std::string keep_off_loop_cpus(Mode mode, const TestDefinition& t) {
  if (mode != Mode::realtime || !t.realtime.keep_off_loop_cpus) return {};
  return rt::keep_off_cpus({t.realtime.controller_cpu, t.realtime.plant_cpu});
}

Node::Node(std::string service, const NodeOptions& options)
    : service_(std::move(service)),
      test_(load_test(options.test, options.sets)),
      mode_(parse_mode(options.mode)),
      placement_(keep_off_loop_cpus(mode_, test_)),
      domain_(static_cast<dds_domainid_t>(test_.domain_id),
              resolve_dds_config(options.dds_config, mode_ == Mode::realtime, dds_recv_priority(mode_, test_, service_))),
      participant_(security::make_participant(static_cast<dds_domainid_t>(test_.domain_id), options.security, service_)),
      target_topic(participant_, topic::kTarget),
      restoring_topic(participant_, topic::kRestoring),
      command_topic(participant_, topic::kActuatorCommand),
      daq_topic(participant_, topic::kDaqSample),
      state_topic(participant_, topic::kTestState),
      status_topic_(participant_, topic::kServiceStatus),
      control_topic_(participant_, topic::kTestControl),
      event_topic_(participant_, topic::kEvent),
      status_writer_(participant_, status_topic_, qos::status(test_.name, 2.0 * test_.qos.lease_s)),
      event_writer_(participant_, event_topic_, qos::event(test_.name)),
      control_reader_(participant_, control_topic_, qos::state(test_.name)) {
  if (!placement_.empty()) log("threads but the loop's: " + placement_);
}

Node::~Node() { stop_status(); }

dds::Qos Node::loop_qos(double rate_hz, int depth) const {
  qos::LoopTopic p;
  p.period_s = 1.0 / rate_hz;
  p.deadline_factor = test_.qos.deadline_factor;
  // Target and Restoring, the topics at the step rate, are the ones that
  // cross sites: numsub may run far away, the controller and plant are
  // colocated. A sample of theirs can be a round trip late (lockstep waits
  // for one every step; in realtime a late Target holds the interval), so
  // their deadline allows for the link's expected round trip.
  if (p.deadline_factor > 0.0 && rate_hz == test_.step_rate_hz()) {
    p.deadline_factor += 2.0 * test_.qos.link_latency_s * rate_hz;
  }
  p.depth = depth > 0 ? depth : std::max(16, static_cast<int>(std::ceil(rate_hz)));
  p.lease_s = test_.qos.lease_s;
  p.partition = test_.name;
  return qos::loop_topic(p);
}

void Node::watch(const dds::WriterBase& w, const EndpointStats& s) {
  std::lock_guard lock(mutex_);
  watched_.push_back({&w, nullptr, &s});
}
void Node::watch(const dds::ReaderBase& r, const EndpointStats& s) {
  std::lock_guard lock(mutex_);
  watched_.push_back({nullptr, &r, &s});
}
void Node::watch_loop(const rt::PeriodicLoop& loop) {
  std::lock_guard lock(mutex_);
  loop_ = &loop;
}

void Node::watch_breakdown(const rt::TickBreakdown& breakdown,
                           const std::array<std::string, rt::TickBreakdown::kDeliveryTopics>& delivery_topics) {
  std::lock_guard lock(mutex_);
  if (!breakdown_writer_) {
    breakdown_topic_.emplace(participant_, topic::kLoopBreakdown);
    breakdown_writer_.emplace(participant_, *breakdown_topic_, qos::status(test_.name, 2.0 * test_.qos.lease_s));
  }
  breakdown_ = &breakdown;
  delivery_topics_ = delivery_topics;
}

namespace {
marths_PhaseFigures figures(const Histogram& h) noexcept {
  return {h.count(), h.quantile(0.5), h.quantile(0.99), h.max()};
}
}  // namespace

void Node::publish_breakdown() {
  if (!loop_ || !breakdown_ || !breakdown_writer_) return;
  marths_LoopBreakdown b{};
  copy_bounded(b.service, service_);
  b.site = test_.site;
  b.test_hash = test_.hash;
  b.send_time_ns = wall_ns();
  b.period_ns = loop_->period_ns();
  b.cycles = loop_->cycles();
  b.overruns = loop_->overruns();
  b.overran_ticks = loop_->overran_ticks();
  b.wake_late = figures(loop_->wake_late_histogram());
  b.read = figures(breakdown_->phase(rt::TickBreakdown::kRead));
  b.compute = figures(breakdown_->phase(rt::TickBreakdown::kCompute));
  b.write = figures(breakdown_->phase(rt::TickBreakdown::kWrite));
  for (int i = 0; i < rt::TickBreakdown::kDeliveryTopics; ++i) {
    copy_bounded(b.delivery_topic[i], delivery_topics_[static_cast<std::size_t>(i)]);
    b.delivery[i] = figures(breakdown_->delivery(i));
  }
  b.slowest_tick_ns = breakdown_->slowest_total_ns();
  b.slowest_read_ns = breakdown_->slowest_phase_ns(rt::TickBreakdown::kRead);
  b.slowest_compute_ns = breakdown_->slowest_phase_ns(rt::TickBreakdown::kCompute);
  b.slowest_write_ns = breakdown_->slowest_phase_ns(rt::TickBreakdown::kWrite);
  (void)breakdown_writer_->write(b);
}

void Node::watch_exec(const Histogram& exec, const std::atomic<std::uint64_t>& over_budget) {
  std::lock_guard lock(mutex_);
  exec_ = &exec;
  over_budget_ = &over_budget;
}

void Node::set_detail(const std::string& d) {
  std::lock_guard lock(mutex_);
  detail_ = d;
}

void Node::log(const std::string& message) const {
  std::cerr << fmt::format("[marths-{}] {}\n", service_, message) << std::flush;
}

void Node::event(marths_EventSeverity severity, const std::string& code, const std::string& message,
                 std::uint64_t step) {
  marths_Event e{};
  copy_bounded(e.source, service_);
  e.site = test_.site;
  e.severity = severity;
  copy_bounded(e.code, code);
  e.step = step;
  e.test_hash = test_.hash;
  e.send_time_ns = wall_ns();
  copy_bounded(e.message, message);
  static const char* names[] = {"info", "warning", "error", "fatal"};
  log(fmt::format("{} {}: {}", names[severity], code, message));
  (void)event_writer_.write(e);
}

void Node::publish_status() {
  marths_ServiceStatus st{};
  copy_bounded(st.service, service_);
  st.site = test_.site;
  char host[64] = {};
  (void)gethostname(host, sizeof host - 1);
  copy_bounded(st.host, host);
  st.pid = static_cast<int32_t>(getpid());
  st.test_hash = test_.hash;
  st.send_time_ns = wall_ns();
  st.state = state_.load(std::memory_order_relaxed);
  st.progress = progress_.load(std::memory_order_relaxed);
  st.total = total_.load(std::memory_order_relaxed);
  std::lock_guard lock(mutex_);
  if (loop_) {
    st.loop.cycles = loop_->cycles();
    st.loop.overruns = loop_->overruns();
    const Histogram& p = loop_->period_histogram();
    st.loop.period_min_ns = p.min();
    st.loop.period_p50_ns = p.quantile(0.5);
    st.loop.period_p99_ns = p.quantile(0.99);
    st.loop.period_max_ns = p.max();
    const Histogram& e = loop_->exec_histogram();
    st.loop.exec_p50_ns = e.quantile(0.5);
    st.loop.exec_p99_ns = e.quantile(0.99);
    st.loop.exec_max_ns = e.max();
    st.loop.wake_late_p99_ns = loop_->wake_late_histogram().quantile(0.99);
    st.loop.wake_late_max_ns = loop_->wake_late_histogram().max();
  }
  if (exec_) {
    st.loop.cycles = exec_->count();
    st.loop.overruns = over_budget_->load(std::memory_order_relaxed);
    st.loop.exec_p50_ns = exec_->quantile(0.5);
    st.loop.exec_p99_ns = exec_->quantile(0.99);
    st.loop.exec_max_ns = exec_->max();
  }
  std::uint32_t n = 0;
  for (const Watched& w : watched_) {
    if (n >= 8) break;
    marths_EndpointCounters& c = st.endpoints[n++];
    try {
      const dds::EndpointStatus s = w.writer ? w.writer->status() : w.reader->status();
      c.deadline_missed = s.deadline_missed;
      c.samples_lost = s.samples_lost;
      c.samples_rejected = s.samples_rejected;
      c.matched = s.matched;
    } catch (const dds::DdsError&) {
      // The endpoint is being torn down; report what the node counted.
    }
    copy_bounded(c.topic, w.writer ? w.writer->topic_name() : w.reader->topic_name());
    c.is_writer = w.writer != nullptr;
    c.samples = w.stats->samples.load(std::memory_order_relaxed);
    c.index_gaps = w.stats->index_gaps.load(std::memory_order_relaxed);
    c.latency_p50_ns = w.stats->latency.quantile(0.5);
    c.latency_p99_ns = w.stats->latency.quantile(0.99);
    c.latency_max_ns = w.stats->latency.max();
  }
  st.n_endpoints = n;
  copy_bounded(st.detail, detail_);
  (void)status_writer_.write(st);
  publish_breakdown();
}

void Node::stop_status() {
  stop_status_.store(true);
  if (status_thread_.joinable()) status_thread_.join();
}

void Node::start_status(double period_s) {
  const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(period_s * 1e9));
  status_thread_ = std::thread([this, period] {
    while (!stop_status_.load()) {
      if (status_hook_) status_hook_();
      report_deferred();
      publish_status();
      std::this_thread::sleep_for(period);
    }
  });
}

bool Node::abort_requested() {
  marths_TestControl c;
  while (control_reader_.take(c)) {
    if (c.command == marths_CMD_ABORT) aborted_.store(true);
  }
  return aborted_.load();
}

bool Node::next_command(marths_TestControl& out) noexcept {
  while (control_reader_.take(out)) {
    if (out.test_hash != test_.hash) {
      foreign_hash_.store(out.test_hash, std::memory_order_relaxed);
      foreign_command_.store(static_cast<int>(out.command), std::memory_order_relaxed);
      foreign_commands_.fetch_add(1, std::memory_order_release);
      continue;
    }
    if (out.command == marths_CMD_ABORT) aborted_.store(true);
    return true;
  }
  return false;
}

void Node::report_deferred() {
  const std::uint64_t n = foreign_commands_.load(std::memory_order_acquire);
  if (n == foreign_reported_) return;
  event(marths_SEVERITY_ERROR, "config_mismatch",
        fmt::format("TestControl {} for definition {:016x} refused: this service loaded {:016x}{}",
                    foreign_command_.load(std::memory_order_relaxed), foreign_hash_.load(std::memory_order_relaxed),
                    test_.hash, n - foreign_reported_ > 1 ? fmt::format(" ({} such commands)", n - foreign_reported_) : ""));
  foreign_reported_ = n;
}

bool Node::wait_for_start(const std::vector<const dds::WriterBase*>& writers,
                          const std::vector<const dds::ReaderBase*>& readers) {
  const std::int64_t deadline = monotonic_ns() + static_cast<std::int64_t>(test_.qos.start_timeout_s * 1e9);
  auto unmatched = [&]() -> std::string {
    for (const auto* w : writers)
      if (w->matched() == 0) return w->topic_name() + " (writer: no reader yet)";
    for (const auto* r : readers)
      if (r->matched() == 0) return r->topic_name() + " (reader: no writer yet)";
    return {};
  };
  // Every peer publishes the hash of the definition it loaded (durable, so a
  // late joiner sees it too): one that differs stops the start here, on this
  // side as well as in the launcher, naming the peer and its host.
  dds::Reader<marths_ServiceStatus> peers(participant_, status_topic_, qos::status(test_.name, 2.0 * test_.qos.lease_s));
  auto mismatch = [&]() -> bool {
    marths_ServiceStatus st;
    while (peers.take(st)) {
      if (st.test_hash == test_.hash || service_ == st.service) continue;
      const std::string m = fmt::format("{} on {} (pid {}) loaded test definition {:016x}; this {} loaded {:016x} from {}",
                                        st.service, st.host, st.pid, st.test_hash, service_, test_.hash,
                                        test_.file.string());
      set_state(marths_SERVICE_FAILED);
      set_detail("config_mismatch: " + m);
      event(marths_SEVERITY_ERROR, "config_mismatch", m);
      return true;
    }
    return false;
  };
  std::string missing;
  while (!(missing = unmatched()).empty()) {
    if (mismatch()) return false;
    if (monotonic_ns() > deadline) {
      const std::string m = fmt::format("no peer within {:g} s for {}", test_.qos.start_timeout_s, missing);
      set_state(marths_SERVICE_FAILED);
      set_detail("discovery: " + m);
      event(marths_SEVERITY_ERROR, "discovery", m);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  set_state(marths_SERVICE_READY);
  publish_status();
  for (;;) {
    if (mismatch()) return false;
    marths_TestControl c;
    while (control_reader_.take(c)) {
      if (c.test_hash != test_.hash) {
        event(marths_SEVERITY_ERROR, "config_mismatch",
              fmt::format("TestControl for definition {:016x}, this service loaded {:016x} from {}",
                          c.test_hash, test_.hash, test_.file.string()));
        continue;
      }
      if (c.command == marths_CMD_ABORT) {
        aborted_.store(true);
        return false;
      }
      if (c.command == marths_CMD_START) {
        set_state(marths_SERVICE_RUNNING);
        return true;
      }
    }
    if (monotonic_ns() > deadline) {
      set_state(marths_SERVICE_FAILED);
      event(marths_SEVERITY_ERROR, "start_timeout",
            fmt::format("no TestControl START within {:g} s", test_.qos.start_timeout_s));
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

void Node::finish(marths_ServiceState final_state, const std::vector<const dds::WriterBase*>& flush) {
  set_state(final_state);
  const char* verb = final_state == marths_SERVICE_DONE ? "done" : "stopped";
  if (total_.load() > 0) {
    log(fmt::format("{} after {} of {}", verb, progress_.load(), total_.load()));
  } else {
    log(fmt::format("{} after {} {}", verb, progress_.load(), progress_unit_));
  }
  stop_status();
  report_deferred();
  publish_status();
  // A writer's history dies with its process: wait until every reliable
  // reader (the recorder above all, which may lag behind) has acknowledged.
  const auto bound = static_cast<dds_duration_t>(test_.qos.flush_timeout_s * 1e9);
  for (const auto* w : flush) {
    if (dds_wait_for_acks(w->handle(), bound) != DDS_RETCODE_OK) {
      log(fmt::format("{}: not every reader acknowledged within {:g} s; samples may be missing from the record",
                      w->topic_name(), test_.qos.flush_timeout_s));
    }
  }
  (void)dds_wait_for_acks(status_writer_.handle(), DDS_SECS(2));
  (void)dds_wait_for_acks(event_writer_.handle(), DDS_SECS(2));
}

}  // namespace marths
