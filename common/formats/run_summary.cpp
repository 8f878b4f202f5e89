#include "common/formats/run_summary.hpp"

#include <stdexcept>

#include <fmt/format.h>

namespace marths::formats {
namespace {

constexpr const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};

Json optional_number(const std::optional<double>& v) { return v ? number(*v) : Json(nullptr); }

std::optional<double> read_optional(const Json& v, const std::string& file, const std::string& field) {
  if (v.is_null()) return std::nullopt;
  return read_number(v, file, field);
}

int dof_index(const std::string& name, const std::string& file, const std::string& field) {
  for (int d = 0; d < 6; ++d)
    if (name == kDof[d]) return d;
  throw std::runtime_error(fmt::format("{}: '{}' = \"{}\" is not one of x y z rx ry rz", file, field, name));
}

std::uint64_t read_count(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_number_unsigned()) throw std::runtime_error(fmt::format("{}: '{}' is not a count ({})", file, field, shown(v)));
  return v.get<std::uint64_t>();
}

}  // namespace

void write_run_summary(const std::filesystem::path& file, const RunSummary& s) {
  const int e = dof_index(s.excited_dof, file.string(), "excited_dof");
  Json j;
  j["test"] = s.test;
  j["definition"] = s.definition;
  j["test_hash"] = fmt::format("{:016x}", s.test_hash);
  j["mode"] = s.mode;
  j["security"] = s.security;
  j["result"] = s.completed ? "completed" : "failed";
  j["failure"] = s.failure ? Json(*s.failure) : Json(nullptr);
  j["sim_rate_hz"] = number(s.sim_rate_hz);
  j["control_rate_hz"] = number(s.control_rate_hz);
  j["steps_planned"] = s.steps_planned;
  j["steps_completed"] = s.steps_completed;
  j["simulated_time_s"] = number(s.simulated_time_s);
  j["wall_time_s"] = number(s.wall_time_s);
  j["real_time_factor"] = optional_number(s.real_time_factor);
  j["ground_motion"] = {{"file", s.ground_motion.file},
                        {"scale", number(s.ground_motion.scale)},
                        {"direction", s.ground_motion.direction}};
  j["excited_dof"] = s.excited_dof;
  const DofErrors& x = s.per_dof[static_cast<std::size_t>(e)];
  j["rms_error_pct"] = optional_number(x.rms_error_pct);
  j["peak_error_pct"] = optional_number(x.peak_error_pct);
  j["j1_delay_ms"] = optional_number(x.j1_delay_ms);
  j["slow_down"] = s.slow_down;
  Json per = Json::object();
  for (int d = 0; d < 6; ++d) {
    const DofErrors& p = s.per_dof[static_cast<std::size_t>(d)];
    per[kDof[d]] = {{"rms_error_pct", optional_number(p.rms_error_pct)},
                    {"peak_error_pct", optional_number(p.peak_error_pct)},
                    {"j1_delay_ms", optional_number(p.j1_delay_ms)}};
  }
  j["per_dof"] = per;
  j["windows"] = s.windows;
  j["deadline_missed"] = s.deadline_missed;
  j["samples_lost"] = s.samples_lost;
  j["index_gaps"] = s.index_gaps;
  j["latency"] = s.latency;
  j["loops"] = s.loops;
  j["services"] = s.services;
  j["recorder"] = s.recorder;
  j["parameter_changes"] = s.parameter_changes.is_null() ? Json::array() : s.parameter_changes;
  j["events"] = s.events.is_null() ? Json::array() : s.events;
  j["benchmark_j"] = s.benchmark_j;
  write_json(file, j);
}

RunSummary read_run_summary(const std::filesystem::path& file) {
  const Json j = read_json(file);
  const std::string f = file.string();
  if (!j.is_object()) throw std::runtime_error(fmt::format("{}: not a mapping ({})", f, shown(j)));
  RunSummary s;
  s.test = read_string(member(j, "test"), f, "test");
  s.definition = read_string(member(j, "definition"), f, "definition");
  const std::string hash = read_string(member(j, "test_hash"), f, "test_hash");
  try {
    std::size_t used = 0;
    s.test_hash = std::stoull(hash, &used, 16);
    if (used != hash.size()) throw std::invalid_argument(hash);
  } catch (const std::exception&) {
    throw std::runtime_error(fmt::format("{}: 'test_hash' is not a hexadecimal hash (\"{}\")", f, hash));
  }
  s.mode = read_string(member(j, "mode"), f, "mode");
  // Older summaries have no "security": they were written without it.
  if (j.contains("security")) {
    if (!j["security"].is_boolean())
      throw std::runtime_error(fmt::format("{}: 'security' = {} is not true or false", f, j["security"].dump()));
    s.security = j["security"].get<bool>();
  }
  const std::string result = read_string(member(j, "result"), f, "result");
  if (result != "completed" && result != "failed")
    throw std::runtime_error(fmt::format("{}: 'result' = \"{}\" is not completed or failed", f, result));
  s.completed = result == "completed";
  if (!member(j, "failure").is_null()) s.failure = read_string(member(j, "failure"), f, "failure");
  s.sim_rate_hz = read_number(member(j, "sim_rate_hz"), f, "sim_rate_hz");
  s.control_rate_hz = read_number(member(j, "control_rate_hz"), f, "control_rate_hz");
  s.steps_planned = read_count(member(j, "steps_planned"), f, "steps_planned");
  s.steps_completed = read_count(member(j, "steps_completed"), f, "steps_completed");
  s.simulated_time_s = read_number(member(j, "simulated_time_s"), f, "simulated_time_s");
  s.wall_time_s = read_number(member(j, "wall_time_s"), f, "wall_time_s");
  s.real_time_factor = read_optional(member(j, "real_time_factor"), f, "real_time_factor");
  const Json& gm = member(j, "ground_motion");
  s.ground_motion.file = read_string(member(gm, "file"), f, "ground_motion.file");
  s.ground_motion.scale = read_number(member(gm, "scale"), f, "ground_motion.scale");
  s.ground_motion.direction = read_string(member(gm, "direction"), f, "ground_motion.direction");
  s.excited_dof = read_string(member(j, "excited_dof"), f, "excited_dof");
  (void)dof_index(s.excited_dof, f, "excited_dof");
  const Json& per = member(j, "per_dof");
  for (int d = 0; d < 6; ++d) {
    const Json& p = member(per, kDof[d]);
    const std::string base = fmt::format("per_dof.{}", kDof[d]);
    if (!p.is_object()) throw std::runtime_error(fmt::format("{}: '{}' must be a mapping ({})", f, base, shown(p)));
    DofErrors& e = s.per_dof[static_cast<std::size_t>(d)];
    e.rms_error_pct = read_optional(member(p, "rms_error_pct"), f, base + ".rms_error_pct");
    e.peak_error_pct = read_optional(member(p, "peak_error_pct"), f, base + ".peak_error_pct");
    e.j1_delay_ms = read_optional(member(p, "j1_delay_ms"), f, base + ".j1_delay_ms");
  }
  s.windows = member(j, "windows");
  s.slow_down = member(j, "slow_down");
  s.deadline_missed = member(j, "deadline_missed");
  s.samples_lost = member(j, "samples_lost");
  s.index_gaps = member(j, "index_gaps");
  s.latency = member(j, "latency");
  s.loops = member(j, "loops");
  s.services = member(j, "services");
  s.recorder = member(j, "recorder");
  s.events = member(j, "events");
  s.parameter_changes = member(j, "parameter_changes");
  s.benchmark_j = member(j, "benchmark_j");
  return s;
}

}  // namespace marths::formats
