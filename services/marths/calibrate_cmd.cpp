// `marths calibrate`: the quasi-static calibration of paper 3.3 ii through
// the loop, as `marths sysid` identifies it: the pattern runs as a test
// (marths-excite in numsub's place), the fit works offline on the record.
#include "services/marths/calibrate_cmd.hpp"

#include <chrono>
#include <cmath>
#include <map>

#include <fmt/format.h>

#include "common/calibration_pattern.hpp"
#include "common/config.hpp"
#include "common/formats/json.hpp"
#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "common/reference_check.hpp"
#include "services/marths/calibrate/calibration.hpp"
#include "services/instrument/instrument_log.hpp"
#include "services/marths/run.hpp"
#include "services/recorder/record_reader.hpp"

namespace marths::launcher {
namespace {

// Paper 3.3 ii: after calibration, command error < 0.25 mm and 0.05 deg,
// measurement error < 0.2 mm and 0.03 deg.
constexpr double kCommandT = 0.25e-3, kCommandR = 0.05 * M_PI / 180.0;
constexpr double kMeasureT = 0.2e-3, kMeasureR = 0.03 * M_PI / 180.0;

formats::Json stats_json(const calibrate::ErrorStats& e) {
  return {{"max_translation_mm", formats::number(e.max_translation * 1e3)},
          {"rms_translation_mm", formats::number(e.rms_translation * 1e3)},
          {"max_rotation_deg", formats::number(e.max_rotation * 180.0 / M_PI)},
          {"rms_rotation_deg", formats::number(e.rms_rotation * 180.0 / M_PI)},
          {"poses", e.count}};
}

void print_row(const char* what, const calibrate::Evaluation& e) {
  fmt::print("  {:<7} command {:.4f} mm {:.4f} deg   measurement {:.4f} mm {:.4f} deg   (max over {} poses)\n",
             what, e.command.max_translation * 1e3, e.command.max_rotation * 180.0 / M_PI,
             e.measurement.max_translation * 1e3, e.measurement.max_rotation * 180.0 / M_PI, e.command.count);
}

calibrate::Vec6 row6(const std::vector<double>& v, std::size_t r) {
  calibrate::Vec6 q{};
  for (int i = 0; i < 6; ++i) q[i] = v[6 * r + i];
  return q;
}

// What a pass left in its record, checked row by row as a reader of the
// topics would: rows of another site are not this box's, rows of another
// definition or with bad values are refused and counted, never used.
struct PassRecord {
  calibrate::DaqRecord daq;
  calibrate::ReferenceRecord reference;
  std::map<std::string, std::uint64_t> refused;  // reason -> count
  std::uint64_t daq_refused = 0;
  std::string instruments;
};

PassRecord read_pass(const std::filesystem::path& file, const TestDefinition& t) {
  const recorder::RecordReader r(file);
  PassRecord p;
  {
    const auto site = r.i32("DaqSample", "site");
    const auto hash = r.u64("DaqSample", "test_hash");
    const auto tick = r.u64("DaqSample", "tick");
    const auto stroke = r.doubles("DaqSample", "stroke", 6);
    const auto force = r.doubles("DaqSample", "force", 6);
    const auto ext = r.doubles("DaqSample", "ext", 6);
    for (std::size_t k = 0; k < tick.size(); ++k) {
      if (site[k] != t.site) continue;
      const calibrate::Vec6 s = row6(stroke, k), f = row6(force, k), e = row6(ext, k);
      bool finite = true;
      for (int i = 0; i < 6; ++i) finite = finite && std::isfinite(s[i]) && std::isfinite(f[i]) && std::isfinite(e[i]);
      if (hash[k] != t.hash || !finite) {
        ++p.daq_refused;
        continue;
      }
      p.daq.time.push_back(static_cast<double>(tick[k]) / t.control_rate_hz);
      p.daq.stroke.push_back(s);
      p.daq.force.push_back(f);
      p.daq.ext.push_back(e);
    }
  }
  if (!r.has_table("ReferencePose") || r.rows("ReferencePose", "time") == 0) {
    throw std::runtime_error(fmt::format("{}: no ReferencePose recorded: no reference instrument published (the "
                                         "emulator's plant.reference, or marths-instrument with --instrument-log)",
                                         file.string()));
  }
  const auto site = r.i32("ReferencePose", "site");
  const auto hash = r.u64("ReferencePose", "test_hash");
  const auto time = r.doubles("ReferencePose", "time", 1);
  const auto pose = r.doubles("ReferencePose", "pose", 6);
  const auto at = r.doubles("ReferencePose", "accuracy_translation", 1);
  const auto ar = r.doubles("ReferencePose", "accuracy_rotation", 1);
  const auto id = r.text("ReferencePose", "instrument");
  std::map<std::string, int> ids;
  for (std::size_t k = 0; k < time.size(); ++k) {
    if (site[k] != t.site) continue;
    const ReferenceVerdict v = check_reference(hash[k], time[k], &pose[6 * k], at[k], ar[k], t.hash);
    if (v != ReferenceVerdict::use) {
      ++p.refused[to_string(v)];
      continue;
    }
    ++ids[id[k]];
    p.reference.time.push_back(time[k]);
    p.reference.pose.push_back(row6(pose, k));
  }
  for (const auto& [name, n] : ids) p.instruments += fmt::format("{}{} ({} samples)", p.instruments.empty() ? "" : ", ", name, n);
  return p;
}

// One pass of the pattern through the loop, then its samples from the record.
std::vector<calibrate::Sample> run_pass(const CalibrateOptions& o, const std::string& pass,
                                        std::vector<std::string> sets, const std::filesystem::path& dir,
                                        int* validation_count, formats::Json& record_json) {
  sets.push_back("calibration.pass=" + pass);
  const TestDefinition t = load_test(o.test, sets);
  const calibrate::PassPoses poses = calibrate::pass_poses(t, pass);
  const calibrate::QuasiStaticPath path = calibrate::quasi_static_path(poses.poses, t);
  if (validation_count != nullptr) *validation_count = poses.validation_count;
  if (!o.refit) {
    fmt::print("marths calibrate: {} pass, {} poses, {:.1f} s of the test's time ({} steps) in lockstep, into {}\n",
               pass, poses.poses.size(), static_cast<double>(path.path.x.size() - 1) / t.sim_rate_hz,
               path.path.x.size() - 1, dir.string());
    std::fflush(stdout);
    RunOptions ro;
    ro.test = o.test;
    ro.out = dir;
    ro.mode = "lockstep";
    ro.sets = sets;
    ro.dds_config = o.dds_config;
    ro.progress = o.progress;
    ro.recorder = true;
    ro.source = "excite";
    const int rc = run(ro);
    if (rc != 0) throw std::runtime_error(fmt::format("the {} pass failed (exit {}); see {}", pass, rc, dir.string()));
  }
  // The services ran the resolved copy: its hash is the one in the record.
  const TestDefinition resolved = load_test(dir / "test.yaml");
  const PassRecord rec = read_pass(dir / "record.mat", resolved);
  std::vector<std::string> problems;
  std::vector<calibrate::Sample> samples =
      calibrate::samples_at(path.windows, rec.daq, rec.reference, t.calibration.settle_s, &problems);
  std::uint64_t refused = 0;
  for (const auto& [why, n] : rec.refused) {
    fmt::print("  {} pass: {} ReferencePose sample(s) refused: {}\n", pass, n, why);
    refused += n;
  }
  if (rec.daq_refused > 0) fmt::print("  {} pass: {} DaqSample row(s) refused\n", pass, rec.daq_refused);
  for (const std::string& p : problems) fmt::print("  {} pass: {}\n", pass, p);
  fmt::print("  {} pass: {} of {} poses measured, reference {}\n", pass, samples.size(), poses.poses.size(),
             rec.instruments);
  record_json[pass] = {{"record", (dir / "record.mat").string()},
                       {"poses", poses.poses.size()},
                       {"poses_measured", samples.size()},
                       {"daq_scans", rec.daq.time.size()},
                       {"reference_samples", rec.reference.time.size()},
                       {"reference_refused", refused},
                       {"instruments", rec.instruments}};
  if (!problems.empty()) {
    throw std::runtime_error(fmt::format("the {} pass's record {} lacks {} pose(s) (first: {})", pass,
                                         (dir / "record.mat").string(), problems.size(), problems.front()));
  }
  return samples;
}

}  // namespace

int calibrate(const CalibrateOptions& o) {
  const auto t_start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count(); };
  std::vector<std::string> sets = o.sets;
  if (o.fit_poses > 0) sets.push_back(fmt::format("calibration.fit_poses={}", o.fit_poses));
  if (o.validation_poses > 0) sets.push_back(fmt::format("calibration.validation_poses={}", o.validation_poses));
  if (o.seed >= 0) sets.push_back(fmt::format("calibration.seed={}", o.seed));
  if (!o.validation_log.empty() && o.instrument_log.empty()) {
    throw ConfigError("marths calibrate: --validation-log goes with --instrument-log (the fitting pass's log)");
  }
  // The logs checked here, before anything starts, so that a bad row is
  // reported once and clearly (marths-instrument checks them again).
  for (const auto* log : {&o.instrument_log, &o.validation_log})
    if (!log->empty()) (void)instrument::read_log(*log);
  const TestDefinition t = load_test(o.test, sets);
  if (t.plant.model != "lbcb") {
    throw ConfigError(fmt::format("{}: plant.model is '{}': calibration is for the lbcb geometry", t.file.string(),
                                  t.plant.model));
  }
  if (t.plant.backend != "emulator" && o.instrument_log.empty()) {
    throw ConfigError(fmt::format("{}: a real-time target (plant.model udp) has no true pose to measure: give the "
                                  "reference instrument's logs (--instrument-log, --validation-log)",
                                  t.file.string()));
  }
  std::filesystem::create_directories(o.out);
  const auto out = std::filesystem::absolute(o.out);
  const lbcb::Geometry nominal = lbcb::load_pin_file(t.plant.lbcb.pins.string());
  // The geometry the controller commands the first pass through: the
  // test's calibration if it has one (a recalibration), else the nominal.
  const calibrate::Calibration start =
      t.controller.calibration.empty()
          ? calibrate::Calibration{nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset)}
          : calibrate::load_calibration(t.controller.calibration.string());
  const calibrate::Calibration prior{nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset)};
  std::vector<std::string> fit_sets = sets, val_sets = sets;
  if (!o.instrument_log.empty()) {
    // The emulator's own instrument off: the log is the reference.
    // Without a validation log the emulator's instrument validates.
    if (t.plant.backend == "emulator") fit_sets.push_back("plant.reference.enabled=false");
    fit_sets.push_back("instrument.log=" + std::filesystem::absolute(o.instrument_log).string());
    if (!o.validation_log.empty()) {
      if (t.plant.backend == "emulator") val_sets.push_back("plant.reference.enabled=false");
      val_sets.push_back("instrument.log=" + std::filesystem::absolute(o.validation_log).string());
    } else if (t.plant.backend != "emulator") {
      throw ConfigError(fmt::format("{}: a real-time target has no true pose: the validation pass needs the "
                                    "instrument's log too (--validation-log)",
                                    t.file.string()));
    }
  }
  fmt::print("marths calibrate: {} fitting poses, {} validation poses (seed {}), hold {:g} s, {} scans per pose; "
             "reference {}\n",
             t.calibration.fit_poses, t.calibration.validation_poses, t.calibration.seed, t.calibration.settle_s,
             t.calibration.scans,
             o.instrument_log.empty()
                 ? fmt::format("the emulator's {} (+-{:g} mm, +-{:g} deg, {:g} Hz)", t.plant.reference.instrument,
                               t.plant.reference.translation_accuracy * 1e3,
                               t.plant.reference.rotation_accuracy * 180.0 / M_PI, t.plant.reference.rate_hz)
                 : fmt::format("the instrument log {}", o.instrument_log.string()));
  std::fflush(stdout);

  formats::Json records;
  // 1. Validation poses (the errors before) and fitting poses, through `start`.
  int n_val = 0;
  const std::vector<calibrate::Sample> first = run_pass(o, "fit", fit_sets, out / "fit", &n_val, records);
  const std::vector<calibrate::Sample> before_samples(first.begin(), first.begin() + n_val);
  const std::vector<calibrate::Sample> fit_samples(first.begin() + n_val, first.end());
  const calibrate::Evaluation before = calibrate::evaluate(before_samples, start);

  // 2. The fit, offline.
  fmt::print("marths calibrate: fitting the string-pot and actuator geometry on {} poses (Ceres) [{:.1f} s]\n",
             fit_samples.size(), elapsed());
  std::fflush(stdout);
  calibrate::FitOptions fo;
  for (int i = 0; i < 6; ++i) fo.frame_stiffness[i] = t.plant.lbcb.frame_stiffness[i];
  calibrate::FitSummary pots, acts;
  calibrate::Calibration cal = calibrate::fit_calibration(prior, fit_samples, fo, &pots, &acts);
  const auto file = out / "calibration.yaml";
  calibrate::save_calibration(file.string(), cal);
  // Read back: the second pass's controller loads this very file.
  cal = calibrate::load_calibration(file.string());

  // 3. The validation poses through the fitted geometry.
  val_sets.push_back("controller.calibration=" + file.string());
  const std::vector<calibrate::Sample> val = run_pass(o, "validation", val_sets, out / "validation", nullptr, records);
  const calibrate::Evaluation after = calibrate::evaluate(val, cal);

  print_row("before", before);
  print_row("after", after);
  const bool ok = after.command.max_translation < kCommandT && after.command.max_rotation < kCommandR &&
                  after.measurement.max_translation < kMeasureT && after.measurement.max_rotation < kMeasureR &&
                  after.measurement.count > 0 && after.forward_failures == 0 &&
                  after.command.count == t.calibration.validation_poses;
  formats::Json before_j = {{"command", stats_json(before.command)}, {"measurement", stats_json(before.measurement)}};
  formats::Json after_j = {{"command", stats_json(after.command)},
                           {"measurement", stats_json(after.measurement)},
                           {"forward_failures", after.forward_failures}};
  formats::write_json(out / "summary.json",
                      {{"test", t.name},
                       {"calibration", file.string()},
                       {"fit_poses", fit_samples.size()},
                       {"validation_poses", val.size()},
                       {"reference", o.instrument_log.empty() ? "emulator" : "instrument log"},
                       {"passes", records},
                       {"before", before_j},
                       {"after", after_j},
                       {"fit",
                        {{"string_pots_rms_residual_mm", formats::number(pots.rms_residual * 1e3)},
                         {"actuators_rms_residual_mm", formats::number(acts.rms_residual * 1e3)}}},
                       {"bounds",
                        {{"command_mm", 0.25}, {"command_deg", 0.05}, {"measurement_mm", 0.2}, {"measurement_deg", 0.03}}},
                       {"within_bounds", ok},
                       {"wall_s", formats::number(elapsed())}});
  fmt::print("{}: {} (set controller.calibration: {}) [{:.1f} s]\n",
             ok ? "within the paper's bounds" : "NOT within the bounds", (out / "summary.json").string(),
             file.string(), elapsed());
  return ok ? 0 : 1;
}

}  // namespace marths::launcher
