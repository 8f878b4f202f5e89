#include "services/marths/design/riccati.hpp"

#include <stdexcept>

#include <fmt/format.h>
#include <unsupported/Eigen/MatrixFunctions>

namespace marths::design {

DareResult solve_dare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                      const Eigen::MatrixXd& r, int max_iterations, double tolerance) {
  const Eigen::Index n = a.rows(), m = b.cols();
  if (a.cols() != n || b.rows() != n || q.rows() != n || q.cols() != n || r.rows() != m || r.cols() != m)
    throw std::runtime_error(fmt::format("solve_dare: sizes A {}x{}, B {}x{}, Q {}x{}, R {}x{} do not agree", a.rows(),
                                         a.cols(), b.rows(), b.cols(), q.rows(), q.cols(), r.rows(), r.cols()));
  const Eigen::LLT<Eigen::MatrixXd> rl(r);
  if (rl.info() != Eigen::Success) throw std::runtime_error("solve_dare: R is not positive definite");
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd ak = a, gk = b * rl.solve(b.transpose()), hk = q;
  DareResult res;
  double change = 0;
  for (int it = 1; it <= max_iterations; ++it) {
    const Eigen::PartialPivLU<Eigen::MatrixXd> w(eye + gk * hk);
    const Eigen::MatrixXd wa = w.solve(ak);         // W^-1 A
    const Eigen::MatrixXd wg = w.solve(gk);         // W^-1 G
    const Eigen::MatrixXd h1 = hk + ak.transpose() * hk * wa;
    gk = gk + ak * wg * ak.transpose();
    ak = ak * wa;
    change = (h1 - hk).cwiseAbs().maxCoeff() / std::max(1e-300, h1.cwiseAbs().maxCoeff());
    hk = 0.5 * (h1 + h1.transpose());
    gk = 0.5 * (gk + gk.transpose());
    res.iterations = it;
    if (change < tolerance) break;
  }
  if (!(change < tolerance) || !hk.allFinite())
    throw std::runtime_error(fmt::format("solve_dare: no convergence in {} iterations (last relative change {:.3g})",
                                         max_iterations, change));
  res.x = hk;
  const Eigen::MatrixXd s = r + b.transpose() * hk * b;
  res.k = s.ldlt().solve(b.transpose() * hk * a);
  const Eigen::MatrixXd resid = a.transpose() * hk * a - a.transpose() * hk * b * res.k + q - hk;
  res.residual = resid.cwiseAbs().maxCoeff() / std::max(1e-300, hk.cwiseAbs().maxCoeff());
  return res;
}

// Diagonal similarity D^-1 M D with powers of two that makes row and column
// norms alike (Parlett-Reinsch, as LAPACK's gebal without permutation).
// marths sysid's companion form has entries from 1 to 1e9; Eigen's matrix
// exponential of it unbalanced differs from scipy's expm by 7e-7 (relative),
// balanced by 6e-14 (tests/unit/test_riccati.cpp).
Eigen::VectorXd balance(Eigen::MatrixXd& m) {
  const Eigen::Index n = m.rows();
  Eigen::VectorXd d = Eigen::VectorXd::Ones(n);
  for (bool changed = true; changed;) {
    changed = false;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double c = m.col(i).cwiseAbs().sum() - std::abs(m(i, i));
      const double r = m.row(i).cwiseAbs().sum() - std::abs(m(i, i));
      if (c == 0.0 || r == 0.0) continue;
      double f = 1.0, cc = c, rr = r;
      while (cc < rr / 2) { cc *= 2; rr /= 2; f *= 2; }
      while (cc >= rr * 2) { cc /= 2; rr *= 2; f /= 2; }
      if ((cc + rr) < 0.95 * (c + r)) {
        changed = true;
        d(i) *= f;
        m.row(i) /= f;
        m.col(i) *= f;
      }
    }
  }
  return d;
}

void zoh(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double dt, Eigen::MatrixXd& ad, Eigen::MatrixXd& bd) {
  const Eigen::Index n = a.rows(), m = b.cols();
  Eigen::MatrixXd big = Eigen::MatrixXd::Zero(n + m, n + m);
  big.topLeftCorner(n, n) = a * dt;
  // Bd is linear in B: scale it to 1, as its columns (zero rows below) cannot
  // be balanced.
  const double beta = std::max(1e-300, (b * dt).cwiseAbs().maxCoeff());
  big.topRightCorner(n, m) = b * dt / beta;
  const Eigen::VectorXd d = balance(big);  // big is now D^-1 M D
  // e^M = D e^(D^-1 M D) D^-1.
  const Eigen::MatrixXd e = d.asDiagonal() * big.exp() * d.cwiseInverse().asDiagonal();
  ad = e.topLeftCorner(n, n);
  bd = e.topRightCorner(n, m) * beta;
}

}  // namespace marths::design
