#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace marths::launcher {

struct DesignOptions {
  std::filesystem::path model;  // marths sysid's model.json
  std::filesystem::path out;    // the controller file (JSON)
  int order = 3;                // highest target derivative the feedforward uses
  double band_hz = 5.0;         // G fitted to H^-1 over 0..band
  std::filesystem::path weights;  // YAML with an lqg section: also design the feedback (ff+fb)
  double control_rate_hz = 0;   // the feedback's rate; 0: the model's fit.control_rate_hz
  // With weights: also close the designed loop on the emulator's own
  // equations of this test (sysid::emulator_tick_model), which cover the
  // band the identified model does not, and report it (and in the file).
  std::filesystem::path check;
  std::vector<std::string> check_sets;
};

// `marths design MODEL --out CONTROLLER`: the feedforward inverse of the
// identified model (services/marths/design/feedforward.hpp), written for the
// controller (controller.model), with how well it inverts the model; with
// --weights also the LQG/LTR feedback (services/marths/design/lqg.hpp) and its margins.
int design(const DesignOptions& options);

}  // namespace marths::launcher
