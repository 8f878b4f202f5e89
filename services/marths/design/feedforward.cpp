#include "services/marths/design/feedforward.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace marths::design {

std::array<Matrix6, 4> moments(const StateSpace& m) {
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(m.a);
  std::array<Matrix6, 4> h;
  Eigen::MatrixXd x = m.b;
  for (int k = 0; k < 4; ++k) {
    x = lu.solve(x);  // A^-(k+1) B
    h[static_cast<std::size_t>(k)] = -m.c * x;
  }
  h[0] += m.d;
  return h;
}

Feedforward series_inverse(const StateSpace& m, int order) {
  if (order < 0 || order > 3) throw std::runtime_error(fmt::format("feedforward order {} is not in 0..3", order));
  const std::array<Matrix6, 4> h = moments(m);
  const Eigen::FullPivLU<Matrix6> lu0(h[0]);
  if (!lu0.isInvertible() || lu0.rcond() < 1e-9)
    throw std::runtime_error(fmt::format("the model's DC gain matrix is singular (rcond {:.3g}): nothing to invert", lu0.rcond()));
  Feedforward ff;
  ff.order = order;
  for (auto& g : ff.g) g.setZero();
  // Coefficients of s^k in H G = I: sum_{i=0..k} H_i G_(k-i) = delta_k.
  ff.g[0] = lu0.inverse();
  for (int k = 1; k <= order; ++k) {
    Matrix6 acc = Matrix6::Zero();
    for (int i = 1; i <= k; ++i) acc += h[static_cast<std::size_t>(i)] * ff.g[static_cast<std::size_t>(k - i)];
    ff.g[static_cast<std::size_t>(k)] = -lu0.solve(acc);
  }
  return ff;
}

Feedforward design_feedforward(const StateSpace& m, int order, double band_hz, int lines) {
  if (order < 0 || order > 3) throw std::runtime_error(fmt::format("feedforward order {} is not in 0..3", order));
  if (!(band_hz > 0.0) || !std::isfinite(band_hz))
    throw std::runtime_error(fmt::format("feedforward band {} Hz must be positive", band_hz));
  if (lines < order + 2) throw std::runtime_error(fmt::format("feedforward: {} lines are too few", lines));
  const int p = order + 1;
  // Unknowns scaled by w_max^k so that the columns are of one size.
  const double w_max = 2.0 * std::numbers::pi * band_hz;
  // Per line: sum_k (j w)^k H G_k = I, real and imaginary parts; one column
  // of G at a time shares the matrix, so solve all six right-hand sides.
  Eigen::MatrixXd a(2 * 6 * lines, 6 * p);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(2 * 6 * lines, 6);
  for (int l = 0; l < lines; ++l) {
    const double f = band_hz * l / (lines - 1);
    const Matrix6c h = response(m, f);
    const std::complex<double> s(0.0, 2.0 * std::numbers::pi * f / w_max);  // scaled
    std::complex<double> sk = 1.0;
    for (int k = 0; k < p; ++k, sk *= s) {
      const Matrix6c blk = sk * h;
      a.block(12 * l, 6 * k, 6, 6) = blk.real();
      a.block(12 * l + 6, 6 * k, 6, 6) = blk.imag();
    }
    rhs.block(12 * l, 0, 6, 6) = Matrix6::Identity();
  }
  const Eigen::MatrixXd g = a.colPivHouseholderQr().solve(rhs);
  if (!g.allFinite()) throw std::runtime_error("feedforward: the band fit failed (non-finite solution)");
  Feedforward ff;
  ff.order = order;
  ff.band_hz = band_hz;
  for (auto& gk : ff.g) gk.setZero();
  double scale = 1.0;
  for (int k = 0; k < p; ++k, scale /= w_max) ff.g[static_cast<std::size_t>(k)] = g.block(6 * k, 0, 6, 6) * scale;
  return ff;
}

Matrix6c response(const Feedforward& ff, double f_hz) {
  const std::complex<double> s(0.0, 2.0 * std::numbers::pi * f_hz);
  Matrix6c g = Matrix6c::Zero();
  std::complex<double> sk = 1.0;
  for (int k = 0; k <= ff.order; ++k, sk *= s) g += sk * ff.g[static_cast<std::size_t>(k)].cast<std::complex<double>>();
  return g;
}

double max_inverse_error(const StateSpace& m, const Feedforward& ff, double f_max_hz, int lines) {
  double worst = 0.0;
  for (int l = 0; l < lines; ++l) {
    const double f = f_max_hz * l / (lines - 1);
    const Matrix6c e = response(m, f) * response(ff, f) - Matrix6c::Identity();
    worst = std::max(worst, e.cwiseAbs().maxCoeff());
  }
  return worst;
}

formats::ControllerFile controller_file(const Feedforward& ff, const std::string& source, const StateSpace& m) {
  formats::ControllerFile c;
  c.source_model = source;
  c.feedforward = ff;
  c.check = {{"what", "max over lines of the largest |entry| of H(j 2 pi f) G(j 2 pi f) - I"},
             {"0_1hz", max_inverse_error(m, ff, 1.0)},
             {"0_2hz", max_inverse_error(m, ff, 2.0)},
             {"0_5hz", max_inverse_error(m, ff, 5.0)},
             {"0_10hz", max_inverse_error(m, ff, 10.0)}};
  return c;
}

void write_controller(const std::filesystem::path& file, const Feedforward& ff, const std::string& source,
                      const StateSpace& m) {
  formats::write_controller_file(file, controller_file(ff, source, m));
}

Feedforward load_feedforward(const std::filesystem::path& file) {
  const formats::Json j = formats::read_json(file);
  if (j.is_object() && j.contains("A") && !j.contains("feedforward")) return design_feedforward(load_model(file));
  return formats::read_feedforward(file);
}

}  // namespace marths::design
