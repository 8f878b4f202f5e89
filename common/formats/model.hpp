// The identified model, model.json: written by `marths sysid`, read by
// `marths design` and by the controller's extrapolation baseline
// (controller.compensation extrapolation). A continuous-time MIMO state
// space (six Cartesian commands in, six measured poses out, SI) with the
// fit it came from.
#pragma once

#include <array>
#include <complex>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace marths::formats {

using Matrix6c = Eigen::Matrix<std::complex<double>, 6, 6>;

// dx/dt = A x + B u, y = C x + D u; six inputs, six outputs, SI.
struct StateSpace {
  Eigen::MatrixXd a, b, c, d;
};

// Checks sizes (6 in, 6 out), finiteness and stability (every eigenvalue of
// A with real part < 0); throws naming `what` and the offending value.
void check_model(const StateSpace& m, const std::string& what);

// H(j 2 pi f).
Matrix6c response(const StateSpace& m, double f_hz);

// One output's transfer functions as written: H_ij(s) = N_ij(s) / D_i(s),
// coefficients in descending powers of s.
struct ModelRow {
  std::vector<double> denominator;               // n + 1, leading 1
  std::vector<std::vector<double>> numerators;   // per input, n each
  std::vector<std::complex<double>> poles;       // roots of D, 1/s
  int ceres_iterations = 0;
  double cost_initial = 0.0, cost_final = 0.0;
};

struct ModelFit {
  double band_low_hz = 0.0, band_high_hz = 0.0;
  int lines = 0;
  double sample_rate_hz = 0.0, control_rate_hz = 0.0;
  int segment_samples = 0, averages = 0;
  std::array<double, 6> excitation_rms{};
  Eigen::MatrixXd relative_rms_error, max_normalised_error;  // 6 x 6
};

struct ModelFile {
  std::string test;
  std::uint64_t test_hash = 0;
  int order_per_output = 0;
  StateSpace model;
  std::vector<ModelRow> rows;  // six
  ModelFit fit;
};

// Throws std::runtime_error naming the file if it cannot be written.
void write_model_file(const std::filesystem::path& file, const ModelFile& m);
// All of it; throws naming the file, the field and the value. The state
// space is checked (check_model).
ModelFile read_model_file(const std::filesystem::path& file);

// Just A, B, C, D, checked (what the design and the baseline need: a model
// written by hand needs no more). Throws naming the file and field.
StateSpace load_model(const std::filesystem::path& file);

// fit.control_rate_hz of a model file, or 0 without one.
double model_control_rate(const std::filesystem::path& file);

}  // namespace marths::formats
