#include "services/marths/summary.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

#include "common/dds/topics.hpp"
#include "common/formats/run_summary.hpp"
#include "common/metrics.hpp"

namespace marths::launcher {
namespace {

const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};

double us(std::int64_t ns) { return static_cast<double>(ns) / 1e3; }

formats::Json figures_json(const marths_PhaseFigures& f) {
  return {{"count", f.count}, {"p50", us(f.p50_ns)}, {"p99", us(f.p99_ns)}, {"max", us(f.max_ns)}};
}

// Where the loop's ticks went, in us: each phase's p50/p99/max (to 1 us),
// the delivery of each received topic, and the slowest tick's phases.
formats::Json breakdown_json(const marths_LoopBreakdown& b) {
  formats::Json delivery = formats::Json::object();
  for (int i = 0; i < 2; ++i)
    if (b.delivery_topic[i][0] != '\0') delivery[b.delivery_topic[i]] = figures_json(b.delivery[i]);
  return {{"overran_ticks", b.overran_ticks},
          {"wake_late_us", figures_json(b.wake_late)},
          {"read_us", figures_json(b.read)},
          {"compute_us", figures_json(b.compute)},
          {"write_us", figures_json(b.write)},
          {"delivery_us", delivery},
          {"slowest_tick_us",
           {{"total", us(b.slowest_tick_ns)}, {"read", us(b.slowest_read_ns)}, {"compute", us(b.slowest_compute_ns)},
            {"write", us(b.slowest_write_ns)}}}};
}

// How much the controller slowed the test for late Targets: its slow_down
// Events end in their running totals, "[events=N stretch_s=X stopped_s=Y
// min_rate=Z clips=C]"; the one with the most events is the last.
struct SlowDown {
  unsigned long long events = 0, clips = 0;
  double stretch_s = 0.0, stopped_s = 0.0, min_rate = 1.0;
};
std::optional<SlowDown> slow_down_of(const SummaryInput& in) {
  std::optional<SlowDown> out;
  for (const marths_Event& e : in.events) {
    if (std::strcmp(e.code, "slow_down") != 0 || std::strcmp(e.source, "controller") != 0) continue;
    const char* tail = std::strrchr(e.message, '[');
    SlowDown d;
    if (tail && std::sscanf(tail, "[events=%llu stretch_s=%lf stopped_s=%lf min_rate=%lf clips=%llu]", &d.events,
                            &d.stretch_s, &d.stopped_s, &d.min_rate, &d.clips) == 5 &&
        (!out || d.events >= out->events))
      out = d;
  }
  return out;
}

// The operator's parameter changes: the controller's "parameter" Events
// end in "[name=N old=X new=Y step=S tick=T]".
formats::Json parameter_changes_of(const SummaryInput& in) {
  formats::Json out = formats::Json::array();
  for (const marths_Event& e : in.events) {
    if (std::strcmp(e.code, "parameter") != 0) continue;
    const char* tail = std::strrchr(e.message, '[');
    char name[48] = {};
    double old_value = 0.0, new_value = 0.0;
    unsigned long long step = 0, tick = 0;
    if (tail && std::sscanf(tail, "[name=%47s old=%lf new=%lf step=%llu tick=%llu]", name, &old_value, &new_value,
                            &step, &tick) == 5) {
      out.push_back({{"source", std::string(e.source)}, {"name", std::string(name)}, {"old", old_value},
                     {"new", new_value}, {"step", step}, {"tick", tick},
                     {"time_ns", e.send_time_ns}});
    }
  }
  return out;
}

std::string topic_key(const char* t) {
  std::string s(t);
  return s.rfind("marths_", 0) == 0 ? s.substr(7) : s;
}

struct TopicTotals {
  std::uint64_t written = 0, taken = 0;
  std::uint64_t offered_missed = 0, requested_missed = 0, lost = 0, rejected = 0, gaps = 0;
  bool has_writer = false, has_reader = false;
};

std::map<std::string, TopicTotals> topic_totals(const SummaryInput& in) {
  std::map<std::string, TopicTotals> m;
  for (const auto& [name, st] : in.status) {
    // The recorder is an observer, reported apart: its takes would double
    // the loop's "taken" counts.
    if (name == "recorder") continue;
    for (std::uint32_t i = 0; i < st.n_endpoints && i < 8; ++i) {
      const marths_EndpointCounters& c = st.endpoints[i];
      TopicTotals& t = m[topic_key(c.topic)];
      if (c.is_writer) {
        t.has_writer = true;
        t.written += c.samples;
        t.offered_missed += c.deadline_missed;
      } else {
        t.has_reader = true;
        t.taken += c.samples;
        t.requested_missed += c.deadline_missed;
        t.lost += c.samples_lost;
        t.rejected += c.samples_rejected;
        t.gaps += c.index_gaps;
      }
    }
  }
  return m;
}

// The summary's mode: the run's, or the runner's own name (marths simulate).
std::string mode_text(const SummaryInput& in) { return in.mode_name.empty() ? std::string(to_string(in.mode)) : in.mode_name; }

}  // namespace

std::map<std::string, RecordCount> record_counts(const SummaryInput& in) {
  std::map<std::string, RecordCount> m;
  auto rec = in.status.find("recorder");
  if (rec == in.status.end()) return m;
  for (std::uint32_t i = 0; i < rec->second.n_endpoints && i < 8; ++i) {
    const marths_EndpointCounters& c = rec->second.endpoints[i];
    if (!c.is_writer) m[topic_key(c.topic)].recorded = c.samples;
  }
  for (const auto& [name, st] : in.status) {
    if (name == "recorder") continue;
    for (std::uint32_t i = 0; i < st.n_endpoints && i < 8; ++i) {
      const marths_EndpointCounters& c = st.endpoints[i];
      if (!c.is_writer) continue;
      auto it = m.find(topic_key(c.topic));
      if (it != m.end()) it->second.published = it->second.published.value_or(0) + c.samples;
    }
  }
  return m;
}

StepRow& Record::row(std::uint64_t step) {
  // A corrupt index must not make us allocate without bound.
  if (step > 100'000'000) throw std::runtime_error(fmt::format("step index {} is implausible", step));
  if (step >= rows_.size()) rows_.resize(step + 1);
  return rows_[step];
}

void Record::add_target(const marths_Target& s) {
  StepRow& r = row(s.step);
  if (r.has_target) ++duplicates_;
  r.has_target = true;
  r.t = s.t;
  for (int i = 0; i < 6; ++i) r.x_target[i] = s.x[i];
  r.target_send_ns = s.send_time_ns;
  planned_ = s.last_step + 1;
}

void Record::add_restoring(const marths_Restoring& s) {
  StepRow& r = row(s.step);
  if (r.has_restoring) ++duplicates_;
  else ++restorings_;
  r.has_restoring = true;
  for (int i = 0; i < 6; ++i) {
    r.x_meas[i] = s.x_meas[i];
    r.r_meas[i] = s.r_meas[i];
    r.x_cmd[i] = s.x_cmd[i];
  }
  r.restoring_send_ns = s.send_time_ns;
}

Summary summarize(const Record& rec, const SummaryInput& in) {
  Summary s;
  s.steps_planned = rec.planned();
  s.excited_dof = in.test->ground_motion.direction;
  // Completed: the contiguous run of steps from 0 with both samples.
  const auto& rows = rec.rows();
  std::size_t n = 0;
  while (n < rows.size() && rows[n].has_target && rows[n].has_restoring) ++n;
  s.steps_completed = n;
  const double dt = 1.0 / in.test->sim_rate_hz;
  const auto window = static_cast<std::size_t>(std::max(1L, std::lround(WindowedErrors::kWindowS / dt)));
  s.windows.window_s = static_cast<double>(window) * dt;
  for (const auto& [b, e] : metrics::windows(n, window)) {
    s.windows.start_s.push_back(static_cast<double>(b) * dt);
    s.windows.end_s.push_back(static_cast<double>(e) * dt);
  }
  for (int d = 0; d < 6; ++d) {
    std::vector<double> target(n), meas(n);
    double peak = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      target[k] = rows[k].x_target[d];
      meas[k] = rows[k].x_meas[d];
      peak = std::max(peak, std::abs(target[k]));
    }
    if (peak == 0.0 || n < 3) continue;
    s.rms_error_pct[d] = metrics::rms_error_pct(meas, target);
    s.peak_error_pct[d] = metrics::peak_error_pct(meas, target);
    s.delay_ms[d] = metrics::delay_s(meas, target, dt) * 1e3;
    DofWindows w;
    w.rms_error_pct = metrics::windowed_rms_error_pct(meas, target, window);
    w.target_rms = metrics::windowed_rms(target, window);
    const double whole = metrics::rms(target);
    for (double r : w.target_rms) w.quiet.push_back(r < WindowedErrors::kQuietBelow * whole);
    s.windows.per_dof[static_cast<std::size_t>(d)] = std::move(w);
  }
  if (in.test->evaluation.benchmark_j) {
    std::vector<std::array<double, 6>> xt(n), xm(n), rm(n);
    for (std::size_t k = 0; k < n; ++k) {
      xt[k] = rows[k].x_target;
      xm[k] = rows[k].x_meas;
      rm[k] = rows[k].r_meas;
    }
    try {
      s.benchmark = evaluate_benchmark(*in.test, xt, xm, rm);
    } catch (const std::exception& e) {
      s.benchmark_error = e.what();
    }
  }
  return s;
}

void write_timeseries(const Record& rec, const std::filesystem::path& file) {
  std::ofstream f(file);
  if (!f) throw std::runtime_error(fmt::format("cannot write {}", file.string()));
  f << "t";
  for (const char* col : {"x_target", "x_meas", "r_meas"})
    for (int i = 0; i < 6; ++i) f << ',' << col << '_' << i;
  f << '\n';
  for (const StepRow& r : rec.rows()) {
    if (!r.has_target || !r.has_restoring) break;
    // Full precision: the step (1/1024 s = 976.5625 us) is not a whole number of microseconds.
    f << fmt::format("{}", r.t);
    for (double v : r.x_target) f << fmt::format(",{:.9g}", v);
    for (double v : r.x_meas) f << fmt::format(",{:.9g}", v);
    for (double v : r.r_meas) f << fmt::format(",{:.9g}", v);
    f << '\n';
  }
}

void write_summary_json(const Summary& s, const SummaryInput& in, const std::filesystem::path& file) {
  using formats::Json;
  const TestDefinition& t = *in.test;
  formats::RunSummary r;
  r.test = t.name;
  r.definition = t.file.string();
  r.test_hash = t.hash;
  r.mode = mode_text(in);
  r.security = in.security;
  r.completed = in.failure.empty() && s.steps_completed == s.steps_planned && s.steps_planned > 0;
  if (!in.failure.empty()) r.failure = in.failure;
  r.sim_rate_hz = t.sim_rate_hz;
  r.control_rate_hz = t.control_rate_hz;
  r.steps_planned = s.steps_planned;
  r.steps_completed = s.steps_completed;
  r.simulated_time_s = static_cast<double>(s.steps_completed) / t.sim_rate_hz;
  r.wall_time_s = in.wall_s;
  if (in.wall_s > 0) r.real_time_factor = r.simulated_time_s / in.wall_s;
  r.ground_motion = {t.ground_motion.file.string(), t.ground_motion.scale, kDof[t.ground_motion.direction]};
  r.excited_dof = kDof[s.excited_dof];
  auto finite = [](const std::optional<double>& v) -> std::optional<double> {
    return v && std::isfinite(*v) ? v : std::nullopt;
  };
  for (std::size_t d = 0; d < 6; ++d)
    r.per_dof[d] = {finite(s.rms_error_pct[d]), finite(s.peak_error_pct[d]), finite(s.delay_ms[d])};
  {
    const WindowedErrors& w = s.windows;
    Json per = Json::object();
    for (std::size_t d = 0; d < 6; ++d) {
      if (!w.per_dof[d]) {
        per[kDof[d]] = nullptr;
        continue;
      }
      const DofWindows& x = *w.per_dof[d];
      Json pct = Json::array(), rms = Json::array(), quiet = Json::array();
      for (std::size_t i = 0; i < x.rms_error_pct.size(); ++i) {
        pct.push_back(formats::number(x.rms_error_pct[i]));
        rms.push_back(formats::number(x.target_rms[i]));
        quiet.push_back(static_cast<bool>(x.quiet[i]));
      }
      per[kDof[d]] = {{"rms_error_pct", pct}, {"target_rms", rms}, {"quiet", quiet}};
    }
    Json start = Json::array(), end = Json::array();
    for (double v : w.start_s) start.push_back(formats::number(v));
    for (double v : w.end_s) end.push_back(formats::number(v));
    r.windows = {{"window_s", formats::number(w.window_s)}, {"quiet_below", WindowedErrors::kQuietBelow},
                 {"start_s", start}, {"end_s", end}, {"per_dof", per}};
  }
  if (const auto sd = slow_down_of(in)) {
    r.slow_down = {{"events", sd->events}, {"stretch_s", sd->stretch_s}, {"stopped_s", sd->stopped_s},
                   {"min_rate", sd->min_rate}, {"hard_clips", sd->clips}};
  }  // else null: lockstep, or never slowed
  r.parameter_changes = parameter_changes_of(in);
  const auto totals = topic_totals(in);
  r.deadline_missed = Json::object();
  r.samples_lost = Json::object();
  r.index_gaps = Json::object();
  for (const auto& [topic, tt] : totals) {
    r.deadline_missed[topic] = {{"offered", tt.offered_missed}, {"requested", tt.requested_missed}};
    // Offered side: written but never taken by the reader; requested side:
    // what DDS itself reports lost at the reader.
    const std::uint64_t unseen = tt.written > tt.taken ? tt.written - tt.taken : 0;
    r.samples_lost[topic] = {{"offered", tt.has_reader && tt.has_writer ? Json(unseen) : Json(nullptr)},
                             {"requested", tt.lost},
                             {"samples_written", tt.written},
                             {"samples_taken", tt.taken},
                             {"rejected", tt.rejected}};
    r.index_gaps[topic] = tt.gaps;
  }
  r.latency = Json::object();
  for (const auto& [name, st] : in.status) {
    for (std::uint32_t i = 0; i < st.n_endpoints && i < 8; ++i) {
      const marths_EndpointCounters& c = st.endpoints[i];
      if (c.is_writer || c.latency_max_ns == 0) continue;
      // At the controller, DaqSample (command out -> scan in) and Target
      // (Restoring out -> next Target in) are round trips on one clock.
      // Others are one way: meaningful on one host or with synchronised clocks.
      const std::string key = topic_key(c.topic);
      const bool round_trip = std::string(name) == "controller" && (key == "DaqSample" || key == "Target");
      r.latency[fmt::format("{}/{}", name, key)] = {{"kind", round_trip ? "round_trip" : "one_way"},
                                                    {"p50_us", us(c.latency_p50_ns)},
                                                    {"p99_us", us(c.latency_p99_ns)},
                                                    {"max_us", us(c.latency_max_ns)}};
    }
  }
  r.loops = Json::object();
  for (const auto& [name, st] : in.status) {
    if (st.loop.cycles == 0) continue;
    const marths_LoopStats& l = st.loop;
    r.loops[name] = {{"cycles", l.cycles},
                     {"overruns", l.overruns},
                     {"period_us",
                      {{"min", us(l.period_min_ns)}, {"p50", us(l.period_p50_ns)}, {"p99", us(l.period_p99_ns)},
                       {"max", us(l.period_max_ns)}}},
                     {"exec_us", {{"p50", us(l.exec_p50_ns)}, {"p99", us(l.exec_p99_ns)}, {"max", us(l.exec_max_ns)}}},
                     {"wake_late_us", {{"p99", us(l.wake_late_p99_ns)}, {"max", us(l.wake_late_max_ns)}}}};
    if (const auto b = in.breakdown.find(name); b != in.breakdown.end()) r.loops[name]["breakdown"] = breakdown_json(b->second);
  }
  r.services = Json::object();
  for (const auto& [name, code] : in.exit_codes) {
    auto it = in.status.find(name);
    const bool seen = it != in.status.end();
    r.services[name] = {{"exit_code", code},
                        {"state", seen ? Json(state_name(it->second.state)) : Json(nullptr)},
                        {"host", seen ? Json(std::string(it->second.host)) : Json(nullptr)},
                        {"pid", seen ? Json(it->second.pid) : Json(nullptr)}};
  }
  if (!in.record_file.empty()) {
    auto code = in.exit_codes.find("recorder");
    Json topics = Json::object();
    for (const auto& [topic, c] : record_counts(in))
      topics[topic] = {{"recorded", c.recorded}, {"published", c.published ? Json(*c.published) : Json(nullptr)}};
    r.recorder = {{"file", in.record_file},
                  {"exit_code", code != in.exit_codes.end() ? Json(code->second) : Json(nullptr)},
                  {"topics", topics}};
  }
  static const char* sev[] = {"info", "warning", "error", "fatal"};
  r.events = Json::array();
  for (const marths_Event& e : in.events)
    r.events.push_back({{"source", std::string(e.source)}, {"severity", sev[e.severity]},
                        {"code", std::string(e.code)}, {"step", e.step}, {"message", std::string(e.message)}});
  if (s.benchmark) {
    const BenchmarkEvaluation& b = *s.benchmark;
    Json j = Json::object();
    for (int i = 0; i < 9; ++i) {
      const double v = b.j[static_cast<std::size_t>(i)];
      j[fmt::format("J{}", i + 1)] = std::isfinite(v) ? Json(v) : Json(nullptr);
    }
    r.benchmark_j = {{"criteria", j},
                     {"steps", b.steps},
                     {"complete", b.steps == s.steps_planned},
                     {"reconstruction_error", b.reconstruction_error},
                     {"reference_peak_m", b.reference_peak_m},
                     {"reference", b.reference},
                     {"units", "J1 ms; J2-J9 %"}};
  } else if (!s.benchmark_error.empty()) {
    r.benchmark_j = {{"error", s.benchmark_error}};
  }
  formats::write_run_summary(file, r);
}

void print_summary(const Summary& s, const SummaryInput& in, std::ostream& out) {
  const TestDefinition& t = *in.test;
  const int d = s.excited_dof;
  auto num = [](const std::optional<double>& v, const char* f) {
    return v ? fmt::format(fmt::runtime(f), *v) : std::string("n/a");
  };
  out << fmt::format("\n{}: {} of {} steps ({} mode, sim {:g} Hz, control {:g} Hz) in {:.1f} s\n", t.name,
                     s.steps_completed, s.steps_planned, mode_text(in), t.sim_rate_hz, t.control_rate_hz,
                     in.wall_s);
  out << fmt::format("  tracking of {}: RMS error {} % (Eq. 5), peak error {} %, delay J1 {} ms\n", kDof[d],
                     num(s.rms_error_pct[d], "{:.3f}"), num(s.peak_error_pct[d], "{:.2f}"),
                     num(s.delay_ms[d], "{:.2f}"));
  if (s.benchmark) {
    const auto& j = s.benchmark->j;
    out << fmt::format("  RTHS benchmark over {} steps: J1 {:.1f} ms, J2 {:.3f} %, J3 {:.3f} %, J4 {:.3f} %, J5 {:.3f} %, "
                       "J6 {:.3f} %, J7 {:.3f} %, J8 {:.3f} %, J9 {:.3f} %\n",
                       s.benchmark->steps, j[0], j[1], j[2], j[3], j[4], j[5], j[6], j[7], j[8]);
  } else if (!s.benchmark_error.empty()) {
    out << fmt::format("  RTHS benchmark criteria not computed: {}\n", s.benchmark_error);
  }
  if (const auto sd = slow_down_of(in)) {
    out << fmt::format("  late Targets: {} slow-downs stretched the test by {:.3f} s ({:.3f} s at rest), lowest rate {:.3f}\n",
                       sd->events, sd->stretch_s, sd->stopped_s, sd->min_rate);
  }
  for (const auto& [topic, tt] : topic_totals(in)) {
    out << fmt::format("  {:<16} written {:>8}  taken {:>8}  deadline missed offered {:>5} requested {:>5}  lost {}\n",
                       topic, tt.written, tt.taken, tt.offered_missed, tt.requested_missed, tt.lost);
  }
  if (!in.record_file.empty()) {
    std::string line;
    for (const auto& [topic, c] : record_counts(in)) {
      line += c.published ? fmt::format(" {} {}/{}", topic, c.recorded, *c.published) : fmt::format(" {} {}", topic, c.recorded);
    }
    out << fmt::format("  record {} (recorded/published):{}\n", in.record_file, line.empty() ? " no recorder status" : line);
  }
  for (const auto& [name, b] : in.breakdown) {
    auto f = [](const marths_PhaseFigures& p) {
      return fmt::format("{:.0f}/{:.0f}/{:.0f}", us(p.p50_ns), us(p.p99_ns), us(p.max_ns));
    };
    std::string delivery;
    for (int i = 0; i < 2; ++i)
      if (b.delivery_topic[i][0] != '\0') delivery += fmt::format(", {} delivery {}", b.delivery_topic[i], f(b.delivery[i]));
    out << fmt::format("  loop {} tick p50/p99/max us: wake-up late {}, read {}, compute {}, write {}{}\n", name,
                       f(b.wake_late), f(b.read), f(b.compute), f(b.write), delivery);
  }
  out << std::flush;
}

}  // namespace marths::launcher
