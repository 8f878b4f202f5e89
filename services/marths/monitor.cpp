#include "services/marths/monitor.hpp"

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/security.hpp"
#include "common/config.hpp"
#include "common/dds/dds.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"
#include "common/dds/topics.hpp"

namespace marths::launcher {
namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

std::string topic_key(const char* t) {
  std::string s(t);
  return s.rfind("marths_", 0) == 0 ? s.substr(7) : s;
}

const char* phase_name(marths_TestPhase p) {
  static const char* names[] = {"idle", "armed", "running", "held", "ramp_down", "done", "aborted"};
  return (p >= 0 && p <= 6) ? names[p] : "?";
}
const char* severity_name(marths_EventSeverity s) {
  static const char* names[] = {"info", "warning", "error", "fatal"};
  return (s >= 0 && s <= 3) ? names[s] : "?";
}

std::string js(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\', out += c;
    else if (static_cast<unsigned char>(c) < 0x20) out += fmt::format("\\u{:04x}", c);
    else out += c;
  }
  return out + "\"";
}
double us(std::int64_t ns) { return static_cast<double>(ns) / 1e3; }

}  // namespace

MonitorView MonitorModel::update(std::int64_t now_ns, const std::map<std::string, ServiceView>& services) {
  MonitorView v;
  v.services = services;
  for (const auto& [name, sv] : services) {
    const marths_ServiceStatus& st = sv.status;
    const bool observer = name == "recorder";
    for (std::uint32_t i = 0; i < st.n_endpoints && i < 8; ++i) {
      const marths_EndpointCounters& c = st.endpoints[i];
      TopicView& t = v.topics[topic_key(c.topic)];
      if (c.is_writer) {
        t.has_writer = true;
        t.written += c.samples;
        t.offered_missed += c.deadline_missed;
        continue;
      }
      // The recorder reads with no deadline; its takes are shown apart.
      if (observer) {
        t.recorded += c.samples;
        t.lost += c.samples_lost;
        continue;
      }
      t.taken += c.samples;
      t.requested_missed += c.deadline_missed;
      t.lost += c.samples_lost;
      t.rejected += c.samples_rejected;
      t.gaps += c.index_gaps;
      t.latency_p50_ns = std::max(t.latency_p50_ns, c.latency_p50_ns);
      t.latency_p99_ns = std::max(t.latency_p99_ns, c.latency_p99_ns);
      t.latency_max_ns = std::max(t.latency_max_ns, c.latency_max_ns);
    }
  }
  Snapshot snap{now_ns, {}, {}};
  for (auto& [name, t] : v.topics) {
    snap.written[name] = t.written;
    snap.missed[name] = t.offered_missed + t.requested_missed;
    v.missed_total += t.offered_missed + t.requested_missed;
  }
  const Snapshot* prev = history_.empty() ? nullptr : &history_.back();
  // The oldest snapshot still inside the window is the base of "recent".
  while (history_.size() > 1 && now_ns - history_[1].t_ns >= window_ns_) history_.pop_front();
  const Snapshot* base = history_.empty() ? nullptr : &history_.front();
  for (auto& [name, t] : v.topics) {
    if (prev && now_ns > prev->t_ns) {
      auto it = prev->written.find(name);
      const std::uint64_t before = it != prev->written.end() ? it->second : 0;
      if (t.written >= before)
        t.rate_hz = static_cast<double>(t.written - before) / (static_cast<double>(now_ns - prev->t_ns) / 1e9);
    }
    const std::uint64_t missed = snap.missed[name];
    std::uint64_t before = 0;
    if (base) {
      auto it = base->missed.find(name);
      before = it != base->missed.end() ? it->second : 0;
    }
    t.missed_recent = missed >= before ? missed - before : missed;
    v.missed_recent += t.missed_recent;
  }
  history_.push_back(std::move(snap));
  return v;
}

std::string to_json(const MonitorView& v, double elapsed_s, const std::string& test, int domain,
                    const marths_TestState* state, const std::vector<marths_Event>& new_events) {
  std::string j = fmt::format("{{\"time_ns\": {}, \"elapsed_s\": {:.3f}, \"test\": {}, \"domain\": {}", wall_ns(),
                              elapsed_s, js(test), domain);
  if (state) {
    // TestState is published on a change of phase; the step it carries is
    // the step of that change. The test's step now is the controller's
    // progress (its loop answers every Target), which ServiceStatus carries.
    std::uint64_t step = state->step;
    if (auto it = v.services.find("controller"); it != v.services.end())
      step = std::max<std::uint64_t>(step, it->second.status.progress);
    j += fmt::format(", \"phase\": {}, \"step\": {}, \"phase_step\": {}, \"reason\": {}",
                     js(phase_name(state->phase)), step, state->step, js(state->reason));
  } else {
    j += ", \"phase\": null, \"step\": null, \"reason\": null";
  }
  j += fmt::format(", \"deadline_missed_total\": {}, \"deadline_missed_recent\": {}", v.missed_total, v.missed_recent);
  j += ", \"services\": {";
  bool first = true;
  for (const auto& [name, sv] : v.services) {
    const marths_ServiceStatus& s = sv.status;
    const marths_LoopStats& l = s.loop;
    // A service in lockstep (or not yet started) runs no timed loop: null,
    // not a row of zeros that reads like a measurement.
    const std::string loop =
        l.cycles == 0
            ? std::string("null")
            : fmt::format("{{\"cycles\": {}, \"overruns\": {}, \"period_us\": {{\"min\": {:.1f}, \"p50\": {:.1f}, "
                          "\"p99\": {:.1f}, \"max\": {:.1f}}}, \"exec_us\": {{\"p50\": {:.1f}, \"p99\": {:.1f}, "
                          "\"max\": {:.1f}}}, \"wake_late_us\": {{\"p99\": {:.1f}, \"max\": {:.1f}}}}}",
                          l.cycles, l.overruns, us(l.period_min_ns), us(l.period_p50_ns), us(l.period_p99_ns),
                          us(l.period_max_ns), us(l.exec_p50_ns), us(l.exec_p99_ns), us(l.exec_max_ns),
                          us(l.wake_late_p99_ns), us(l.wake_late_max_ns));
    j += fmt::format(
        "{}{}: {{\"state\": {}, \"host\": {}, \"pid\": {}, \"alive\": {}, \"age_s\": {:.3f}, \"progress\": {}, "
        "\"total\": {}, \"test_hash\": \"{:016x}\", \"loop\": {}, \"detail\": {}}}",
        first ? "" : ", ", js(name), js(state_name(s.state)), js(s.host), s.pid, sv.alive ? "true" : "false", sv.age_s,
        s.progress, s.total, s.test_hash, loop, js(s.detail));
    first = false;
  }
  j += "}, \"topics\": {";
  first = true;
  for (const auto& [name, t] : v.topics) {
    j += fmt::format(
        "{}{}: {{\"written\": {}, \"taken\": {}, \"recorded\": {}, \"rate_hz\": {:.1f}, \"deadline_missed\": "
        "{{\"offered\": {}, \"requested\": {}, \"recent\": {}}}, \"samples_lost\": {}, \"samples_rejected\": {}, "
        "\"index_gaps\": {}, \"latency_us\": {{\"p50\": {:.1f}, \"p99\": {:.1f}, \"max\": {:.1f}}}}}",
        first ? "" : ", ", js(name), t.written, t.taken, t.recorded, t.rate_hz, t.offered_missed, t.requested_missed,
        t.missed_recent, t.lost, t.rejected, t.gaps, us(t.latency_p50_ns), us(t.latency_p99_ns),
        us(t.latency_max_ns));
    first = false;
  }
  j += "}, \"events\": [";
  for (std::size_t i = 0; i < new_events.size(); ++i) {
    const marths_Event& e = new_events[i];
    j += fmt::format("{}{{\"source\": {}, \"severity\": {}, \"code\": {}, \"step\": {}, \"message\": {}}}",
                     i ? ", " : "", js(e.source), js(severity_name(e.severity)), js(e.code), e.step, js(e.message));
  }
  return j + "]}";
}

std::string to_table(const MonitorView& v, double elapsed_s, const std::string& test, int domain,
                     const marths_TestState* state, const std::vector<marths_Event>& recent_events) {
  std::string o = fmt::format("marths monitor: test {} on domain {}   {:.0f} s", test, domain, elapsed_s);
  if (state) o += fmt::format("   phase {} at step {}{}", phase_name(state->phase), state->step,
                              state->reason[0] ? fmt::format(" ({})", state->reason) : std::string());
  o += fmt::format("\ndeadline misses: {} total, {} in the last 5 s\n\n", v.missed_total, v.missed_recent);
  o += fmt::format("{:<11} {:<9} {:<16} {:>7} {:<6} {:>6} {:>15} {:>9} {:>9} {:>9} {:>8} {:>8}\n", "SERVICE", "STATE",
                   "HOST", "PID", "ALIVE", "AGE s", "PROGRESS", "CYCLES", "OVERRUNS", "PER p99", "EXEC p99", "LATE max");
  for (const auto& [name, sv] : v.services) {
    const marths_ServiceStatus& s = sv.status;
    o += fmt::format("{:<11} {:<9} {:<16.16} {:>7} {:<6} {:>6.1f} {:>15} {:>9} {:>9} {:>7.0f}us {:>6.0f}us {:>6.0f}us\n",
                     name, state_name(s.state), s.host, s.pid, sv.alive ? "yes" : "NO", sv.age_s,
                     s.total ? fmt::format("{}/{}", s.progress, s.total) : std::to_string(s.progress), s.loop.cycles,
                     s.loop.overruns, us(s.loop.period_p99_ns), us(s.loop.exec_p99_ns), us(s.loop.wake_late_max_ns));
  }
  o += fmt::format("\n{:<16} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>6} {:>6} {:>5} {:>9} {:>9} {:>9}\n", "TOPIC",
                   "WRITTEN", "TAKEN", "RECORDED", "RATE Hz", "MISS off", "MISS req", "RECENT", "LOST", "GAPS",
                   "LAT p50", "LAT p99", "LAT max");
  for (const auto& [name, t] : v.topics) {
    o += fmt::format("{:<16} {:>9} {:>9} {:>9} {:>9.0f} {:>8} {:>8} {:>6} {:>6} {:>5} {:>7.0f}us {:>7.0f}us {:>7.0f}us\n",
                     name, t.written, t.taken, t.recorded, t.rate_hz, t.offered_missed, t.requested_missed,
                     t.missed_recent, t.lost, t.gaps, us(t.latency_p50_ns), us(t.latency_p99_ns),
                     us(t.latency_max_ns));
  }
  if (!recent_events.empty()) {
    o += "\nEVENTS\n";
    for (const marths_Event& e : recent_events)
      o += fmt::format("  [{}] {} {} (step {}): {}\n", e.source, severity_name(e.severity), e.code, e.step, e.message);
  }
  return o;
}

namespace {

// The test has ended (DONE or ABORTED) and every service seen has said its
// last word (DONE or FAILED) or is gone: nothing more will change.
bool test_over(const marths_TestState* st, const std::map<std::string, ServiceView>& services) {
  if (!st || (st->phase != marths_PHASE_DONE && st->phase != marths_PHASE_ABORTED)) return false;
  for (const auto& [name, v] : services) {
    const bool final = v.status.state == marths_SERVICE_DONE || v.status.state == marths_SERVICE_FAILED;
    if (v.alive && !final) return false;
  }
  return !services.empty();
}

}  // namespace

int monitor(const MonitorOptions& o) {
  int domain = o.domain;
  std::string partition = o.partition;
  double stale_s = 2.0;
  if (!o.test.empty()) {
    const TestDefinition t = load_test(o.test, o.sets);
    if (domain < 0) domain = t.domain_id;
    if (partition.empty()) partition = t.name;
    stale_s = std::max(2.0, 2.0 * t.qos.lease_s);
  }
  if (domain < 0 || partition.empty()) {
    throw ConfigError("marths monitor: give --test TEST.yaml, or both --domain N and --partition NAME");
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);

  dds::Domain dom(static_cast<dds_domainid_t>(domain), resolve_dds_config(o.dds_config));
  dds::Participant pp = security::make_participant(static_cast<dds_domainid_t>(domain), o.security, "monitor");
  dds::Topic<marths_ServiceStatus> status_topic(pp, topic::kServiceStatus);
  dds::Topic<marths_Event> event_topic(pp, topic::kEvent);
  dds::Topic<marths_TestState> state_topic(pp, topic::kTestState);
  // No liveliness request: whatever lease a writer offers, this reader
  // matches it, and still sees the instance go NOT_ALIVE when it lapses.
  dds::Reader<marths_ServiceStatus> status_reader(pp, status_topic, qos::state(partition));
  dds::Reader<marths_Event> event_reader(pp, event_topic, qos::event(partition));
  dds::Reader<marths_TestState> state_reader(pp, state_topic, qos::state(partition));

  std::map<std::string, ServiceView> services;
  std::map<std::string, std::int64_t> last_seen;
  std::vector<marths_Event> recent_events;
  std::optional<marths_TestState> state;
  MonitorModel model;
  const std::int64_t t0 = monotonic_ns();
  const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / std::max(0.1, o.refresh_hz)));
  auto next = std::chrono::steady_clock::now();
  const bool tty = isatty(1);
  int exit_code = 0;
  while (!g_stop) {
    for (;;) {
      marths_ServiceStatus s{};
      void* buf[1] = {&s};
      dds_sample_info_t info;
      const dds_return_t n = dds_take(status_reader.handle(), buf, &info, 1, 1);
      if (n < 0) throw dds::DdsError("dds_take ServiceStatus", n);
      if (n == 0) break;
      ServiceView& v = services[s.service];
      if (info.valid_data) {
        v.status = s;
        last_seen[s.service] = monotonic_ns();
      }
      v.alive = info.instance_state == DDS_IST_ALIVE;
    }
    std::vector<marths_Event> new_events;
    for (marths_Event e; event_reader.take(e);) new_events.push_back(e);
    for (marths_TestState ts; state_reader.take(ts);) state = ts;
    recent_events.insert(recent_events.end(), new_events.begin(), new_events.end());
    if (recent_events.size() > 8) recent_events.erase(recent_events.begin(), recent_events.end() - 8);

    const std::int64_t now = monotonic_ns();
    for (auto& [name, v] : services) {
      v.age_s = static_cast<double>(now - last_seen[name]) / 1e9;
      if (v.age_s > stale_s) v.alive = false;
    }
    const MonitorView view = model.update(now, services);
    const double elapsed = static_cast<double>(now - t0) / 1e9;
    const marths_TestState* st = state ? &*state : nullptr;
    if (o.json) {
      std::cout << to_json(view, elapsed, partition, domain, st, new_events) << '\n' << std::flush;
    } else {
      // ANSI home + clear, then the whole table: no curses needed.
      std::cout << (tty ? "\x1b[H\x1b[2J" : "\n") << to_table(view, elapsed, partition, domain, st, recent_events)
                << std::flush;
    }
    if (o.fail_on_miss && view.missed_total > 0) {
      std::cerr << fmt::format("marths monitor: {} deadline miss(es) on", view.missed_total);
      for (const auto& [name, t] : view.topics)
        if (t.offered_missed + t.requested_missed > 0)
          std::cerr << fmt::format(" {} (offered {}, requested {})", name, t.offered_missed, t.requested_missed);
      std::cerr << '\n';
      exit_code = 3;
      break;
    }
    if (o.duration_s > 0 && elapsed >= o.duration_s) break;
    if (!o.follow && test_over(st, services)) {
      std::cerr << fmt::format("marths monitor: test {} {} at step {}; every service has stopped (--follow keeps "
                               "watching for the next test)\n",
                               partition, phase_name(st->phase), st->step);
      break;
    }
    next += period;
    std::this_thread::sleep_until(next);
  }
  return exit_code;
}

}  // namespace marths::launcher
