// summary.json of `marths run`: the test's result and its figures (read by
// the tests, scripts/report.py and the comparison scripts). The headline
// (what ran, the rates, the steps, the errors) is typed here; the sections
// the run gathers from the services over DDS (slow_down, deadline_missed,
// samples_lost, index_gaps, latency, loops, services, recorder, events) are
// built by the run (services/marths/summary.cpp) and written as given, so
// this library needs no DDS types.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "common/formats/json.hpp"

namespace marths::formats {

// One DOF's figures; empty where the target is identically zero.
struct DofErrors {
  std::optional<double> rms_error_pct, peak_error_pct, j1_delay_ms;
};

struct GroundMotionRef {
  std::string file;
  double scale = 1.0;
  std::string direction;  // x y z rx ry rz
};

struct RunSummary {
  std::string test, definition;
  std::uint64_t test_hash = 0;
  std::string mode;                    // lockstep, realtime
  bool security = false;               // DDS Security on (authenticated, encrypted, access-controlled)
  bool completed = false;              // "result": completed / failed
  std::optional<std::string> failure;  // null when none
  double sim_rate_hz = 0.0, control_rate_hz = 0.0;
  std::uint64_t steps_planned = 0, steps_completed = 0;
  double simulated_time_s = 0.0, wall_time_s = 0.0;
  std::optional<double> real_time_factor;
  GroundMotionRef ground_motion;
  std::string excited_dof;             // its figures are also the top-level ones
  std::array<DofErrors, 6> per_dof;    // x y z rx ry rz
  // As gathered from the services (null where absent).
  Json slow_down, deadline_missed, samples_lost, index_gaps, latency, loops, services, recorder, events;
  // The operator's changes of tunable parameters: [{name, old, new, step, tick, source}].
  Json parameter_changes;
  // Eq. 5 per DOF over consecutive windows of the record, as the run
  // computed them (services/marths/summary.hpp, WindowedErrors): window_s,
  // quiet_below, start_s, end_s, per_dof {rms_error_pct, target_rms, quiet}
  // (null for a DOF whose target is zero); null in older summaries.
  Json windows;
  // The RTHS benchmark's J1..J9 (evaluation.benchmark_j), as the run
  // computed them (services/marths/benchmark_eval.hpp); null when not asked.
  Json benchmark_j;
};

// Throws naming the file if it cannot be written.
void write_run_summary(const std::filesystem::path& file, const RunSummary& s);
// Throws naming the file, the field and the value.
RunSummary read_run_summary(const std::filesystem::path& file);

}  // namespace marths::formats
