#pragma once

#include <filesystem>

namespace marths::launcher {

struct DesignOptions {
  std::filesystem::path model;  // marths sysid's model.json
  std::filesystem::path out;    // the controller file (JSON)
  int order = 3;                // highest target derivative the feedforward uses
  double band_hz = 5.0;         // G fitted to H^-1 over 0..band
};

// `marths design MODEL --out CONTROLLER`: the feedforward inverse of the
// identified model (services/design/feedforward.hpp), written for the
// controller (controller.model), with how well it inverts the model.
int design(const DesignOptions& options);

}  // namespace marths::launcher
