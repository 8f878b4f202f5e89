// The controller file: written by `marths design`, read by the controller
// (controller.model). It holds what the controller runs (the feedforward's
// matrices, the LQG feedback's matrices and limits) and what the design
// measured of them (the inverse's check, the margins, the check on the
// emulator), which the controller does not read. The design algorithms are
// services/marths/design; these are only their results.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>

#include <Eigen/Dense>

#include "common/formats/json.hpp"

namespace marths::formats {

using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Array6d = std::array<double, 6>;

// x_cmd = sum_k g[k] d^k x_target / dt^k, k = 0..order.
struct Feedforward {
  int order = 3;                 // highest derivative used (0..3)
  double band_hz = 0.0;          // fitted over 0..band_hz (0: the series at s = 0)
  std::array<Matrix6, 4> g{};
};

// The feedback's roll-off at dt: xf' = af xf + bf v, u = cf xf + df v (no
// states without one: df = I).
struct OutputFilter {
  Eigen::MatrixXd af, bf, cf, df;
  Eigen::Index states() const { return af.rows(); }
};

// The LQG/LTR compensator at the control period dt, as the controller runs
// it (services/controller/feedback.hpp).
struct FeedbackGains {
  double dt = 0;
  Eigen::MatrixXd ad, bd, c, kx, kz, m;
  OutputFilter filter;  // empty (0 states) without a roll-off
  Array6d limit{};
};

struct ControllerFile {
  std::string source_model;  // the model.json it was designed from (absolute)
  Feedforward feedforward;
  Json check;                // the inverse's error over bands (written as given)
  std::optional<FeedbackGains> feedback;
  // The feedback section's other members (description, control_rate_hz,
  // states, integrator, weights, riccati), written as given; weights.limit
  // is the gains' limit.
  Json feedback_design;
  Json margins;         // null: none
  Json emulator_check;  // null: none
};

// Throws naming the file if it cannot be written.
void write_controller_file(const std::filesystem::path& file, const ControllerFile& c);
// Throws naming the file, the field and the value.
ControllerFile read_controller_file(const std::filesystem::path& file);

// The feedforward of a controller file. A model.json of marths sysid is
// refused with what to do (the feedforward is designed by marths design).
Feedforward read_feedforward(const std::filesystem::path& file);
// The feedback of a controller file; throws if it has none.
FeedbackGains read_feedback(const std::filesystem::path& file);
// Checks a feedforward's order and matrices; throws naming `what`.
void check_feedforward(const Feedforward& ff, const std::string& what);

}  // namespace marths::formats
