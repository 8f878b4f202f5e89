#include "services/marths/summary.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

#include "common/dds/topics.hpp"
#include "common/metrics.hpp"

namespace marths::launcher {
namespace {

const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) out += fmt::format("\\u{:04x}", c);
        else out += c;
    }
  }
  return out + "\"";
}

std::string json_number(const std::optional<double>& v) {
  if (!v || !std::isfinite(*v)) return "null";
  return fmt::format("{:.6g}", *v);
}

double us(std::int64_t ns) { return static_cast<double>(ns) / 1e3; }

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
    f << fmt::format("{:.6f}", r.t);
    for (double v : r.x_target) f << fmt::format(",{:.9g}", v);
    for (double v : r.x_meas) f << fmt::format(",{:.9g}", v);
    for (double v : r.r_meas) f << fmt::format(",{:.9g}", v);
    f << '\n';
  }
}

void write_summary_json(const Summary& s, const SummaryInput& in, const std::filesystem::path& file) {
  const TestDefinition& t = *in.test;
  std::string j = "{\n";
  auto kv = [&](const std::string& k, const std::string& v, bool comma = true) {
    j += fmt::format("  {}: {}{}\n", json_string(k), v, comma ? "," : "");
  };
  const bool completed = in.failure.empty() && s.steps_completed == s.steps_planned && s.steps_planned > 0;
  kv("test", json_string(t.name));
  kv("definition", json_string(t.file.string()));
  kv("test_hash", json_string(fmt::format("{:016x}", t.hash)));
  kv("mode", json_string(to_string(in.mode)));
  kv("result", json_string(completed ? "completed" : "failed"));
  kv("failure", in.failure.empty() ? "null" : json_string(in.failure));
  kv("sim_rate_hz", fmt::format("{:g}", t.sim_rate_hz));
  kv("control_rate_hz", fmt::format("{:g}", t.control_rate_hz));
  kv("steps_planned", std::to_string(s.steps_planned));
  kv("steps_completed", std::to_string(s.steps_completed));
  const double sim_s = static_cast<double>(s.steps_completed) / t.sim_rate_hz;
  kv("simulated_time_s", fmt::format("{:.6g}", sim_s));
  kv("wall_time_s", fmt::format("{:.6g}", in.wall_s));
  kv("real_time_factor", in.wall_s > 0 ? fmt::format("{:.4g}", sim_s / in.wall_s) : "null");
  kv("ground_motion", fmt::format("{{\"file\": {}, \"scale\": {:g}, \"direction\": \"{}\"}}",
                                  json_string(t.ground_motion.file.string()), t.ground_motion.scale,
                                  kDof[t.ground_motion.direction]));
  kv("excited_dof", json_string(kDof[s.excited_dof]));
  kv("rms_error_pct", json_number(s.rms_error_pct[s.excited_dof]));
  kv("peak_error_pct", json_number(s.peak_error_pct[s.excited_dof]));
  kv("j1_delay_ms", json_number(s.delay_ms[s.excited_dof]));
  if (const auto sd = slow_down_of(in)) {
    kv("slow_down", fmt::format("{{\"events\": {}, \"stretch_s\": {:.6g}, \"stopped_s\": {:.6g}, \"min_rate\": {:.6g}, "
                                "\"hard_clips\": {}}}",
                                sd->events, sd->stretch_s, sd->stopped_s, sd->min_rate, sd->clips));
  } else {
    kv("slow_down", "null");  // lockstep, or never slowed
  }
  {
    std::string per = "{";
    for (int d = 0; d < 6; ++d) {
      per += fmt::format("{}\"{}\": {{\"rms_error_pct\": {}, \"peak_error_pct\": {}, \"j1_delay_ms\": {}}}",
                         d ? ", " : "", kDof[d], json_number(s.rms_error_pct[d]),
                         json_number(s.peak_error_pct[d]), json_number(s.delay_ms[d]));
    }
    kv("per_dof", per + "}");
  }
  const auto totals = topic_totals(in);
  {
    std::string dm = "{", sl = "{", gaps = "{";
    bool first = true;
    for (const auto& [topic, tt] : totals) {
      const std::string sep = first ? "" : ", ";
      first = false;
      dm += fmt::format("{}\"{}\": {{\"offered\": {}, \"requested\": {}}}", sep, topic, tt.offered_missed,
                        tt.requested_missed);
      // Offered side: written but never taken by the reader; requested side:
      // what DDS itself reports lost at the reader.
      const std::uint64_t unseen = tt.written > tt.taken ? tt.written - tt.taken : 0;
      sl += fmt::format("{}\"{}\": {{\"offered\": {}, \"requested\": {}, \"samples_written\": {}, "
                        "\"samples_taken\": {}, \"rejected\": {}}}",
                        sep, topic, tt.has_reader && tt.has_writer ? std::to_string(unseen) : "null", tt.lost,
                        tt.written, tt.taken, tt.rejected);
      gaps += fmt::format("{}\"{}\": {}", sep, topic, tt.gaps);
    }
    kv("deadline_missed", dm + "}");
    kv("samples_lost", sl + "}");
    kv("index_gaps", gaps + "}");
  }
  {
    std::string lat = "{";
    bool first = true;
    for (const auto& [name, st] : in.status) {
      for (std::uint32_t i = 0; i < st.n_endpoints && i < 8; ++i) {
        const marths_EndpointCounters& c = st.endpoints[i];
        if (c.is_writer || c.latency_max_ns == 0) continue;
        // At the controller, DaqSample (command out -> scan in) and Target
        // (Restoring out -> next Target in) are round trips on one clock.
        // Others are one way: meaningful on one host or with synchronised clocks.
        const std::string key = topic_key(c.topic);
        const bool round_trip = std::string(name) == "controller" && (key == "DaqSample" || key == "Target");
        lat += fmt::format("{}\"{}/{}\": {{\"kind\": \"{}\", \"p50_us\": {:.1f}, \"p99_us\": {:.1f}, \"max_us\": {:.1f}}}",
                           first ? "" : ", ", name, key, round_trip ? "round_trip" : "one_way",
                           static_cast<double>(c.latency_p50_ns) / 1e3, static_cast<double>(c.latency_p99_ns) / 1e3,
                           static_cast<double>(c.latency_max_ns) / 1e3);
        first = false;
      }
    }
    kv("latency", lat + "}");
  }
  {
    std::string loops = "{";
    bool first = true;
    for (const auto& [name, st] : in.status) {
      if (st.loop.cycles == 0) continue;
      const marths_LoopStats& l = st.loop;
      loops += fmt::format(
          "{}\"{}\": {{\"cycles\": {}, \"overruns\": {}, \"period_us\": {{\"min\": {:.1f}, \"p50\": {:.1f}, "
          "\"p99\": {:.1f}, \"max\": {:.1f}}}, \"exec_us\": {{\"p50\": {:.1f}, \"p99\": {:.1f}, \"max\": {:.1f}}}, "
          "\"wake_late_us\": {{\"p99\": {:.1f}, \"max\": {:.1f}}}}}",
          first ? "" : ", ", name, l.cycles, l.overruns, us(l.period_min_ns), us(l.period_p50_ns),
          us(l.period_p99_ns), us(l.period_max_ns), us(l.exec_p50_ns), us(l.exec_p99_ns), us(l.exec_max_ns),
          us(l.wake_late_p99_ns), us(l.wake_late_max_ns));
      first = false;
    }
    kv("loops", loops + "}");
  }
  {
    std::string sv = "{";
    bool first = true;
    for (const auto& [name, code] : in.exit_codes) {
      auto it = in.status.find(name);
      sv += fmt::format("{}\"{}\": {{\"exit_code\": {}, \"state\": {}, \"host\": {}, \"pid\": {}}}", first ? "" : ", ",
                        name, code, it != in.status.end() ? json_string(state_name(it->second.state)) : "null",
                        it != in.status.end() ? json_string(it->second.host) : "null",
                        it != in.status.end() ? std::to_string(it->second.pid) : "null");
      first = false;
    }
    kv("services", sv + "}");
  }
  if (!in.record_file.empty()) {
    auto code = in.exit_codes.find("recorder");
    std::string topics = "{";
    bool first = true;
    for (const auto& [topic, c] : record_counts(in)) {
      topics += fmt::format("{}\"{}\": {{\"recorded\": {}, \"published\": {}}}", first ? "" : ", ", topic, c.recorded,
                            c.published ? std::to_string(*c.published) : "null");
      first = false;
    }
    kv("recorder", fmt::format("{{\"file\": {}, \"exit_code\": {}, \"topics\": {}}}}}", json_string(in.record_file),
                               code != in.exit_codes.end() ? std::to_string(code->second) : "null", topics));
  } else {
    kv("recorder", "null");
  }
  {
    static const char* sev[] = {"info", "warning", "error", "fatal"};
    std::string ev = "[";
    for (std::size_t i = 0; i < in.events.size(); ++i) {
      const marths_Event& e = in.events[i];
      ev += fmt::format("{}\n    {{\"source\": {}, \"severity\": \"{}\", \"code\": {}, \"step\": {}, \"message\": {}}}",
                        i ? "," : "", json_string(e.source), sev[e.severity], json_string(e.code), e.step,
                        json_string(e.message));
    }
    kv("events", ev + (in.events.empty() ? "]" : "\n  ]"), false);
  }
  j += "}\n";
  std::ofstream f(file);
  f << j;
  if (!f) throw std::runtime_error(fmt::format("cannot write {}", file.string()));
}

void print_summary(const Summary& s, const SummaryInput& in, std::ostream& out) {
  const TestDefinition& t = *in.test;
  const int d = s.excited_dof;
  auto num = [](const std::optional<double>& v, const char* f) {
    return v ? fmt::format(fmt::runtime(f), *v) : std::string("n/a");
  };
  out << fmt::format("\n{}: {} of {} steps ({} mode, sim {:g} Hz, control {:g} Hz) in {:.1f} s\n", t.name,
                     s.steps_completed, s.steps_planned, to_string(in.mode), t.sim_rate_hz, t.control_rate_hz,
                     in.wall_s);
  out << fmt::format("  tracking of {}: RMS error {} % (Eq. 5), peak error {} %, delay J1 {} ms\n", kDof[d],
                     num(s.rms_error_pct[d], "{:.3f}"), num(s.peak_error_pct[d], "{:.2f}"),
                     num(s.delay_ms[d], "{:.2f}"));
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
  out << std::flush;
}

}  // namespace marths::launcher
