// What a test run leaves behind: the per-step record (timeseries.csv) and
// its summary (summary.json), computed from the samples seen on DDS.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "common/config.hpp"
#include "services/marths/benchmark_eval.hpp"
#include "common/dds/node.hpp"
#include "marths.h"

namespace marths::launcher {

struct StepRow {
  bool has_target = false, has_restoring = false;
  double t = 0.0;
  std::array<double, 6> x_target{}, x_meas{}, r_meas{}, x_cmd{};
  std::int64_t target_send_ns = 0, restoring_send_ns = 0;
};

class Record {
 public:
  void add_target(const marths_Target& s);
  void add_restoring(const marths_Restoring& s);
  const std::vector<StepRow>& rows() const { return rows_; }
  std::uint64_t planned() const { return planned_; }    // last_step + 1
  std::uint64_t restorings() const { return restorings_; }
  std::uint64_t duplicates() const { return duplicates_; }

 private:
  StepRow& row(std::uint64_t step);
  std::vector<StepRow> rows_;
  std::uint64_t planned_ = 0, restorings_ = 0, duplicates_ = 0;
};

struct SummaryInput {
  const TestDefinition* test = nullptr;
  Mode mode = Mode::lockstep;
  std::string mode_name;  // the summary's mode when not the Mode's own ("simulate": marths simulate)
  bool security = false;  // the run's participants used DDS Security
  double wall_s = 0.0;
  std::string failure;
  std::map<std::string, int> exit_codes;
  std::map<std::string, marths_ServiceStatus> status;
  std::map<std::string, marths_LoopBreakdown> breakdown;  // the loops' last LoopBreakdown, by service
  std::vector<marths_Event> events;
  std::string record_file;  // empty: run without the recorder
};

// The recorder's count per topic against the publishers' (from the final
// ServiceStatus of each; nullopt where no service counts its writes).
struct RecordCount {
  std::uint64_t recorded = 0;
  std::optional<std::uint64_t> published;
};
std::map<std::string, RecordCount> record_counts(const SummaryInput& in);

// Eq. 5 per DOF over consecutive windows of the record (summary.json's
// "windows"): how the error evolves, e.g. while an adaptation converges.
// Each window is normalised by its own target, so a window where the target
// is small (the ground motion's quiet start and decay) is dominated by the
// sensors' noise: quiet marks those whose target RMS is below kQuietBelow
// of the whole record's, which a reading of the trend leaves out.
struct DofWindows {
  std::vector<double> rms_error_pct, target_rms;  // %, m or rad
  std::vector<bool> quiet;
};
struct WindowedErrors {
  // 1 s: it resolves when within the first seconds an error settles, and it
  // still holds a period of the slowest mode of the examples (1.1 Hz), so
  // each window's Eq. 5 is the ratio over a cycle of the response.
  static constexpr double kWindowS = 1.0;
  // Below half the record's target RMS, the noise's share of a window's
  // Eq. 5 is more than twice its share of the whole record's.
  static constexpr double kQuietBelow = 0.5;
  double window_s = 0.0;          // as a whole number of steps
  std::vector<double> start_s, end_s;  // of each window (the last may be longer)
  std::array<std::optional<DofWindows>, 6> per_dof;  // empty where the target is zero
};

struct Summary {
  std::uint64_t steps_planned = 0, steps_completed = 0;
  int excited_dof = 0;
  // Per DOF; empty where the target is identically zero (no reference).
  std::array<std::optional<double>, 6> rms_error_pct, peak_error_pct, delay_ms;
  WindowedErrors windows;
  // evaluation.benchmark_j: J1..J9 (or why they could not be computed).
  std::optional<BenchmarkEvaluation> benchmark;
  std::string benchmark_error;
};

Summary summarize(const Record& rec, const SummaryInput& in);
void write_timeseries(const Record& rec, const std::filesystem::path& file);
void write_summary_json(const Summary& s, const SummaryInput& in, const std::filesystem::path& file);
void print_summary(const Summary& s, const SummaryInput& in, std::ostream& out);

}  // namespace marths::launcher
