#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace marths::launcher {

struct CalibrateOptions {
  std::string test;
  std::filesystem::path out;
  std::vector<std::string> sets;
  int fit_poses = 60;
  int validation_poses = 30;
  std::uint64_t seed = 11;
};

// `marths calibrate TEST.yaml --out DIR` (paper 3.3 ii): drives the emulated
// box through a quasi-static pattern, reads the emulated reference instrument,
// fits the actuator and string-pot geometry, and writes DIR/calibration.yaml
// (for controller.calibration) and DIR/summary.json with the errors before and
// after on a validation pattern. Exit 0 when the paper's bounds are met.
int calibrate(const CalibrateOptions& o);

}  // namespace marths::launcher
