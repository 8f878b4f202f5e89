#include "services/numsub/first_order_system.hpp"

#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "services/numsub/input_checks.hpp"

namespace marths::numsub {

FirstOrderSystem::FirstOrderSystem(const Structure& s, NonlinearElements elements, double dt, bool rate)
    : rate_form(rate), el(std::move(elements)) {
  s.validate();
  el.validate(s.dofs());
  if (!(std::isfinite(dt) && dt > 0.0)) {
    throw std::invalid_argument("integrator: dt = " + num(dt) + " s, must be positive");
  }
  n = s.dofs();
  nbw = static_cast<Eigen::Index>(el.bouc_wen.size());
  nbl_rate = rate ? static_cast<Eigen::Index>(el.bilinear.size()) : 0;
  N = 2 * n + 2 * nbw + nbl_rate;
  inv_dt = 1.0 / dt;
  interfaces = s.interfaces;
  iota = s.iota;
  lumped = s.lumped_mass();
  const SparseMat b = boundary_matrix(s);
  if (lumped) {
    minv = s.M.diagonal().cwiseInverse();
    minv_k = minv.asDiagonal() * s.K;
    minv_c = minv.asDiagonal() * s.C;
    minv_b = minv.asDiagonal() * b;
  } else {
    if (!el.empty()) {
      throw std::invalid_argument(
          "integrator: nonlinear elements need a lumped (diagonal) M; this M has "
          "off-diagonal entries");
    }
    if (n > 2000) {
      throw std::invalid_argument("integrator: non-lumped M with " + std::to_string(n) +
                                  " DOFs; M^-1 K is formed densely, limit 2000");
    }
    const Eigen::LLT<Eigen::MatrixXd> llt{Eigen::MatrixXd(s.M)};
    minv_k = Eigen::MatrixXd(llt.solve(Eigen::MatrixXd(s.K))).sparseView(0.0, 1e-300);
    minv_c = Eigen::MatrixXd(llt.solve(Eigen::MatrixXd(s.C))).sparseView(0.0, 1e-300);
    minv_b = Eigen::MatrixXd(llt.solve(Eigen::MatrixXd(b))).sparseView(0.0, 1e-300);
  }
  minv_k.makeCompressed();
  minv_c.makeCompressed();
  minv_b.makeCompressed();
  forcing0 = Eigen::VectorXd::Zero(n);
  dforcing = Eigen::VectorXd::Zero(n);
  rvec = Eigen::VectorXd::Zero(6 * static_cast<Eigen::Index>(interfaces.size()));
  build_jacobian_pattern();
}

void FirstOrderSystem::build_jacobian_pattern() {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<std::size_t>(N + n + minv_k.nonZeros() + minv_c.nonZeros()) +
            16 * (el.bilinear.size() + el.bouc_wen.size()));
  for (Eigen::Index k = 0; k < N; ++k) t.emplace_back(k, k, 0.0);  // ScaleAddI needs them
  for (Eigen::Index i = 0; i < n; ++i) t.emplace_back(i, n + i, 1.0);
  for (int c = 0; c < minv_k.outerSize(); ++c)
    for (SparseMat::InnerIterator it(minv_k, c); it; ++it)
      t.emplace_back(n + it.row(), it.col(), -it.value());
  for (int c = 0; c < minv_c.outerSize(); ++c)
    for (SparseMat::InnerIterator it(minv_c, c); it; ++it)
      t.emplace_back(n + it.row(), n + it.col(), -it.value());
  // Entries of a spring of stiffness k between i and j (dv rows, u columns).
  auto spring = [&](const DofPair& d, double k) {
    t.emplace_back(n + d.i, d.i, -mi(d.i) * k);
    if (d.j >= 0) {
      t.emplace_back(n + d.i, d.j, mi(d.i) * k);
      t.emplace_back(n + d.j, d.i, mi(d.j) * k);
      t.emplace_back(n + d.j, d.j, -mi(d.j) * k);
    }
  };
  for (std::size_t k = 0; k < el.bilinear.size(); ++k) {
    const auto& e = el.bilinear[k];
    if (!rate_form) {
      spring(e.dofs(), 0.0);  // tangent filled per evaluation
    } else {
      spring(e.dofs(), e.params().alpha * e.params().k0);
      t.emplace_back(n + e.dofs().i, fi(k), -mi(e.dofs().i));
      t.emplace_back(fi(k), n + e.dofs().i, 0.0);
      if (e.dofs().j >= 0) {
        t.emplace_back(n + e.dofs().j, fi(k), mi(e.dofs().j));
        t.emplace_back(fi(k), n + e.dofs().j, 0.0);
      }
    }
  }
  for (std::size_t k = 0; k < el.bouc_wen.size(); ++k) {
    const auto& e = el.bouc_wen[k];
    const auto& d = e.dofs();
    const double kh = (1.0 - e.params().alpha) * e.params().k0;
    spring(d, e.params().alpha * e.params().k0);
    t.emplace_back(n + d.i, zi(k), -mi(d.i) * kh);
    t.emplace_back(zi(k), n + d.i, 0.0);
    t.emplace_back(ei(k), n + d.i, 0.0);
    t.emplace_back(ei(k), zi(k), 0.0);
    if (d.j >= 0) {
      t.emplace_back(n + d.j, zi(k), mi(d.j) * kh);
      t.emplace_back(zi(k), n + d.j, 0.0);
      t.emplace_back(ei(k), n + d.j, 0.0);
    }
  }
  jconst = SparseMat(N, N);
  jconst.setFromTriplets(t.begin(), t.end());  // explicit zeros are kept: the pattern
  jconst.makeCompressed();
  jval = Eigen::Map<const Eigen::VectorXd>(jconst.valuePtr(), jconst.nonZeros());
  jptr.assign(jconst.outerIndexPtr(), jconst.outerIndexPtr() + N + 1);
  jidx.assign(jconst.innerIndexPtr(), jconst.innerIndexPtr() + jconst.nonZeros());
  auto pos = [&](Eigen::Index r, Eigen::Index c) -> int {
    if (r < 0 || c < 0) return -1;
    for (int k = jconst.outerIndexPtr()[c]; k < jconst.outerIndexPtr()[c + 1]; ++k)
      if (jconst.innerIndexPtr()[k] == r) return k;
    throw std::logic_error("integrator: Jacobian pattern lacks an element entry");
  };
  auto jn = [](const DofPair& d, Eigen::Index off) { return d.j >= 0 ? off + d.j : -1; };
  for (std::size_t k = 0; k < el.bilinear.size(); ++k) {
    const DofPair d = el.bilinear[k].dofs();
    if (!rate_form) {
      pos_bl.push_back(pos(n + d.i, d.i));
      pos_bl.push_back(d.j >= 0 ? pos(n + d.i, d.j) : -1);
      pos_bl.push_back(d.j >= 0 ? pos(jn(d, n), d.i) : -1);
      pos_bl.push_back(d.j >= 0 ? pos(jn(d, n), d.j) : -1);
    } else {
      pos_bl.push_back(pos(fi(k), n + d.i));
      pos_bl.push_back(d.j >= 0 ? pos(fi(k), jn(d, n)) : -1);
      pos_bl.push_back(-1);
      pos_bl.push_back(-1);
    }
  }
  for (std::size_t k = 0; k < el.bouc_wen.size(); ++k) {
    const DofPair d = el.bouc_wen[k].dofs();
    pos_bw.push_back(pos(zi(k), n + d.i));
    pos_bw.push_back(d.j >= 0 ? pos(zi(k), jn(d, n)) : -1);
    pos_bw.push_back(pos(zi(k), zi(k)));
    pos_bw.push_back(pos(ei(k), n + d.i));
    pos_bw.push_back(d.j >= 0 ? pos(ei(k), jn(d, n)) : -1);
    pos_bw.push_back(pos(ei(k), zi(k)));
  }
}

void FirstOrderSystem::set_inputs(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e, double t0) {
  for (std::size_t k = 0; k < r_e.size(); ++k)
    for (std::size_t c = 0; c < 6; ++c) rvec(static_cast<Eigen::Index>(6 * k + c)) = r_e[k][c];
  const Eigen::Map<const Eigen::Vector3d> a0(ag0.data()), a1(ag1.data());
  // M^-1 (-M iota a_g) = -iota a_g for any M: the ground term needs no solve.
  forcing0.noalias() = -iota * a0;
  if (rvec.size() > 0) forcing0.noalias() -= minv_b * rvec;
  dforcing.noalias() = iota * (a0 - a1);
  t_step = t0;
}

void FirstOrderSystem::rhs(double time, const double* y, double* yd) const noexcept {
  const Eigen::Map<const Eigen::VectorXd> u(y, n), v(y + n, n);
  Eigen::Map<Eigen::VectorXd> du(yd, n), dv(yd + n, n);
  du = v;
  const double frac = (time - t_step) * inv_dt;
  dv = forcing0 + frac * dforcing;
  dv.noalias() -= minv_k * u;
  dv.noalias() -= minv_c * v;
  const double* uu = y;
  const double* vv = y + n;
  double* dvv = yd + n;
  for (std::size_t k = 0; k < el.bilinear.size(); ++k) {
    const auto& e = el.bilinear[k];
    const double d = rel(uu, e.dofs());
    if (!rate_form) {
      add_force(dvv, e.dofs(), e.trial(d).force);
    } else {
      const auto& p = e.params();
      const double fe = y[fi(k)];
      const double ddot = rel(vv, e.dofs());
      add_force(dvv, e.dofs(), p.alpha * p.k0 * d + fe);
      const bool yielding = std::abs(fe) >= (1.0 - p.alpha) * p.fy && fe * ddot > 0.0;
      yd[fi(k)] = yielding ? 0.0 : (1.0 - p.alpha) * p.k0 * ddot;
    }
  }
  for (std::size_t k = 0; k < el.bouc_wen.size(); ++k) {
    const auto& e = el.bouc_wen[k];
    const double z = y[zi(k)];
    const double ddot = rel(vv, e.dofs());
    add_force(dvv, e.dofs(), e.force(rel(uu, e.dofs()), z));
    yd[zi(k)] = e.zdot(ddot, z);
    yd[ei(k)] = e.dissipation_rate(ddot, z);
  }
}

void FirstOrderSystem::jacobian_values(const double* y) noexcept {
  jval = Eigen::Map<const Eigen::VectorXd>(jconst.valuePtr(), jconst.nonZeros());
  const double* vv = y + n;
  for (std::size_t k = 0; k < el.bilinear.size(); ++k) {
    const auto& e = el.bilinear[k];
    const DofPair& d = e.dofs();
    const int* p = &pos_bl[4 * k];
    if (!rate_form) {
      const double kt = initial_tangent ? e.params().k0 : e.trial(rel(y, d)).tangent;
      jval(p[0]) -= mi(d.i) * kt;
      if (d.j >= 0) {
        jval(p[1]) += mi(d.i) * kt;
        jval(p[2]) += mi(d.j) * kt;
        jval(p[3]) -= mi(d.j) * kt;
      }
    } else {
      const auto& pr = e.params();
      const double fe = y[fi(k)];
      const double ddot = rel(vv, d);
      const bool yielding = std::abs(fe) >= (1.0 - pr.alpha) * pr.fy && fe * ddot > 0.0;
      const double g = yielding ? 0.0 : (1.0 - pr.alpha) * pr.k0;
      jval(p[0]) += g;
      if (d.j >= 0) jval(p[1]) -= g;
    }
  }
  for (std::size_t k = 0; k < el.bouc_wen.size(); ++k) {
    const auto& e = el.bouc_wen[k];
    const DofPair& d = e.dofs();
    const int* p = &pos_bw[6 * k];
    const double z = y[zi(k)];
    const double ddot = rel(vv, d);
    const double kh = (1.0 - e.params().alpha) * e.params().k0;
    const double gzv = e.dzdot_dddot(ddot, z), gzz = e.dzdot_dz(ddot, z);
    const double zd = e.zdot(ddot, z);
    const double gev = kh * z * (1.0 - gzv), gez = kh * ((ddot - zd) - z * gzz);
    jval(p[0]) += gzv;
    jval(p[2]) += gzz;
    jval(p[3]) += gev;
    jval(p[5]) += gez;
    if (d.j >= 0) {
      jval(p[1]) -= gzv;
      jval(p[4]) -= gev;
    }
  }
}

void FirstOrderSystem::fill(SUNMatrix J) const noexcept {
  if (SUNMatGetID(J) == SUNMATRIX_SPARSE) {
    // SUNMatZero_Sparse clears the index arrays too, so they are rewritten
    // every time (a copy into existing storage, no allocation).
    sunindextype* ip = SUNSparseMatrix_IndexPointers(J);
    sunindextype* iv = SUNSparseMatrix_IndexValues(J);
    double* dv = SUNSparseMatrix_Data(J);
    for (Eigen::Index c = 0; c <= N; ++c) ip[c] = jptr[static_cast<std::size_t>(c)];
    const Eigen::Index nnz = jval.size();
    for (Eigen::Index k = 0; k < nnz; ++k) {
      iv[k] = jidx[static_cast<std::size_t>(k)];
      dv[k] = jval(k);
    }
  } else {
    SUNMatZero(J);
    for (Eigen::Index c = 0; c < N; ++c) {
      double* col = SUNDenseMatrix_Column(J, c);
      for (sunindextype k = jptr[static_cast<std::size_t>(c)];
           k < jptr[static_cast<std::size_t>(c + 1)]; ++k)
        col[jidx[static_cast<std::size_t>(k)]] = jval(k);
    }
  }
}

int FirstOrderSystem::rhs_cb(double t, N_Vector y, N_Vector yd, void* user) noexcept {
  static_cast<const FirstOrderSystem*>(user)->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yd));
  return 0;
}

int FirstOrderSystem::jac_cb(double, N_Vector y, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
                  N_Vector) noexcept {
  FirstOrderSystem& c = *static_cast<FirstOrderSystem*>(user);
  c.jacobian_values(N_VGetArrayPointer(y));
  c.fill(J);
  return 0;
}

void FirstOrderSystem::set_atol(N_Vector atol, double au, double av, double az, double ae) const {
  double* a = N_VGetArrayPointer(atol);
  for (Eigen::Index i = 0; i < N; ++i) {
    a[i] = i < n ? au : i < 2 * n ? av : i < 2 * n + nbw ? az : i < 2 * n + 2 * nbw ? ae : av;
  }
  // Rate-form bilinear force states (N): scale of their atol by k0 * atol_u.
  for (std::size_t k = 0; k < static_cast<std::size_t>(nbl_rate); ++k)
    a[fi(k)] = au * el.bilinear[k].params().k0;
}

double FirstOrderSystem::omega_max_estimate() const {
  Eigen::VectorXd x(n), w(n);
  for (Eigen::Index i = 0; i < n; ++i) x(i) = 1.0 + 0.37 * static_cast<double>(i % 7);
  x.normalize();
  double lambda = 0.0;
  for (int it = 0; it < 400; ++it) {
    w.noalias() = minv_k * x;
    auto spring = [&](const DofPair& d, double k) {
      const double f = k * (d.j >= 0 ? x(d.i) - x(d.j) : x(d.i));
      w(d.i) += mi(d.i) * f;
      if (d.j >= 0) w(d.j) -= mi(d.j) * f;
    };
    for (const auto& e : el.bilinear) spring(e.dofs(), e.params().k0);
    for (const auto& e : el.bouc_wen) {
      const auto& p = e.params();
      spring(e.dofs(), p.alpha * p.k0 + (1.0 - p.alpha) * p.k0 * p.A);
    }
    lambda = w.norm();
    if (lambda == 0.0) return 0.0;
    x = w / lambda;
  }
  return std::sqrt(lambda);
}

}  // namespace marths::numsub
