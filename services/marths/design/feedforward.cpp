#include "services/marths/design/feedforward.hpp"
#include "services/marths/design/json_io.hpp"

#include <cmath>
#include <fstream>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

namespace marths::design {

void check_model(const StateSpace& m, const std::string& what) {
  const Eigen::Index n = m.a.rows();
  if (n == 0 || m.a.cols() != n) throw std::runtime_error(fmt::format("{}: A is {}x{}, not square", what, n, m.a.cols()));
  if (m.b.rows() != n || m.b.cols() != 6)
    throw std::runtime_error(fmt::format("{}: B is {}x{}, want {}x6 (six Cartesian inputs)", what, m.b.rows(), m.b.cols(), n));
  if (m.c.rows() != 6 || m.c.cols() != n)
    throw std::runtime_error(fmt::format("{}: C is {}x{}, want 6x{}", what, m.c.rows(), m.c.cols(), n));
  if (m.d.rows() != 6 || m.d.cols() != 6)
    throw std::runtime_error(fmt::format("{}: D is {}x{}, want 6x6", what, m.d.rows(), m.d.cols()));
  if (!m.a.allFinite() || !m.b.allFinite() || !m.c.allFinite() || !m.d.allFinite())
    throw std::runtime_error(fmt::format("{}: non-finite entries in A, B, C or D", what));
  const Eigen::VectorXcd ev = m.a.eigenvalues();
  for (Eigen::Index i = 0; i < ev.size(); ++i) {
    if (!(ev(i).real() < 0.0))
      throw std::runtime_error(fmt::format("{}: unstable model, eigenvalue {:.6g}{:+.6g}j of A", what, ev(i).real(), ev(i).imag()));
  }
}

StateSpace load_model(const std::filesystem::path& file) {
  const YAML::Node j = load_json(file);
  const std::string f = file.string();
  StateSpace m;
  m.a = read_matrix(j["A"], f, "A");
  m.b = read_matrix(j["B"], f, "B");
  m.c = read_matrix(j["C"], f, "C");
  m.d = read_matrix(j["D"], f, "D");
  check_model(m, f);
  return m;
}

Matrix6c response(const StateSpace& m, double f_hz) {
  const std::complex<double> s(0.0, 2.0 * std::numbers::pi * f_hz);
  const Eigen::Index n = m.a.rows();
  const Eigen::MatrixXcd si_a = s * Eigen::MatrixXcd::Identity(n, n) - m.a.cast<std::complex<double>>();
  const Eigen::MatrixXcd x = si_a.partialPivLu().solve(m.b.cast<std::complex<double>>());
  return m.c.cast<std::complex<double>>() * x + m.d.cast<std::complex<double>>();
}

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

void write_controller(const std::filesystem::path& file, const Feedforward& ff, const std::string& source,
                      const StateSpace& m, const std::string& extra) {
  std::string j = "{\n";
  j += "  \"description\": \"marths design: feedforward x_cmd = sum_k G[k] d^k x_target/dt^k (k = 0..order; x, v, a "
       "from numsub, the jerk a difference of a), the series inverse of the identified model H(s) at s = 0: "
       "H(j w) G(j w) ~ I by least squares over 0..band_hz\",\n";
  j += fmt::format("  \"source_model\": \"{}\",\n", source);
  j += fmt::format("  \"feedforward\": {{\"order\": {}, \"band_hz\": {:.17g},\n    \"G\": [", ff.order, ff.band_hz);
  for (int k = 0; k < 4; ++k) j += (k ? ",\n    " : "") + json_matrix(ff.g[static_cast<std::size_t>(k)]);
  j += "]},\n";
  j += "  \"check\": {\"what\": \"max over lines of the largest |entry| of H(j 2 pi f) G(j 2 pi f) - I\", ";
  j += fmt::format("\"0_1hz\": {:.6g}, \"0_2hz\": {:.6g}, \"0_5hz\": {:.6g}, \"0_10hz\": {:.6g}}}\n",
                   max_inverse_error(m, ff, 1.0), max_inverse_error(m, ff, 2.0), max_inverse_error(m, ff, 5.0),
                   max_inverse_error(m, ff, 10.0));
  if (!extra.empty()) j.insert(j.size() - 1, ",\n" + extra);  // before the last newline
  j += "}\n";
  std::ofstream out(file);
  out << j;
  if (!out) throw std::runtime_error(fmt::format("{}: cannot write", file.string()));
}

Feedforward load_feedforward(const std::filesystem::path& file) {
  const YAML::Node j = load_json(file);
  const std::string f = file.string();
  if (j["A"]) return design_feedforward(load_model(file));
  const YAML::Node ffn = j["feedforward"];
  if (!ffn || !ffn.IsMap())
    throw std::runtime_error(fmt::format("{}: neither a marths design file ('feedforward') nor a model ('A')", f));
  Feedforward ff;
  try {
    ff.order = ffn["order"].as<int>();
  } catch (const YAML::Exception&) {
    throw std::runtime_error(fmt::format("{}: 'feedforward.order' missing or not an integer", f));
  }
  if (ff.order < 0 || ff.order > 3) throw std::runtime_error(fmt::format("{}: 'feedforward.order' {} is not in 0..3", f, ff.order));
  if (ffn["band_hz"]) ff.band_hz = ffn["band_hz"].as<double>();
  const YAML::Node g = ffn["G"];
  if (!g || !g.IsSequence() || g.size() != 4)
    throw std::runtime_error(fmt::format("{}: 'feedforward.G' must be a list of four 6x6 matrices", f));
  for (std::size_t k = 0; k < 4; ++k) {
    const Eigen::MatrixXd m = read_matrix(g[k], f, fmt::format("feedforward.G[{}]", k));
    if (m.rows() != 6 || m.cols() != 6)
      throw std::runtime_error(fmt::format("{}: 'feedforward.G[{}]' is {}x{}, want 6x6", f, k, m.rows(), m.cols()));
    if (!m.allFinite()) throw std::runtime_error(fmt::format("{}: 'feedforward.G[{}]' has non-finite entries", f, k));
    ff.g[k] = m;
  }
  return ff;
}

}  // namespace marths::design
