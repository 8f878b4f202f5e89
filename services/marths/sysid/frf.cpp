#include "services/marths/sysid/frf.hpp"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "common/fft.hpp"

namespace marths::sysid {
FrfEstimate estimate_h1(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y, double fs, const WelchOptions& o) {
  const Eigen::Index n = u.rows();
  if (y.rows() != n) {
    throw std::invalid_argument("estimate_h1: inputs have " + std::to_string(n) + " samples, outputs " +
                                std::to_string(y.rows()));
  }
  if (o.segment < 4 || o.overlap < 0 || o.overlap >= o.segment) {
    throw std::invalid_argument("estimate_h1: segment " + std::to_string(o.segment) + " and overlap " +
                                std::to_string(o.overlap) + " must satisfy 0 <= overlap < segment, segment >= 4");
  }
  if (n < o.segment) {
    throw std::invalid_argument("estimate_h1: " + std::to_string(n) + " samples are fewer than one segment (" +
                                std::to_string(o.segment) + ")");
  }
  if (!(fs > 0.0)) throw std::invalid_argument("estimate_h1: sample rate must be > 0");
  const int len = o.segment;
  const int step = len - o.overlap;
  const int bins = len / 2 + 1;
  const auto m = u.cols();
  const auto p = y.cols();
  const auto segments = static_cast<int>((n - o.overlap) / step);

  // The periodic Hann window (scipy.signal.get_window('hann', L)).
  Eigen::VectorXd w(len);
  for (int k = 0; k < len; ++k) w(k) = 0.5 * (1.0 - std::cos(2.0 * std::numbers::pi * k / len));
  const double scale = 1.0 / (fs * w.squaredNorm());

  FrfEstimate e;
  e.fs = fs;
  e.segment = len;
  e.overlap = o.overlap;
  e.averages = segments;
  e.f.resize(bins);
  for (int b = 0; b < bins; ++b) e.f[b] = b * fs / len;
  e.guu.assign(bins, Eigen::MatrixXcd::Zero(m, m));
  e.gyy.assign(bins, Eigen::MatrixXcd::Zero(p, p));
  e.gyu.assign(bins, Eigen::MatrixXcd::Zero(p, m));

  RealFft fft(len);
  Eigen::MatrixXcd uf(bins, m), yf(bins, p);
  auto transform = [&](const Eigen::MatrixXd& x, Eigen::Index col, Eigen::Index start, Eigen::MatrixXcd& out) {
    const double mean = x.col(col).segment(start, len).mean();
    for (int k = 0; k < len; ++k) fft.time()[k] = (x(start + k, col) - mean) * w(k);
    fft.forward();
    for (int b = 0; b < bins; ++b) out(b, col) = fft.freq()[b];
  };
  for (int s = 0; s < segments; ++s) {
    const Eigen::Index start = static_cast<Eigen::Index>(s) * step;
    for (Eigen::Index j = 0; j < m; ++j) transform(u, j, start, uf);
    for (Eigen::Index i = 0; i < p; ++i) transform(y, i, start, yf);
    for (int b = 0; b < bins; ++b) {
      const Eigen::VectorXcd ub = uf.row(b).transpose();
      const Eigen::VectorXcd yb = yf.row(b).transpose();
      e.guu[b] += ub * ub.adjoint();
      e.gyy[b] += yb * yb.adjoint();
      e.gyu[b] += yb * ub.adjoint();
    }
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  e.h.resize(bins);
  e.coherence.resize(bins);
  for (int b = 0; b < bins; ++b) {
    // One-sided: double everything but DC and, for an even length, Nyquist.
    const double c = scale / segments * ((b == 0 || (len % 2 == 0 && b == len / 2)) ? 1.0 : 2.0);
    e.guu[b] *= c;
    e.gyy[b] *= c;
    e.gyu[b] *= c;
    const Eigen::FullPivLU<Eigen::MatrixXcd> lu(e.guu[b]);
    // Relative threshold: a bin without excitation has Guu near rounding.
    double trace = 0.0;
    for (Eigen::Index j = 0; j < m; ++j) trace += std::abs(e.guu[b](j, j));
    bool singular = !(trace > 0.0) || !lu.isInvertible();
    if (!singular) {
      const double rcond = 1.0 / (lu.inverse().cwiseAbs().rowwise().sum().maxCoeff() *
                                  e.guu[b].cwiseAbs().rowwise().sum().maxCoeff());
      singular = rcond < 1e-12;
    }
    if (singular) {
      e.h[b] = Eigen::MatrixXcd::Constant(p, m, {nan, nan});
      e.coherence[b] = Eigen::VectorXd::Constant(p, nan);
      continue;
    }
    e.h[b] = e.gyu[b] * lu.inverse();
    const Eigen::MatrixXcd explained = e.h[b] * e.gyu[b].adjoint();
    e.coherence[b].resize(p);
    for (Eigen::Index i = 0; i < p; ++i) {
      const double gyy = e.gyy[b](i, i).real();
      e.coherence[b](i) = gyy > 0.0 ? explained(i, i).real() / gyy : nan;
    }
  }
  return e;
}

}  // namespace marths::sysid
