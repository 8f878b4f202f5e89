#include "services/marths/calibrate_cmd.hpp"

#include <cmath>
#include <fstream>

#include <fmt/format.h>

#include "common/config.hpp"
#include "common/formats/json.hpp"
#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "services/marths/calibrate/calibration.hpp"
#include "services/plant/lbcb_config.hpp"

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
          {"rms_rotation_deg", formats::number(e.rms_rotation * 180.0 / M_PI)}};
}

void print_row(const char* what, const calibrate::Evaluation& e) {
  fmt::print("  {:<7} command {:.4f} mm {:.4f} deg   measurement {:.4f} mm {:.4f} deg   (max over {} poses)\n",
             what, e.command.max_translation * 1e3, e.command.max_rotation * 180.0 / M_PI,
             e.measurement.max_translation * 1e3, e.measurement.max_rotation * 180.0 / M_PI, e.command.count);
}

}  // namespace

int calibrate(const CalibrateOptions& o) {
  const TestDefinition t = load_test(o.test, o.sets);
  if (t.plant.model != "lbcb") {
    throw ConfigError(fmt::format("{}: plant.model is '{}': calibration is for the lbcb model", t.file.string(),
                                  t.plant.model));
  }
  if (t.plant.backend != "emulator") {
    // This calibration drives the emulated box in this process and reads its
    // true pose as the reference; a real target offers neither.
    throw ConfigError(fmt::format("{}: plant.model is '{}': marths calibrate drives the emulated box in process, "
                                  "not a real-time target",
                                  t.file.string(), t.plant.backend));
  }
  std::filesystem::create_directories(o.out);
  // Quasi-static: the box at the control rate, driven slowly.
  plant::LbcbPlant box(plant::lbcb_params_from(t), 1.0 / t.control_rate_hz);
  const lbcb::Geometry nominal = lbcb::load_pin_file(t.plant.lbcb.pins.string());
  const calibrate::Calibration start{nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset)};
  const lbcb::LbcbKinematics kin(start.actuators, start.string_pots);
  const auto range = calibrate::default_pattern_range();
  const auto fit_pattern = calibrate::random_pattern(o.fit_poses, range, o.seed, kin, lbcb::small_lbcb_capacity());
  const auto val_pattern =
      calibrate::random_pattern(o.validation_poses, range, o.seed + 1, kin, lbcb::small_lbcb_capacity());
  fmt::print("marths calibrate: {} fitting poses, {} validation poses, reference +-0.02 mm\n", fit_pattern.size(),
             val_pattern.size());

  calibrate::QuasiStaticDriver driver(box, calibrate::DriverOptions{});
  const calibrate::Evaluation before = calibrate::evaluate(driver, val_pattern, start);
  const std::vector<calibrate::Sample> samples = driver.run(fit_pattern, start.actuators);
  calibrate::FitOptions fo;
  for (int i = 0; i < 6; ++i) fo.frame_stiffness[i] = t.plant.lbcb.frame_stiffness[i];
  calibrate::FitSummary pots, acts;
  const calibrate::Calibration cal = calibrate::fit_calibration(start, samples, fo, &pots, &acts);
  const calibrate::Evaluation after = calibrate::evaluate(driver, val_pattern, cal);
  driver.go_home(cal.actuators);

  const auto file = o.out / "calibration.yaml";
  calibrate::save_calibration(file.string(), cal);
  print_row("before", before);
  print_row("after", after);
  const bool ok = after.command.max_translation < kCommandT && after.command.max_rotation < kCommandR &&
                  after.measurement.max_translation < kMeasureT && after.measurement.max_rotation < kMeasureR &&
                  after.measurement.count > 0 && after.forward_failures == 0;
  formats::Json before_j = {{"command", stats_json(before.command)}, {"measurement", stats_json(before.measurement)}};
  formats::Json after_j = {{"command", stats_json(after.command)},
                           {"measurement", stats_json(after.measurement)},
                           {"forward_failures", after.forward_failures}};
  formats::write_json(o.out / "summary.json",
                      {{"test", t.name},
                       {"calibration", file.string()},
                       {"fit_poses", fit_pattern.size()},
                       {"validation_poses", val_pattern.size()},
                       {"before", before_j},
                       {"after", after_j},
                       {"fit",
                        {{"string_pots_rms_residual_mm", formats::number(pots.rms_residual * 1e3)},
                         {"actuators_rms_residual_mm", formats::number(acts.rms_residual * 1e3)}}},
                       {"bounds",
                        {{"command_mm", 0.25}, {"command_deg", 0.05}, {"measurement_mm", 0.2}, {"measurement_deg", 0.03}}},
                       {"within_bounds", ok}});
  fmt::print("{}: {} (set controller.calibration: {})\n", ok ? "within the paper's bounds" : "NOT within the bounds",
             (o.out / "summary.json").string(), file.string());
  return ok ? 0 : 1;
}

}  // namespace marths::launcher
