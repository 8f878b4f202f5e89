#include "services/numsub/newmark.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "services/numsub/input_checks.hpp"

namespace marths::numsub {

void NewmarkSolver::init(const Structure& s, const NonlinearElements& el, double dt_, const IntegratorOptions& o) {
  n = s.dofs();
  dt = dt_;
  cv = 2.0 / dt;
  cm = 4.0 / dt;
  max_iter = o.newton_iterations;
  rtol = o.rtol;
  atol = o.atol_u;
  auto sym = [](const SparseMat& a, const char* name) {
    if ((SparseMat(a.transpose()) - a).norm() > 1e-12 * (a.norm() + 1.0)) {
      throw std::invalid_argument(std::string("IntegratorOptions: method = newmark factors "
                                              "M 4/dt^2 + C 2/dt + K as LDL^T and needs a symmetric ") +
                                  name);
    }
  };
  sym(s.M, "M");
  sym(s.C, "C");
  sym(s.K, "K");
  lumped = s.lumped_mass();
  k2 = 2.0 * s.K;
  k2.makeCompressed();
  if (lumped) {
    mdiag = cm * s.M.diagonal();
  } else {
    mass_cm = cm * s.M;
    mass_cm.makeCompressed();
  }
  b2 = 2.0 * boundary_matrix(s);
  b2.makeCompressed();
  miota = s.M * s.iota;
  SparseMat keff = (4.0 / (dt * dt)) * s.M + (2.0 / dt) * s.C + s.K;
  keff.makeCompressed();
  ldlt.factor(keff, "IntegratorOptions: method = newmark: M 4/dt^2 + C 2/dt + K");
  rhs = Eigen::VectorXd::Zero(n);
  x0 = Eigen::VectorXd::Zero(n);
  du = Eigen::VectorXd::Zero(n);
  rvec = Eigen::VectorXd::Zero(b2.cols());
  nbl = static_cast<Eigen::Index>(el.bilinear.size());
  for (const auto& e : el.bilinear) pairs.push_back(e.dofs());
  for (const auto& e : el.bouc_wen) pairs.push_back(e.dofs());
  m = static_cast<Eigen::Index>(pairs.size());
  if (m == 0) return;
  // W is dense n x m: refuse sizes whose W would not fit sensibly in memory.
  if (static_cast<double>(n) * static_cast<double>(m) > 2.5e7) {
    throw std::invalid_argument("IntegratorOptions: method = newmark keeps an n x m matrix for " +
                                std::to_string(m) + " nonlinear elements on " + std::to_string(n) +
                                " DOFs (n m = " + num(static_cast<double>(n) * static_cast<double>(m)) +
                                ", limit 2.5e7)");
  }
  W = Eigen::MatrixXd::Zero(n, m);
  for (Eigen::Index e = 0; e < m; ++e) {
    rhs.setZero();
    rhs(pairs[static_cast<std::size_t>(e)].i) = 1.0;
    if (pairs[static_cast<std::size_t>(e)].j >= 0) rhs(pairs[static_cast<std::size_t>(e)].j) = -1.0;
    if (!solve(rhs, x0)) throw std::runtime_error("newmark: cholmod_solve2 failed");
    W.col(e) = x0;
  }
  S = Eigen::MatrixXd::Zero(m, m);
  for (Eigen::Index e = 0; e < m; ++e) S.row(e) = rel_row(e);
  J = Eigen::MatrixXd::Identity(m, m);
  lu = Eigen::PartialPivLU<Eigen::MatrixXd>(m);
  lu.compute(J);
  solves = 0;  // W's m solves are set-up, not steps
  for (Eigen::VectorXd* v : {&d0, &ddot0, &f0, &c0, &d1, &f1, &kt, &h, &delta, &z1, &zd0, &zstart})
    *v = Eigen::VectorXd::Zero(m);
}

bool NewmarkSolver::element(const NonlinearElements& el, Eigen::Index e, double d, double& f, double& t) {
  if (e < nbl) {
    const auto r = el.bilinear[static_cast<std::size_t>(e)].trial(d);
    f = r.force;
    t = r.tangent;
    return true;
  }
  const auto kb = static_cast<std::size_t>(e - nbl);
  const BoucWenElement& w = el.bouc_wen[kb];
  const double ddot1 = cv * (d - d0(e)) - ddot0(e);
  const double za = zstart(e);
  // z = za + dt/2 (zd0 + zdot(ddot1, z))
  double z = za + 0.5 * dt * (zd0(e) + w.zdot(ddot1, za));
  bool ok = false;
  for (int it = 0; it < kZIterations; ++it) {
    const double g = z - za - 0.5 * dt * (zd0(e) + w.zdot(ddot1, z));
    const double dg = 1.0 - 0.5 * dt * w.dzdot_dz(ddot1, z);
    const double step = g / dg;
    z -= step;
    if (std::abs(step) <= 1e-13 * (std::abs(z) + w.z_ultimate())) {
      ok = true;
      break;
    }
  }
  const auto& p = w.params();
  const double gzv = w.dzdot_dddot(ddot1, z), gzz = w.dzdot_dz(ddot1, z);
  z1(e) = z;
  f = w.force(d, z);
  t = p.alpha * p.k0 + (1.0 - p.alpha) * p.k0 * gzv / (1.0 - 0.5 * dt * gzz);
  return ok && std::isfinite(f);
}

bool NewmarkSolver::step(FirstOrderSystem& c, NonlinearElements& el, const Vec3& ag0, const Vec3& ag1,
          std::span<const Vec6> r_e, double* y) noexcept {
  double* u0 = y;
  double* v0 = y + n;
  Eigen::Map<Eigen::VectorXd> u(u0, n), v(v0, n);
  for (std::size_t kf = 0; kf < r_e.size(); ++kf)
    for (std::size_t q = 0; q < 6; ++q) rvec(static_cast<Eigen::Index>(6 * kf + q)) = r_e[kf][q];
  const Eigen::Vector3d ag(ag0[0] + ag1[0], ag0[1] + ag1[1], ag0[2] + ag1[2]);
  rhs.noalias() = -miota * ag;
  if (rvec.size() > 0) rhs.noalias() -= b2 * rvec;
  if (lumped) {
    rhs.array() += mdiag.array() * v.array();
  } else {
    rhs.noalias() += mass_cm * v;
  }
  rhs.noalias() -= k2 * u;
  if (m == 0) {
    if (!solve(rhs, du)) return false;
  } else {
    for (Eigen::Index e = 0; e < m; ++e) {
      d0(e) = rel(u0, e);
      ddot0(e) = rel(v0, e);
      if (e < nbl) {
        f0(e) = el.bilinear[static_cast<std::size_t>(e)].trial(d0(e)).force;
      } else {
        const auto kb = static_cast<std::size_t>(e - nbl);
        const double z = y[c.zi(kb)];
        zstart(e) = z;
        zd0(e) = el.bouc_wen[kb].zdot(ddot0(e), z);
        f0(e) = el.bouc_wen[kb].force(d0(e), z);
      }
      const DofPair& p = pairs[static_cast<std::size_t>(e)];
      rhs(p.i) -= f0(e);
      if (p.j >= 0) rhs(p.j) += f0(e);
    }
    if (!solve(rhs, x0)) return false;
    for (Eigen::Index e = 0; e < m; ++e) c0(e) = d0(e) + rel(x0.data(), e);
    // First guess: the forces of the step's start.
    d1.noalias() = c0 - S * f0;
    bool converged = false;
    for (int it = 0; it < max_iter && !converged; ++it) {
      ++newton;
      for (Eigen::Index e = 0; e < m; ++e) {
        if (!element(el, e, d1(e), f1(e), kt(e))) return false;
      }
      h.noalias() = d1 - c0;
      h.noalias() += S * f1;
      J = S * kt.asDiagonal();
      J.diagonal().array() += 1.0;
      lu.compute(J);
      delta.noalias() = lu.solve(h);
      d1 -= delta;
      converged = true;
      for (Eigen::Index e = 0; e < m; ++e)
        if (!(std::abs(delta(e)) <= rtol * std::abs(d1(e)) + atol)) converged = false;
    }
    if (!converged) return false;
    for (Eigen::Index e = 0; e < m; ++e) {
      if (!element(el, e, d1(e), f1(e), kt(e))) return false;
    }
    du.noalias() = x0 - W * f1;
  }
  if (!du.allFinite()) return false;
  u += du;
  v = cv * du - v;
  for (Eigen::Index e = nbl; e < m; ++e) {
    const auto kb = static_cast<std::size_t>(e - nbl);
    const BoucWenElement& w = el.bouc_wen[kb];
    const double ddot1 = rel(v0, e);
    const double z0 = zstart(e);
    y[c.zi(kb)] = z1(e);
    y[c.ei(kb)] += 0.5 * dt * (w.dissipation_rate(ddot0(e), z0) + w.dissipation_rate(ddot1, z1(e)));
  }
  return true;
}

}  // namespace marths::numsub
