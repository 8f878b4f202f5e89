// `marths calibrate`: the quasi-static calibration of paper 3.3 ii through
// the loop, as `marths sysid` identifies it: the pattern runs as a test
// (marths-excite in numsub's place), the fit works offline on the record.
// The reference is the record's ReferencePose (the emulator's instrument, or
// marths-instrument publishing a log), or, offline, a rig's instrument log
// put on the record's clock by time_match.hpp (passes run with --pass).
#include "services/marths/calibrate_cmd.hpp"

#include <algorithm>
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
#include "services/marths/calibrate/time_match.hpp"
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

// `need_reference`: a pass whose reference comes from the record (the
// emulator's instrument, or marths-instrument's log on DDS); without it a
// pass with no ReferencePose at all is fine (a rig's instrument logged it).
PassRecord read_pass(const std::filesystem::path& file, const TestDefinition& t, bool need_reference) {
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
    if (!need_reference) return p;
    throw std::runtime_error(fmt::format("{}: no ReferencePose recorded: no reference instrument published (the "
                                         "emulator's plant.reference, or marths-instrument with --instrument-log); "
                                         "a rig's instrument that only logs: give its log (--refit --instrument-log, "
                                         "--validation-log)",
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

// The geometry a definition commands (and measures) through: its
// controller.calibration, else the nominal pins with the pots along the axes.
calibrate::Calibration geometry_of(const TestDefinition& t) {
  if (!t.controller.calibration.empty()) return calibrate::load_calibration(t.controller.calibration.string());
  const lbcb::Geometry nominal = lbcb::load_pin_file(t.plant.lbcb.pins.string());
  return {nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset)};
}

// One pass as its folder holds it: the resolved definition the services ran
// (its hash is the one in the record), the pattern and the record.
struct Pass {
  std::string name;
  std::filesystem::path dir, record;
  TestDefinition test;
  calibrate::PassPoses poses;
  calibrate::QuasiStaticPath path;
  PassRecord data;
};

// Refuses a folder whose definition is not `asked`'s pass of the same
// pattern: a plain run's record, the other pass's, another pattern's.
void check_is_pass(const TestDefinition& resolved, const TestDefinition& asked, const std::string& pass) {
  const auto& r = resolved.calibration;
  const auto& a = asked.calibration;
  const std::string file = resolved.file.string();
  if (r.pass != pass) {
    throw ConfigError(fmt::format("{}: calibration.pass is '{}': this folder holds no {} pass of marths calibrate{}",
                                  file, r.pass, pass, r.pass == "none" ? " (a test's record, not a calibration pass)" : ""));
  }
  auto same = [&](const char* field, double got, double want) {
    if (got != want) {
      throw ConfigError(fmt::format("{}: calibration.{} is {:g}, this calibration's is {:g}: the record is of another "
                                    "pattern (give the same --set, --poses, --seed as for the pass)",
                                    file, field, got, want));
    }
  };
  same("fit_poses", r.fit_poses, a.fit_poses);
  same("validation_poses", r.validation_poses, a.validation_poses);
  same("seed", static_cast<double>(r.seed), static_cast<double>(a.seed));
  same("ramp", r.ramp_s, a.ramp_s);
  same("settle", r.settle_s, a.settle_s);
  same("scans", r.scans, a.scans);
}

// One pass of the pattern through the loop (`run_loop`; else the one
// recorded in `dir` before), and its record.
Pass run_pass(const CalibrateOptions& o, const std::string& pass, std::vector<std::string> sets,
              const std::filesystem::path& dir, bool run_loop, bool need_reference) {
  sets.push_back("calibration.pass=" + pass);
  const TestDefinition t = load_test(o.test, sets);
  Pass p;
  p.name = pass;
  p.dir = dir;
  p.record = dir / "record.mat";
  if (run_loop) {
    const calibrate::QuasiStaticPath path = calibrate::quasi_static_path(calibrate::pass_poses(t, pass).poses, t);
    fmt::print("marths calibrate: {} pass, {} poses, {:.1f} s of the test's time ({} steps) in lockstep, into {}\n",
               pass, path.windows.size(), static_cast<double>(path.path.x.size() - 1) / t.sim_rate_hz,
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
  } else if (!std::filesystem::exists(dir / "test.yaml") || !std::filesystem::exists(p.record)) {
    throw ConfigError(fmt::format("{}: no {} pass recorded here (test.yaml and record.mat): run it first (marths "
                                  "calibrate {} --out {} --pass {})",
                                  dir.string(), pass, o.test, dir.parent_path().string(), pass));
  }
  // The services ran the resolved copy: its hash is the one in the record.
  p.test = load_test(dir / "test.yaml");
  check_is_pass(p.test, t, pass);
  p.poses = calibrate::pass_poses(p.test, pass);
  p.path = calibrate::quasi_static_path(p.poses.poses, p.test);
  p.data = read_pass(p.record, p.test, need_reference);
  if (p.data.daq_refused > 0) fmt::print("  {} pass: {} DaqSample row(s) refused\n", pass, p.data.daq_refused);
  // Every pose's scans: a pass that stopped early is no pass.
  for (std::size_t k = 0; k < p.path.windows.size(); ++k) {
    const calibrate::PoseWindow& w = p.path.windows[k];
    const bool scanned = std::any_of(p.data.daq.time.begin(), p.data.daq.time.end(),
                                     [&](double s) { return s > w.scan_start_s && s <= w.scan_end_s; });
    if (!scanned) {
      throw std::runtime_error(fmt::format("{}: no DAQ scan of pose {} of {} (the test's {:.6f} to {:.6f} s): the {} "
                                           "pass is not complete in it",
                                           p.record.string(), k, p.path.windows.size(), w.scan_start_s, w.scan_end_s,
                                           pass));
    }
  }
  return p;
}

// The instrument's log of a pass on the record's clock (time_match.hpp):
// the offset estimated from the record, or instrument.time_offset checked
// against the estimate; a log that does not cover every pose is refused.
calibrate::ReferenceRecord reference_from_log(const Pass& p, const std::filesystem::path& file,
                                              const TestDefinition& asked, formats::Json& record_json,
                                              std::string* instruments) {
  const instrument::InstrumentLog log = instrument::read_log(file);
  const calibrate::ReferenceRecord raw{log.time, log.pose};
  const calibrate::Calibration g = geometry_of(p.test);
  const lbcb::LbcbKinematics kin(g.actuators, g.string_pots);
  const calibrate::TimeMatch m = calibrate::match_log(p.data.daq, raw, kin, p.record.string(), file.string());
  // A reference sample is taken near the middle of its hold, within the
  // hold's second half: a quarter of a hold off still finds the platform
  // at rest at the pose.
  const double tolerance = 0.25 * p.test.calibration.settle_s;
  if (m.known_to_s > tolerance) {
    throw calibrate::MatchError(fmt::format(
        "{}: its time offset to {} is known only to +-{:.3g} s (halves of the pass {:.6g} and {:.6g} s, 3 sigma "
        "{:.3g} s), more than a quarter of a hold ({:.3g} s): the rows cannot be placed in the holds",
        file.string(), p.record.string(), m.known_to_s, m.halves_s[0], m.halves_s[1], 3.0 * m.sigma_s, tolerance));
  }
  double offset = m.offset_s;
  std::string how = "estimated from the record";
  const bool given = !std::isnan(asked.instrument.time_offset_s);
  if (given) {
    if (std::abs(asked.instrument.time_offset_s - m.offset_s) > tolerance) {
      throw calibrate::MatchError(fmt::format(
          "{}: instrument.time_offset {:.6g} s puts its rows {:.6g} s away from where they match {} (offset {:.6f} s "
          "+-{:.2g} ms): more than a quarter of a hold ({:.3g} s); set instrument.time_offset={:.6f} or auto",
          file.string(), asked.instrument.time_offset_s, asked.instrument.time_offset_s - m.offset_s,
          p.record.string(), m.offset_s, m.known_to_s * 1e3, tolerance, m.offset_s));
    }
    offset = asked.instrument.time_offset_s;
    how = fmt::format("instrument.time_offset (the record's estimate {:.6f} s)", m.offset_s);
  }
  // Every pose covered: from before the first move to past the last hold.
  const double from = log.time.front() + offset, to = log.time.back() + offset;
  const auto& w = p.path.windows;
  std::size_t uncovered = w.size();
  while (uncovered > 0 && w[uncovered - 1].scan_end_s > to) --uncovered;
  if (uncovered < w.size()) {
    throw calibrate::MatchError(fmt::format(
        "{}: covers the test's {:.3f} to {:.3f} s of {} (time offset {:.6f} s), but the pass holds pose {} until {:.3f} "
        "s: poses {} to {} of {} are not in it; the log must run until the rig is back at rest",
        file.string(), from, to, p.record.string(), offset, w.size() - 1, w.back().scan_end_s, uncovered,
        w.size() - 1, w.size()));
  }
  fmt::print("  {} pass: the log {}: {} rows ({}), on the test's clock + {:.6f} s ({}); the first move at the "
             "record's {:.4f} s and the log's {:.4f} s; offset known to +-{:.3g} ms (halves {:+.3g}, {:+.3g} ms, 3 "
             "sigma {:.3g} ms), readings {:.3g} mm RMS apart over {} rows\n",
             p.name, file.string(), log.time.size(), log.units, offset, how, m.first_move_s, m.log_first_move_s,
             m.known_to_s * 1e3, (m.halves_s[0] - m.offset_s) * 1e3, (m.halves_s[1] - m.offset_s) * 1e3,
             3e3 * m.sigma_s, m.rms_residual * 1e3, m.rows);
  record_json["log"] = file.string();
  record_json["time_match"] = {{"offset_s", formats::number(offset)},
                               {"given", given},
                               {"estimated_offset_s", formats::number(m.offset_s)},
                               {"first_move_offset_s", formats::number(m.coarse_offset_s)},
                               {"record_first_move_s", formats::number(m.first_move_s)},
                               {"log_first_move_s", formats::number(m.log_first_move_s)},
                               {"halves_offset_s", {formats::number(m.halves_s[0]), formats::number(m.halves_s[1])}},
                               {"sigma_s", formats::number(m.sigma_s)},
                               {"known_to_s", formats::number(m.known_to_s)},
                               {"rms_residual_mm", formats::number(m.rms_residual * 1e3)},
                               {"rows", m.rows}};
  *instruments = fmt::format("{} ({} samples)", asked.instrument.id, log.time.size());
  return calibrate::shifted(raw, offset);
}

// A pass's samples at its holds, from `reference` (the record's or a log's).
std::vector<calibrate::Sample> samples_of(const Pass& p, const calibrate::ReferenceRecord& reference,
                                          const std::string& instruments, formats::Json& record_json) {
  std::vector<std::string> problems;
  std::vector<calibrate::Sample> samples =
      calibrate::samples_at(p.path.windows, p.data.daq, reference, p.test.calibration.settle_s, &problems);
  std::uint64_t refused = 0;
  for (const auto& [why, n] : p.data.refused) {
    fmt::print("  {} pass: {} ReferencePose sample(s) refused: {}\n", p.name, n, why);
    refused += n;
  }
  for (const std::string& s : problems) fmt::print("  {} pass: {}\n", p.name, s);
  fmt::print("  {} pass: {} of {} poses measured, reference {}\n", p.name, samples.size(), p.poses.poses.size(),
             instruments);
  record_json["record"] = p.record.string();
  record_json["poses"] = p.poses.poses.size();
  record_json["poses_measured"] = samples.size();
  record_json["daq_scans"] = p.data.daq.time.size();
  record_json["reference_samples"] = reference.time.size();
  record_json["reference_refused"] = refused;
  record_json["instruments"] = instruments;
  if (!problems.empty()) {
    throw std::runtime_error(fmt::format("the {} pass's record {} lacks {} pose(s) (first: {})", p.name,
                                         p.record.string(), problems.size(), problems.front()));
  }
  return samples;
}

// The samples of a pass, its reference from `log` when one is given.
std::vector<calibrate::Sample> pass_samples(const Pass& p, const std::filesystem::path& log, const TestDefinition& asked,
                                            formats::Json& records) {
  formats::Json j = formats::Json::object();
  std::vector<calibrate::Sample> s;
  if (log.empty()) {
    s = samples_of(p, p.data.reference, p.data.instruments, j);
  } else {
    std::string instruments;
    const calibrate::ReferenceRecord r = reference_from_log(p, log, asked, j, &instruments);
    s = samples_of(p, r, instruments, j);
  }
  records[p.name] = j;
  return s;
}

// Largest distance between the pins of two calibrations, m.
double pin_distance(const calibrate::Calibration& a, const calibrate::Calibration& b) {
  double d = 0.0;
  for (int i = 0; i < lbcb::kLegs; ++i) {
    d = std::max({d, (a.actuators.fixed[i] - b.actuators.fixed[i]).norm(),
                  (a.actuators.platform[i] - b.actuators.platform[i]).norm(),
                  (a.string_pots.fixed[i] - b.string_pots.fixed[i]).norm(),
                  (a.string_pots.platform[i] - b.string_pots.platform[i]).norm()});
  }
  return d;
}

std::string offline_command(const CalibrateOptions& o, const std::filesystem::path& out, bool validation) {
  return fmt::format("marths calibrate {} --out {} --refit --instrument-log FIT.csv{}", o.test, out.string(),
                     validation ? " --validation-log VALIDATION.csv" : "");
}

// --pass: one pass through the loop with no instrument on DDS, its record kept.
int pass_only(const CalibrateOptions& o, std::vector<std::string> sets, const TestDefinition& t,
              const std::filesystem::path& out) {
  if (t.plant.backend == "emulator") sets.push_back("plant.reference.enabled=false");
  if (o.pass == "validation") {
    const auto file = out / "calibration.yaml";
    if (!std::filesystem::exists(file)) {
      throw ConfigError(fmt::format("{}: no calibration to validate: fit it first from the fit pass's record and the "
                                    "instrument's log ({})",
                                    file.string(), offline_command(o, out, false)));
    }
    (void)calibrate::load_calibration(file.string());  // checked before anything moves
    sets.push_back("controller.calibration=" + file.string());
  }
  const Pass p = run_pass(o, o.pass, sets, out / o.pass, true, false);
  const double moved = calibrate::first_move(p.data.daq, p.record.string());
  fmt::print("marths calibrate: the {} pass is recorded in {}: {} DAQ scans, the test's {:.4f} to {:.4f} s, the rig's "
             "first move at {:.4f} s ({} poses, the last held until {:.4f} s)\n",
             o.pass, p.record.string(), p.data.daq.time.size(), p.data.daq.time.front(), p.data.daq.time.back(),
             moved, p.path.windows.size(), p.path.windows.back().scan_end_s);
  fmt::print("next: export the instrument's log of this pass (from before the first move until the rig is back at "
             "rest), then {}\n",
             offline_command(o, out, o.pass == "validation"));
  return 0;
}

}  // namespace

int calibrate(const CalibrateOptions& o) {
  const auto t_start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count(); };
  std::vector<std::string> sets = o.sets;
  if (o.fit_poses > 0) sets.push_back(fmt::format("calibration.fit_poses={}", o.fit_poses));
  if (o.validation_poses > 0) sets.push_back(fmt::format("calibration.validation_poses={}", o.validation_poses));
  if (o.seed >= 0) sets.push_back(fmt::format("calibration.seed={}", o.seed));
  if (!o.pass.empty()) {
    if (o.pass != "fit" && o.pass != "validation") {
      throw ConfigError(fmt::format("marths calibrate: --pass '{}': fit or validation", o.pass));
    }
    if (o.refit) throw ConfigError("marths calibrate: --pass runs a pass through the loop, --refit runs none: one of them");
    if (!o.instrument_log.empty() || !o.validation_log.empty()) {
      throw ConfigError("marths calibrate: --pass moves the rig with no instrument on DDS (the lab's instrument logs "
                        "the poses meanwhile); its logs go to the offline step: --refit --instrument-log FIT.csv "
                        "[--validation-log VALIDATION.csv]");
    }
  }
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
  // Offline from the logs: each row placed on its pass's record by time.
  const bool offline_logs = o.refit && !o.instrument_log.empty();
  if (t.plant.backend != "emulator" && o.instrument_log.empty() && o.pass.empty()) {
    throw ConfigError(fmt::format("{}: a real-time target (plant.model udp) has no true pose to measure: move it "
                                  "through each pass with --pass fit / --pass validation while the instrument logs, "
                                  "then give the logs offline (--refit --instrument-log, --validation-log)",
                                  t.file.string()));
  }
  if (std::isnan(t.instrument.time_offset_s) && !o.instrument_log.empty() && !o.refit) {
    throw ConfigError(fmt::format("{}: instrument.time_offset auto is estimated from a pass's record, offline: "
                                  "--refit with the logs (marths-instrument publishing them as the pass runs needs "
                                  "seconds)",
                                  t.file.string()));
  }
  std::filesystem::create_directories(o.out);
  const auto out = std::filesystem::absolute(o.out);
  if (!o.pass.empty()) return pass_only(o, sets, t, out);

  const lbcb::Geometry nominal = lbcb::load_pin_file(t.plant.lbcb.pins.string());
  const calibrate::Calibration prior{nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset)};
  std::vector<std::string> fit_sets = sets, val_sets = sets;
  if (!o.instrument_log.empty() && !o.refit) {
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
  // Offline with only the fit's log and no validation pass yet: fit only.
  const bool fit_only = offline_logs && o.validation_log.empty() && !std::filesystem::exists(out / "validation");
  fmt::print("marths calibrate: {} fitting poses, {} validation poses (seed {}), hold {:g} s, {} scans per pose; "
             "reference {}\n",
             t.calibration.fit_poses, t.calibration.validation_poses, t.calibration.seed, t.calibration.settle_s,
             t.calibration.scans,
             o.instrument_log.empty()
                 ? fmt::format("the emulator's {} (+-{:g} mm, +-{:g} deg, {:g} Hz)", t.plant.reference.instrument,
                               t.plant.reference.translation_accuracy * 1e3,
                               t.plant.reference.rotation_accuracy * 180.0 / M_PI, t.plant.reference.rate_hz)
                 : fmt::format("the instrument log {}{}", o.instrument_log.string(),
                               offline_logs ? ", matched to the record offline" : ""));
  std::fflush(stdout);

  formats::Json records = formats::Json::object();
  // 1. Validation poses (the errors before) and fitting poses, through the
  //    test's geometry (its calibration if it has one: a recalibration).
  const Pass fit = run_pass(o, "fit", fit_sets, out / "fit", !o.refit, !offline_logs);
  const calibrate::Calibration start = geometry_of(fit.test);
  const std::vector<calibrate::Sample> first =
      pass_samples(fit, offline_logs ? o.instrument_log : std::filesystem::path(), t, records);
  const int n_val = fit.poses.validation_count;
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
  formats::Json before_j = {{"command", stats_json(before.command)}, {"measurement", stats_json(before.measurement)}};
  formats::Json fit_j = {{"string_pots_rms_residual_mm", formats::number(pots.rms_residual * 1e3)},
                         {"actuators_rms_residual_mm", formats::number(acts.rms_residual * 1e3)}};
  formats::Json bounds_j = {{"command_mm", 0.25}, {"command_deg", 0.05}, {"measurement_mm", 0.2}, {"measurement_deg", 0.03}};
  const std::string reference = o.instrument_log.empty() ? "emulator" : "instrument log";

  std::vector<calibrate::Sample> val;
  if (fit_only) {
    calibrate::save_calibration(file.string(), cal);
    print_row("before", before);
    formats::write_json(out / "summary.json", {{"test", t.name},
                                               {"calibration", file.string()},
                                               {"fit_poses", fit_samples.size()},
                                               {"validation_poses", 0},
                                               {"reference", reference},
                                               {"passes", records},
                                               {"before", before_j},
                                               {"fit", fit_j},
                                               {"bounds", bounds_j},
                                               {"validated", false},
                                               {"wall_s", formats::number(elapsed())}});
    fmt::print("fitted, not validated yet: {} (string pots {:.4f} mm, actuators {:.4f} mm RMS residual) [{:.1f} s]\n"
               "next: the validation poses through it while the instrument logs (marths calibrate {} --out {} "
               "--pass validation), then {}\n",
               file.string(), pots.rms_residual * 1e3, acts.rms_residual * 1e3, elapsed(), o.test, out.string(),
               offline_command(o, out, true));
    return 0;
  }
  Pass validation;
  if (offline_logs) {
    // 3. The validation pass recorded before (--pass validation): through
    //    the calibration it ran through, which must be this very fit.
    validation = run_pass(o, "validation", val_sets, out / "validation", false, o.validation_log.empty());
    const calibrate::Calibration used = geometry_of(validation.test);
    if (const double d = pin_distance(used, cal); d > 1e-12) {
      throw std::runtime_error(fmt::format(
          "{}: the validation pass ran through {}, which is not this fit of {} (pins up to {:.3g} mm apart): move the "
          "rig through the validation poses again with this fit (--pass validation), after the fit alone (without "
          "--validation-log)",
          validation.dir.string(), validation.test.controller.calibration.string(), o.instrument_log.string(), d * 1e3));
    }
    cal = used;
  } else {
    calibrate::save_calibration(file.string(), cal);
    // Read back: the second pass's controller loads this very file.
    cal = calibrate::load_calibration(file.string());
    // 3. The validation poses through the fitted geometry.
    val_sets.push_back("controller.calibration=" + file.string());
    validation = run_pass(o, "validation", val_sets, out / "validation", !o.refit, true);
  }
  val = pass_samples(validation, offline_logs ? o.validation_log : std::filesystem::path(), t, records);
  const calibrate::Evaluation after = calibrate::evaluate(val, cal);

  print_row("before", before);
  print_row("after", after);
  const bool ok = after.command.max_translation < kCommandT && after.command.max_rotation < kCommandR &&
                  after.measurement.max_translation < kMeasureT && after.measurement.max_rotation < kMeasureR &&
                  after.measurement.count > 0 && after.forward_failures == 0 &&
                  after.command.count == t.calibration.validation_poses;
  formats::Json after_j = {{"command", stats_json(after.command)},
                           {"measurement", stats_json(after.measurement)},
                           {"forward_failures", after.forward_failures}};
  formats::write_json(out / "summary.json", {{"test", t.name},
                                             {"calibration", file.string()},
                                             {"fit_poses", fit_samples.size()},
                                             {"validation_poses", val.size()},
                                             {"reference", reference},
                                             {"passes", records},
                                             {"before", before_j},
                                             {"after", after_j},
                                             {"fit", fit_j},
                                             {"bounds", bounds_j},
                                             {"validated", true},
                                             {"within_bounds", ok},
                                             {"wall_s", formats::number(elapsed())}});
  fmt::print("{}: {} (set controller.calibration: {}) [{:.1f} s]\n",
             ok ? "within the paper's bounds" : "NOT within the bounds", (out / "summary.json").string(),
             file.string(), elapsed());
  return ok ? 0 : 1;
}

}  // namespace marths::launcher
