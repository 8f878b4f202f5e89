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

struct Summary {
  std::uint64_t steps_planned = 0, steps_completed = 0;
  int excited_dof = 0;
  // Per DOF; empty where the target is identically zero (no reference).
  std::array<std::optional<double>, 6> rms_error_pct, peak_error_pct, delay_ms;
  // evaluation.benchmark_j: J1..J9 (or why they could not be computed).
  std::optional<BenchmarkEvaluation> benchmark;
  std::string benchmark_error;
};

Summary summarize(const Record& rec, const SummaryInput& in);
void write_timeseries(const Record& rec, const std::filesystem::path& file);
void write_summary_json(const Summary& s, const SummaryInput& in, const std::filesystem::path& file);
void print_summary(const Summary& s, const SummaryInput& in, std::ostream& out);

}  // namespace marths::launcher
