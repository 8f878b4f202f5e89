#include "services/numsub/integrators.hpp"

#include <arkode/arkode_arkstep.h>
#include <arkode/arkode_erkstep.h>
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>
#include <cholmod.h>

#include <Eigen/LU>
#include <Eigen/SparseCholesky>

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace marths::numsub {

namespace {

std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

enum class Lib { arkode, cvode, other };

// The one place every SUNDIALS flag goes through: negative flags are errors
// (positive ones are warnings/informational), reported with the function name,
// the flag and SUNDIALS' own name for it.
void check(int flag, const char* function, Lib lib = Lib::arkode) {
  if (flag >= 0) return;
  std::string msg = std::string(function) + " failed: flag " + std::to_string(flag);
  char* name = nullptr;
  if (lib == Lib::arkode) name = ARKStepGetReturnFlagName(flag);
  if (lib == Lib::cvode) name = CVodeGetReturnFlagName(flag);
  if (name != nullptr) {
    msg += std::string(" (") + name + ")";
    std::free(name);  // malloc'd by SUNDIALS
  }
  throw std::runtime_error(msg);
}

template <class P>
P* not_null(P* p, const char* function) {
  if (p == nullptr) throw std::runtime_error(std::string(function) + " failed: returned NULL");
  return p;
}

void require_finite_inputs(const char* who, const Vec3& ag0, const Vec3& ag1,
                           std::span<const Vec6> r_e, std::size_t n_interfaces) {
  if (r_e.size() != n_interfaces) {
    throw std::invalid_argument(std::string(who) + ": r_e has " + std::to_string(r_e.size()) +
                                " interfaces, model has " + std::to_string(n_interfaces));
  }
  for (std::size_t i = 0; i < 3; ++i) {
    if (!std::isfinite(ag0[i]) || !std::isfinite(ag1[i])) {
      throw std::invalid_argument(std::string(who) + ": ground acceleration[" +
                                  std::to_string(i) + "] is not finite");
    }
  }
  for (std::size_t k = 0; k < r_e.size(); ++k) {
    for (std::size_t i = 0; i < 6; ++i) {
      if (!std::isfinite(r_e[k][i])) {
        throw std::invalid_argument(std::string(who) + ": r_e[" + std::to_string(k) + "][" +
                                    std::to_string(i) + "] = " + num(r_e[k][i]));
      }
    }
  }
}

// The first-order system shared by the ARKODE integrators and the CVODE
// reference: RHS and an exact Jacobian on a sparsity pattern fixed at
// construction (so KLU refactors numerically only and nothing is allocated).
struct Core {
  Eigen::Index n = 0, nbw = 0, nbl_rate = 0, N = 0;
  bool rate_form = false;  // bilinear as ODE (CVODE) vs return mapping (ARKODE)
  bool lumped = true;
  bool initial_tangent = false;  // bilinear Newton tangent k0 (see IntegratorOptions)
  Eigen::VectorXd minv;  // lumped M^-1
  SparseMat minv_k, minv_c, minv_b;
  Eigen::MatrixXd iota;
  std::vector<Interface> interfaces;
  NonlinearElements el;

  Eigen::VectorXd forcing0, dforcing, rvec;
  double t_step = 0.0, inv_dt = 0.0;

  SparseMat jconst;  // constant part of df/dy, carrying the full pattern
  Eigen::VectorXd jval;
  std::vector<int> pos_bl, pos_bw;  // CSC value positions of the varying entries
  std::vector<sunindextype> jptr, jidx;

  Eigen::Index zi(std::size_t k) const { return 2 * n + static_cast<Eigen::Index>(k); }
  Eigen::Index ei(std::size_t k) const { return 2 * n + nbw + static_cast<Eigen::Index>(k); }
  Eigen::Index fi(std::size_t k) const {
    return 2 * n + 2 * nbw + static_cast<Eigen::Index>(k);
  }

  Core(const Structure& s, NonlinearElements elements, double dt, bool rate)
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

  double mi(Eigen::Index i) const { return minv(i); }

  void build_jacobian_pattern() {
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

  void set_inputs(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e, double t0) {
    for (std::size_t k = 0; k < r_e.size(); ++k)
      for (std::size_t c = 0; c < 6; ++c) rvec(static_cast<Eigen::Index>(6 * k + c)) = r_e[k][c];
    const Eigen::Map<const Eigen::Vector3d> a0(ag0.data()), a1(ag1.data());
    // M^-1 (-M iota a_g) = -iota a_g for any M: the ground term needs no solve.
    forcing0.noalias() = -iota * a0;
    if (rvec.size() > 0) forcing0.noalias() -= minv_b * rvec;
    dforcing.noalias() = iota * (a0 - a1);
    t_step = t0;
  }

  static double rel(const double* u, const DofPair& d) {
    return d.j >= 0 ? u[d.i] - u[d.j] : u[d.i];
  }
  void add_force(double* dv, const DofPair& d, double f) const {
    dv[d.i] -= mi(d.i) * f;
    if (d.j >= 0) dv[d.j] += mi(d.j) * f;
  }

  void rhs(double time, const double* y, double* yd) const noexcept {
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

  void jacobian_values(const double* y) noexcept {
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

  void fill(SUNMatrix J) const noexcept {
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

  static int rhs_cb(double t, N_Vector y, N_Vector yd, void* user) noexcept {
    static_cast<const Core*>(user)->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yd));
    return 0;
  }
  static int jac_cb(double, N_Vector y, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
                    N_Vector) noexcept {
    Core& c = *static_cast<Core*>(user);
    c.jacobian_values(N_VGetArrayPointer(y));
    c.fill(J);
    return 0;
  }

  void set_atol(N_Vector atol, double au, double av, double az, double ae) const {
    double* a = N_VGetArrayPointer(atol);
    for (Eigen::Index i = 0; i < N; ++i) {
      a[i] = i < n ? au : i < 2 * n ? av : i < 2 * n + nbw ? az : i < 2 * n + 2 * nbw ? ae : av;
    }
    // Rate-form bilinear force states (N): scale of their atol by k0 * atol_u.
    for (std::size_t k = 0; k < static_cast<std::size_t>(nbl_rate); ++k)
      a[fi(k)] = au * el.bilinear[k].params().k0;
  }

  // Fastest mode of the initial tangent, by power iteration on M^-1 K0 (the
  // matrix is similar to a symmetric one, so the Rayleigh-type estimate
  // converges to its largest eigenvalue from below).
  double omega_max_estimate() const {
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
};


// ARKStepReset (needed every step, see step()) marks the next step as a first
// step, so ARKODE rebuilds the Newton matrix A = I - gamma J every step. With a
// fixed h and equal DIRK diagonals A only changes when J does (never for a
// linear model, at yield/unload events for a bilinear one), so this wrapper
// compares A with the last factored matrix (O(nnz)) and skips the
// factorisation when it is unchanged. Dense LU works in place, so the factored
// copy is restored into A instead.
struct CachedSolver {
  SUNLinearSolver inner = nullptr;
  bool dense = false;
  bool valid = false;
  std::vector<double> raw, factored;
  long factorisations = 0, reuses = 0;

  static CachedSolver& of(SUNLinearSolver S) { return *static_cast<CachedSolver*>(S->content); }
  static SUNLinearSolver_Type gettype(SUNLinearSolver S) {
    return SUNLinSolGetType(of(S).inner);
  }
  static SUNLinearSolver_ID getid(SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; }
  static int initialize(SUNLinearSolver S) {
    of(S).valid = false;
    return SUNLinSolInitialize(of(S).inner);
  }
  static int setup(SUNLinearSolver S, SUNMatrix A) {
    CachedSolver& c = of(S);
    const bool sparse = SUNMatGetID(A) == SUNMATRIX_SPARSE;
    double* data = sparse ? SUNSparseMatrix_Data(A) : SUNDenseMatrix_Data(A);
    const auto len = static_cast<std::size_t>(sparse ? SUNSparseMatrix_NNZ(A)
                                                     : SUNDenseMatrix_LData(A));
    if (c.valid && len == c.raw.size() && std::equal(data, data + len, c.raw.begin())) {
      if (!sparse) std::copy(c.factored.begin(), c.factored.end(), data);
      ++c.reuses;
      return SUNLS_SUCCESS;
    }
    if (len != c.raw.size()) return SUNLS_MEM_FAIL;  // sized at construction; never resized here
    std::copy(data, data + len, c.raw.begin());
    const int flag = SUNLinSolSetup(c.inner, A);
    c.valid = flag == SUNLS_SUCCESS;
    if (c.valid && !sparse) std::copy(data, data + len, c.factored.begin());
    ++c.factorisations;
    return flag;
  }
  static int solve(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector b, double tol) {
    return SUNLinSolSolve(of(S).inner, A, x, b, tol);
  }
  static sunindextype lastflag(SUNLinearSolver S) { return SUNLinSolLastFlag(of(S).inner); }
  static int space(SUNLinearSolver S, long* lrw, long* liw) {
    return SUNLinSolSpace(of(S).inner, lrw, liw);
  }
  static int free_shell(SUNLinearSolver S) {
    SUNLinSolFreeEmpty(S);  // the inner solver and this content are owned by Impl
    return SUNLS_SUCCESS;
  }

  SUNLinearSolver make(SUNContext ctx, std::size_t len) {
    raw.assign(len, 0.0);
    if (dense) factored.assign(len, 0.0);
    SUNLinearSolver S = not_null(SUNLinSolNewEmpty(ctx), "SUNLinSolNewEmpty");
    S->content = this;
    S->ops->gettype = &gettype;
    S->ops->getid = &getid;
    S->ops->initialize = &initialize;
    S->ops->setup = &setup;
    S->ops->solve = &solve;
    S->ops->lastflag = &lastflag;
    S->ops->space = &space;
    S->ops->free = &free_shell;
    return S;
  }
};

// Exact condensation of A = I - g J, J = [0 I; -M^-1 K, -M^-1 C]:
//   A [x1; x2] = [b1; b2]  <=>  (M + g C + g^2 K) x2 = M b2 - g K b1,
//                               x1 = b1 + g x2.
// A matrix-embedded SUNLinearSolver: ARKODE hands no matrix; gamma is read
// from the integrator. S's pattern is the union of M, C, K, fixed at
// construction, so a new gamma only rewrites values and refactors.
struct SchurSolver {
  Eigen::Index n = 0;
  SparseMat m, c, k, smat;
  Eigen::VectorXd mv, cv, kv;  // M, C, K values on S's pattern
  Eigen::SimplicialLDLT<SparseMat, Eigen::Lower> ldlt;
  Eigen::VectorXd rhs, kb, x2, dinv;  // dinv: D^-1 of the factorisation
  void* mem = nullptr;
  double gamma = -1.0;
  long factorisations = 0;
  int last = 0;

  void init(const Structure& s) {
    n = s.dofs();
    auto sym = [](const SparseMat& a, const char* name) {
      if ((SparseMat(a.transpose()) - a).norm() > 1e-12 * (a.norm() + 1.0)) {
        throw std::invalid_argument(std::string("IntegratorOptions: linear_solver = schur needs a "
                                                "symmetric ") + name);
      }
    };
    sym(s.C, "C");
    sym(s.K, "K");
    m = s.M;
    c = s.C;
    k = s.K;
    SparseMat pat = SparseMat(m.cwiseAbs()) + SparseMat(c.cwiseAbs()) + SparseMat(k.cwiseAbs());
    pat.makeCompressed();
    smat = pat;
    const Eigen::Index nnz = smat.nonZeros();
    mv = Eigen::VectorXd::Zero(nnz);
    cv = Eigen::VectorXd::Zero(nnz);
    kv = Eigen::VectorXd::Zero(nnz);
    auto scatter = [&](const SparseMat& a, Eigen::VectorXd& out) {
      for (int col = 0; col < a.outerSize(); ++col) {
        int p = smat.outerIndexPtr()[col];
        for (SparseMat::InnerIterator it(a, col); it; ++it) {
          while (smat.innerIndexPtr()[p] != it.row()) ++p;
          out(p) += it.value();
        }
      }
    };
    scatter(m, mv);
    scatter(c, cv);
    scatter(k, kv);
    ldlt.analyzePattern(smat);
    rhs = Eigen::VectorXd::Zero(n);
    kb = Eigen::VectorXd::Zero(n);
    dinv = Eigen::VectorXd::Zero(n);
    x2 = Eigen::VectorXd::Zero(n);
  }

  static SchurSolver& of(SUNLinearSolver S) { return *static_cast<SchurSolver*>(S->content); }
  static SUNLinearSolver_Type gettype(SUNLinearSolver) { return SUNLINEARSOLVER_MATRIX_EMBEDDED; }
  static SUNLinearSolver_ID getid(SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; }
  static int initialize(SUNLinearSolver S) {
    of(S).gamma = -1.0;
    return SUNLS_SUCCESS;
  }
  static int setup(SUNLinearSolver S, SUNMatrix) {
    SchurSolver& c = of(S);
    double g = 0.0;
    if (ARKStepGetCurrentGamma(c.mem, &g) != ARK_SUCCESS) return SUNLS_PACKAGE_FAIL_UNREC;
    if (g == c.gamma) return SUNLS_SUCCESS;  // fixed h, equal diagonals: factored once
    Eigen::Map<Eigen::VectorXd>(c.smat.valuePtr(), c.smat.nonZeros()) = c.mv + g * c.cv + g * g * c.kv;
    c.ldlt.factorize(c.smat);
    ++c.factorisations;
    if (c.ldlt.info() != Eigen::Success) {
      c.gamma = -1.0;
      c.last = 1;
      return SUNLS_PACKAGE_FAIL_REC;
    }
    // vectorD() returns a copy (an allocation): once per factorisation here,
    // not on every solve.
    c.dinv = c.ldlt.vectorD().cwiseInverse();
    c.gamma = g;
    return SUNLS_SUCCESS;
  }
  static int solve(SUNLinearSolver S, SUNMatrix, N_Vector x, N_Vector b, double) {
    SchurSolver& c = of(S);
    // ARKODE does not call setup for a matrix-embedded solver on every path
    // (no matrix to rebuild), so the solve checks gamma itself.
    if (const int flag = setup(S, nullptr); flag != SUNLS_SUCCESS) return flag;
    const double g = c.gamma;
    const double* bd = N_VGetArrayPointer(b);
    double* xd = N_VGetArrayPointer(x);
    const Eigen::Map<const Eigen::VectorXd> b1(bd, c.n), b2(bd + c.n, c.n);
    Eigen::Map<Eigen::VectorXd> x1(xd, c.n), xx2(xd + c.n, c.n);
    // Into preallocated vectors: g * (K b1) as one expression would allocate
    // its temporary on every solve (test_numsub_alloc).
    c.rhs.noalias() = c.m * b2;
    c.kb.noalias() = c.k * b1;
    c.rhs -= g * c.kb;
    // ldlt.solve() would permute in place at the end, which allocates a mask;
    // the same steps with the permutations into distinct vectors do not.
    c.x2.noalias() = c.ldlt.permutationP() * c.rhs;
    c.ldlt.matrixL().solveInPlace(c.x2);
    c.x2.array() *= c.dinv.array();
    c.ldlt.matrixU().solveInPlace(c.x2);
    xx2.noalias() = c.ldlt.permutationPinv() * c.x2;
    x1 = b1 + g * xx2;
    return SUNLS_SUCCESS;
  }
  static sunindextype lastflag(SUNLinearSolver S) { return of(S).last; }
  static int free_shell(SUNLinearSolver S) {
    SUNLinSolFreeEmpty(S);
    return SUNLS_SUCCESS;
  }
  SUNLinearSolver make(SUNContext ctx) {
    SUNLinearSolver S = not_null(SUNLinSolNewEmpty(ctx), "SUNLinSolNewEmpty");
    S->content = this;
    S->ops->gettype = &gettype;
    S->ops->getid = &getid;
    S->ops->initialize = &initialize;
    S->ops->setup = &setup;
    S->ops->solve = &solve;
    S->ops->lastflag = &lastflag;
    S->ops->free = &free_shell;
    return S;
  }
};

// Sparse LDL^T of a symmetric positive definite matrix with CHOLMOD
// (simplicial; CHOLMOD chooses AMD or, when AMD fills too much, METIS). One
// owner for the common block, the factor and the dense work vectors.
class CholmodLdlt {
 public:
  CholmodLdlt() { cholmod_start(&c_); }
  ~CholmodLdlt() {
    for (cholmod_dense** d : {&b_, &x_, &y_, &e_})
      if (*d != nullptr) cholmod_free_dense(d, &c_);
    if (l_ != nullptr) cholmod_free_factor(&l_, &c_);
    cholmod_finish(&c_);
  }
  CholmodLdlt(const CholmodLdlt&) = delete;
  CholmodLdlt& operator=(const CholmodLdlt&) = delete;

  // Throws std::invalid_argument if a is not positive definite, runtime_error
  // if CHOLMOD fails otherwise.
  void factor(const SparseMat& a, const char* what) {
    SparseMat lower = a.triangularView<Eigen::Lower>();
    lower.makeCompressed();
    cholmod_sparse cs{};
    cs.nrow = cs.ncol = static_cast<std::size_t>(a.rows());
    cs.nzmax = static_cast<std::size_t>(lower.nonZeros());
    cs.p = lower.outerIndexPtr();
    cs.i = lower.innerIndexPtr();
    cs.x = lower.valuePtr();
    cs.stype = -1;
    cs.itype = CHOLMOD_INT;
    cs.xtype = CHOLMOD_REAL;
    cs.dtype = CHOLMOD_DOUBLE;
    cs.sorted = 1;
    cs.packed = 1;
    c_.supernodal = CHOLMOD_SIMPLICIAL;
    c_.final_ll = 0;  // LDL^T
    c_.print = 0;
    l_ = cholmod_analyze(&cs, &c_);
    if (l_ == nullptr) {
      throw std::runtime_error(std::string(what) + ": cholmod_analyze failed, status " +
                               std::to_string(c_.status));
    }
    if (cholmod_factorize(&cs, l_, &c_) == 0 || c_.status != CHOLMOD_OK || l_->minor < l_->n) {
      throw std::invalid_argument(std::string(what) + " is not positive definite (CHOLMOD status " +
                                  std::to_string(c_.status) + ", pivot " +
                                  std::to_string(l_->minor) + ")");
    }
    b_ = cholmod_zeros(l_->n, 1, CHOLMOD_REAL, &c_);
    if (b_ == nullptr) throw std::runtime_error(std::string(what) + ": cholmod_zeros failed");
    Eigen::VectorXd zero = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(l_->n)), out(zero.size());
    if (!solve(zero, out)) throw std::runtime_error(std::string(what) + ": cholmod_solve2 failed");
  }
  // x = A^-1 b; false if CHOLMOD fails. Allocation-free after the first call
  // (in factor()): cholmod_solve2 (SuiteSparse 5) leaves its workspace Y as
  // 1 x n after a solve and wants it 4 x n on the next, reallocating it, so
  // its shape is restored here when its storage is large enough.
  bool solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) noexcept {
    std::copy(b.data(), b.data() + b.size(), static_cast<double*>(b_->x));
    if (y_ != nullptr && y_->nzmax >= 4 * y_->ncol) {
      y_->nrow = 4;
      y_->d = 4;
    }
    if (cholmod_solve2(CHOLMOD_A, l_, b_, nullptr, &x_, nullptr, &y_, &e_, &c_) == 0) return false;
    const auto* xd = static_cast<const double*>(x_->x);
    std::copy(xd, xd + x.size(), x.data());
    return true;
  }

 private:
  cholmod_common c_{};
  cholmod_factor* l_ = nullptr;
  cholmod_dense *b_ = nullptr, *x_ = nullptr, *y_ = nullptr, *e_ = nullptr;
};

// Newmark average acceleration (beta 1/4, gamma 1/2: the trapezoidal rule on
// [u; u']), outside ARKODE: with M a0 taken from equilibrium at t_n with this
// step's inputs, the step is
//   Keff du + U (f(d1) + f(d0)) = F0 + F1 + (4/dt) M v0 - 2 K u0,
//   Keff = 4/dt^2 M + 2/dt C + K,  v1 = 2/dt du - v0,
// U: incidence of the m nonlinear elements (d = U^T u), f their forces. Keff
// is constant, factored once (sparse LDL^T, CHOLMOD); a linear model costs one
// triangular solve and one SpMV per step. With elements, du = x0 - W f1
// (x0 = Keff^-1 (rhs - U f0), W = Keff^-1 U precomputed), so the nonlinear
// equations condense exactly onto the m deformations,
//   h(d1) = d1 - d0 - U^T x0 + S f(d1) = 0,  S = U^T W  (m x m),
// solved by full Newton (J = I + S diag(df/dd)) without any further sparse
// solve. Bouc-Wen z and E_h are integrated with the same trapezoidal rule
// (a scalar Newton per element at each d1); bilinear by return mapping.
struct NewmarkSolver {
  Eigen::Index n = 0, m = 0, nbl = 0;
  double dt = 0.0, cv = 0.0, cm = 0.0;
  bool lumped = true;
  SparseMat k2, mass_cm, b2;  // 2 K, (4/dt) M (not lumped), 2 B
  Eigen::VectorXd mdiag;
  Eigen::MatrixXd miota;  // M iota, n x 3
  CholmodLdlt ldlt;
  Eigen::VectorXd rhs, x0, du, rvec;
  std::vector<DofPair> pairs;  // bilinear first, then Bouc-Wen
  Eigen::MatrixXd W, S, J;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  // Per element (index e): deformation and rate at t_n, forces, Bouc-Wen z at
  // t_n, its rate and its trial value at t_n+1.
  Eigen::VectorXd d0, ddot0, f0, c0, d1, f1, kt, h, delta, zstart, zd0, z1;
  int max_iter = 3;
  double rtol = 1e-4, atol = 1e-7;
  long newton = 0, solves = 0;
  // Scalar Newton for Bouc-Wen's trapezoidal z update: a bound on its
  // iterations (quadratic convergence, the first guess is within one step's
  // change of z).
  static constexpr int kZIterations = 30;

  void init(const Structure& s, const NonlinearElements& el, double dt_, const IntegratorOptions& o) {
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

  // Row e of U^T W: the deformation of element e for unit forces.
  Eigen::RowVectorXd rel_row(Eigen::Index e) const {
    const DofPair& p = pairs[static_cast<std::size_t>(e)];
    Eigen::RowVectorXd r = W.row(p.i);
    if (p.j >= 0) r -= W.row(p.j);
    return r;
  }

  double rel(const double* u, Eigen::Index e) const {
    const DofPair& p = pairs[static_cast<std::size_t>(e)];
    return p.j >= 0 ? u[p.i] - u[p.j] : u[p.i];
  }

  // x = Keff^-1 b, allocation-free after init.
  bool solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) noexcept {
    ++solves;
    return ldlt.solve(b, x);
  }

  // Force and tangent of element e at deformation d (Bouc-Wen: with its z
  // integrated over the step to d). false if Bouc-Wen's z did not converge.
  bool element(const NonlinearElements& el, Eigen::Index e, double d, double& f, double& t) {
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

  // One step on y = [u; v; z; E_h]; y is only written on success.
  bool step(Core& c, NonlinearElements& el, const Vec3& ag0, const Vec3& ag1,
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
};

// ARKODE prints failures to stderr by default; the RT path must not log, and a
// failed step is reported through StepStatus. Keep the last message in a fixed
// buffer for the non-RT side to read.
struct ErrorSink {
  char last[256] = {0};
  int code = 0;
  static void handler(int error_code, const char*, const char* function, char* msg,
                      void* data) {
    auto& e = *static_cast<ErrorSink*>(data);
    e.code = error_code;
    std::snprintf(e.last, sizeof e.last, "%s: %s", function, msg);
  }
};

}  // namespace

// ---------------------------------------------------------------------------

struct StructuralIntegrator::Impl {
  Core core;
  IntegratorOptions opt;
  double dt;
  bool erk, nm;
  long count = 0, not_converged = 0;
  double t = 0.0;

  SUNContext ctx = nullptr;
  N_Vector y = nullptr, ysave = nullptr, ytmp = nullptr, atol = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS_inner = nullptr, LS = nullptr;
  CachedSolver cache;
  SchurSolver schur;
  NewmarkSolver newmark;
  ErrorSink errors;
  void* mem = nullptr;

  Impl(const Structure& s, NonlinearElements el, double dt_, IntegratorOptions o)
      : core(s, std::move(el), dt_, false), opt(o), dt(dt_), erk(o.method == Method::erk4),
        nm(o.method == Method::newmark) {}

  ~Impl() {
    if (mem != nullptr) {
      if (erk) {
        ERKStepFree(&mem);
      } else {
        ARKStepFree(&mem);
      }
    }
    if (LS != nullptr) SUNLinSolFree(LS);
    if (LS_inner != nullptr) SUNLinSolFree(LS_inner);
    if (A != nullptr) SUNMatDestroy(A);
    if (atol != nullptr) N_VDestroy(atol);
    if (ytmp != nullptr) N_VDestroy(ytmp);
    if (ysave != nullptr) N_VDestroy(ysave);
    if (y != nullptr) N_VDestroy(y);
    if (ctx != nullptr) SUNContext_Free(&ctx);
  }
};

StructuralIntegrator::StructuralIntegrator(const Structure& structure, NonlinearElements elements,
                                           double dt, IntegratorOptions o)
    : impl_(std::make_unique<Impl>(structure, std::move(elements), dt, o)) {
  Impl& s = *impl_;
  Core& c = s.core;
  c.initial_tangent = o.bilinear_tangent == IntegratorOptions::BilinearTangent::initial;
  if (o.newton_iterations < 1) {
    throw std::invalid_argument("IntegratorOptions: newton_iterations = " +
                                std::to_string(o.newton_iterations) + ", must be >= 1");
  }
  if (!(o.newton_conv_coef > 0.0)) {
    throw std::invalid_argument("IntegratorOptions: newton_conv_coef = " +
                                num(o.newton_conv_coef) + ", must be positive");
  }
  if (o.jacobian_every < 1) {
    throw std::invalid_argument("IntegratorOptions: jacobian_every = " +
                                std::to_string(o.jacobian_every) + ", must be >= 1");
  }
  for (double tol : {o.rtol, o.atol_u, o.atol_v, o.atol_z, o.atol_e}) {
    if (!(tol > 0.0)) {
      throw std::invalid_argument("IntegratorOptions: tolerance = " + num(tol) +
                                  ", must be positive");
    }
  }
  if (s.nm) {
    // Unconditionally stable, its own solver: nothing to check here (init()
    // checks symmetry and definiteness).
  } else if (!s.erk) {
    if (o.linear_solver == LinearSolverKind::schur && !c.el.empty()) {
      throw std::invalid_argument(
          "IntegratorOptions: linear_solver = schur is for linear structures; this model has "
          "nonlinear elements (use klu)");
    }
    if (o.linear_solver == LinearSolverKind::klu && !c.lumped) {
      throw std::invalid_argument(
          "IntegratorOptions: linear_solver = klu needs a lumped M (M^-1 K would be dense)");
    }
    if (o.linear_solver == LinearSolverKind::dense && c.N > 4000) {
      throw std::invalid_argument("IntegratorOptions: linear_solver = dense with " +
                                  std::to_string(c.N) + " states, limit 4000; use klu");
    }
  } else {
    // An explicit method past its stability limit grows without bound and the
    // growth would be sent to an actuator: refuse the step size up front. RK4
    // reaches 2.78 on the real and 2.83 on the imaginary axis; 2% margin on the
    // power-iteration estimate.
    const double wmax = c.omega_max_estimate() * 1.02;
    if (dt * wmax > 2.78) {
      throw std::invalid_argument("StructuralIntegrator: dt = " + num(dt) +
                                  " s is outside the RK4 stability region (fastest mode ~" +
                                  num(wmax / (2.0 * 3.141592653589793)) +
                                  " Hz, dt must be < " + num(2.78 / wmax) +
                                  " s); use an implicit method");
    }
  }

  check(SUNContext_Create(nullptr, &s.ctx), "SUNContext_Create", Lib::other);
  const auto N = static_cast<sunindextype>(c.N);
  s.y = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  s.ysave = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  s.ytmp = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  N_VConst(0.0, s.y);
  N_VConst(0.0, s.ysave);
  N_VConst(0.0, s.ytmp);
  if (s.erk) {
    s.mem = not_null(ERKStepCreate(&Core::rhs_cb, 0.0, s.y, s.ctx), "ERKStepCreate");
    check(ERKStepSetTableNum(s.mem, ARKODE_ZONNEVELD_5_3_4), "ERKStepSetTableNum");
    check(ERKStepSetFixedStep(s.mem, dt), "ERKStepSetFixedStep");
    check(ERKStepSetUserData(s.mem, &c), "ERKStepSetUserData");
    check(ERKStepSetErrHandlerFn(s.mem, &ErrorSink::handler, &s.errors), "ERKStepSetErrHandlerFn");
    return;
  }
  if (s.nm) {
    s.newmark.init(structure, c.el, dt, o);
    return;
  }
  s.atol = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  c.set_atol(s.atol, o.atol_u, o.atol_v, o.atol_z, o.atol_e);
  if (o.linear_solver == LinearSolverKind::schur) {
    s.schur.init(structure);
    s.LS = s.schur.make(s.ctx);
  } else if (o.linear_solver == LinearSolverKind::klu) {
    s.A = not_null(SUNSparseMatrix(N, N, static_cast<sunindextype>(c.jval.size()), CSC_MAT, s.ctx),
                   "SUNSparseMatrix");
    s.LS_inner = not_null(SUNLinSol_KLU(s.y, s.A, s.ctx), "SUNLinSol_KLU");
    s.LS = s.cache.make(s.ctx, static_cast<std::size_t>(c.jval.size()));
  } else {
    s.A = not_null(SUNDenseMatrix(N, N, s.ctx), "SUNDenseMatrix");
    s.LS_inner = not_null(SUNLinSol_Dense(s.y, s.A, s.ctx), "SUNLinSol_Dense");
    s.cache.dense = true;
    s.LS = s.cache.make(s.ctx, static_cast<std::size_t>(N) * static_cast<std::size_t>(N));
  }
  s.cache.inner = s.LS_inner;
  s.mem = not_null(ARKStepCreate(nullptr, &Core::rhs_cb, 0.0, s.y, s.ctx), "ARKStepCreate");
  s.schur.mem = s.mem;
  check(ARKStepSetUserData(s.mem, &c), "ARKStepSetUserData");
  check(ARKStepSetErrHandlerFn(s.mem, &ErrorSink::handler, &s.errors), "ARKStepSetErrHandlerFn");
  const ARKODE_DIRKTableID table =
      o.method == Method::sdirk2 ? ARKODE_SDIRK_2_1_2 : ARKODE_KVAERNO_4_2_3;
  check(ARKStepSetTableNum(s.mem, table, ARKODE_ERK_NONE), "ARKStepSetTableNum");
  check(ARKStepSetFixedStep(s.mem, dt), "ARKStepSetFixedStep");
  check(ARKStepSVtolerances(s.mem, o.rtol, s.atol), "ARKStepSVtolerances");
  check(ARKStepSetLinearSolver(s.mem, s.LS, s.A), "ARKStepSetLinearSolver");
  if (s.A != nullptr) check(ARKStepSetJacFn(s.mem, &Core::jac_cb), "ARKStepSetJacFn");
  if (c.el.empty()) {
    // Linear structure: one Newton iteration is exact and the Jacobian (so the
    // factorisation) is constant, which keeps the cost per step flat.
    check(ARKStepSetLinear(s.mem, 0), "ARKStepSetLinear");
  } else {
    check(ARKStepSetMaxNonlinIters(s.mem, o.newton_iterations), "ARKStepSetMaxNonlinIters");
    check(ARKStepSetNonlinConvCoef(s.mem, o.newton_conv_coef), "ARKStepSetNonlinConvCoef");
    check(ARKStepSetLSetupFrequency(s.mem, o.jacobian_every), "ARKStepSetLSetupFrequency");
  }
}

StructuralIntegrator::~StructuralIntegrator() = default;

StepStatus StructuralIntegrator::step(const Vec3& ag0, const Vec3& ag1,
                                      std::span<const Vec6> r_e) {
  Impl& s = *impl_;
  Core& c = s.core;
  require_finite_inputs("StructuralIntegrator::step", ag0, ag1, r_e, c.interfaces.size());
  c.set_inputs(ag0, ag1, r_e, s.t);
  double tret = 0.0;
  if (s.nm) {
    if (!s.newmark.step(c, c.el, ag0, ag1, r_e, N_VGetArrayPointer(s.y))) {
      std::snprintf(s.errors.last, sizeof s.errors.last,
                    "newmark: the elements' Newton did not converge within %d iterations",
                    s.opt.newton_iterations);
      ++s.not_converged;
      return StepStatus::not_converged;
    }
  } else if (s.erk) {
    // ERKStep would reuse f(t_n+1, y_n+1), computed with the previous r_E, as
    // this step's first stage; the reset makes it see this step's inputs.
    check(ERKStepReset(s.mem, s.t, s.y), "ERKStepReset");
    check(ERKStepEvolve(s.mem, s.t + s.dt, s.y, &tret, ARK_ONE_STEP), "ERKStepEvolve");
  } else {
    N_VScale(1.0, s.y, s.ysave);
    // Same reason for ARKStep (explicit first stage of the ESDIRK).
    check(ARKStepReset(s.mem, s.t, s.y), "ARKStepReset");
    const int flag = ARKStepEvolve(s.mem, s.t + s.dt, s.y, &tret, ARK_ONE_STEP);
    if (flag == ARK_CONV_FAILURE || flag == ARK_TOO_MUCH_WORK || flag == ARK_LSOLVE_FAIL ||
        flag == ARK_LSETUP_FAIL) {
      // With a fixed step ARKODE cannot shrink h, so the failed Newton solve is
      // reported; the state is the one at the start of the step.
      N_VScale(1.0, s.ysave, s.y);
      ++s.not_converged;
      return StepStatus::not_converged;
    }
    check(flag, "ARKStepEvolve");
  }
  const double* y = N_VGetArrayPointer(s.y);
  for (auto& e : c.el.bilinear) e.commit(Core::rel(y, e.dofs()));
  ++s.count;
  s.t = static_cast<double>(s.count) * s.dt;  // no drift from a running sum
  return StepStatus::ok;
}

void StructuralIntegrator::set_state(const Eigen::VectorXd& u, const Eigen::VectorXd& v) {
  Impl& s = *impl_;
  const Eigen::Index n = s.core.n;
  if (u.size() != n || v.size() != n) {
    throw std::invalid_argument("StructuralIntegrator::set_state: u has " +
                                std::to_string(u.size()) + " and v " + std::to_string(v.size()) +
                                " entries, model has " + std::to_string(n));
  }
  if (!u.allFinite() || !v.allFinite()) {
    throw std::invalid_argument("StructuralIntegrator::set_state: non-finite initial state");
  }
  double* y = N_VGetArrayPointer(s.y);
  Eigen::Map<Eigen::VectorXd>(y, n) = u;
  Eigen::Map<Eigen::VectorXd>(y + n, n) = v;
}

double StructuralIntegrator::time() const { return impl_->t; }
Eigen::Index StructuralIntegrator::dofs() const { return impl_->core.n; }

Eigen::Map<const Eigen::VectorXd> StructuralIntegrator::displacement() const {
  return {N_VGetArrayPointer(impl_->y), impl_->core.n};
}
Eigen::Map<const Eigen::VectorXd> StructuralIntegrator::velocity() const {
  return {N_VGetArrayPointer(impl_->y) + impl_->core.n, impl_->core.n};
}

void StructuralIntegrator::acceleration(const Vec3& ag, std::span<const Vec6> r_e,
                                        Eigen::Ref<Eigen::VectorXd> out) {
  Impl& s = *impl_;
  Core& c = s.core;
  require_finite_inputs("StructuralIntegrator::acceleration", ag, ag, r_e, c.interfaces.size());
  if (out.size() != c.n) {
    throw std::invalid_argument("StructuralIntegrator::acceleration: out has " +
                                std::to_string(out.size()) + " entries, need " +
                                std::to_string(c.n));
  }
  c.set_inputs(ag, ag, r_e, s.t);
  c.rhs(s.t, N_VGetArrayPointer(s.y), N_VGetArrayPointer(s.ytmp));
  out = Eigen::Map<const Eigen::VectorXd>(N_VGetArrayPointer(s.ytmp) + c.n, c.n);
}

void StructuralIntegrator::boundary(std::size_t interface, Vec6& x, Vec6& v) const {
  const Impl& s = *impl_;
  if (interface >= s.core.interfaces.size()) {
    throw std::invalid_argument("StructuralIntegrator::boundary: interface = " +
                                std::to_string(interface) + ", model has " +
                                std::to_string(s.core.interfaces.size()));
  }
  const Interface& itf = s.core.interfaces[interface];
  const double* y = N_VGetArrayPointer(s.y);
  for (std::size_t c = 0; c < 6; ++c) {
    double xs = 0.0, vs = 0.0;
    for (std::size_t b = 0; b < itf.dofs.size(); ++b) {
      const double tcb = itf.T(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(b));
      xs += tcb * y[itf.dofs[b]];
      vs += tcb * y[s.core.n + itf.dofs[b]];
    }
    x[c] = xs;
    v[c] = vs;
  }
}

void StructuralIntegrator::boundary(std::size_t interface, const Vec3& ag,
                                    std::span<const Vec6> r_e, Vec6& x, Vec6& v, Vec6& a) {
  boundary(interface, x, v);
  Impl& s = *impl_;
  Core& c = s.core;
  require_finite_inputs("StructuralIntegrator::boundary", ag, ag, r_e, c.interfaces.size());
  c.set_inputs(ag, ag, r_e, s.t);
  c.rhs(s.t, N_VGetArrayPointer(s.y), N_VGetArrayPointer(s.ytmp));
  const double* acc = N_VGetArrayPointer(s.ytmp) + c.n;
  const Interface& itf = c.interfaces[interface];
  for (std::size_t k = 0; k < 6; ++k) {
    double as = 0.0;
    for (std::size_t b = 0; b < itf.dofs.size(); ++b)
      as += itf.T(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(b)) * acc[itf.dofs[b]];
    a[k] = as;
  }
}

const NonlinearElements& StructuralIntegrator::elements() const { return impl_->core.el; }

double StructuralIntegrator::bouc_wen_z(std::size_t k) const {
  if (k >= impl_->core.el.bouc_wen.size()) {
    throw std::invalid_argument("bouc_wen_z: k = " + std::to_string(k));
  }
  return N_VGetArrayPointer(impl_->y)[impl_->core.zi(k)];
}

double StructuralIntegrator::hysteretic_dissipated() const {
  const Core& c = impl_->core;
  double e = 0.0;
  for (const auto& b : c.el.bilinear) e += b.dissipated_energy();
  const double* y = N_VGetArrayPointer(impl_->y);
  for (std::size_t k = 0; k < c.el.bouc_wen.size(); ++k) e += y[c.ei(k)];
  return e;
}

double StructuralIntegrator::hysteretic_stored() const {
  const Core& c = impl_->core;
  double e = 0.0;
  for (const auto& b : c.el.bilinear) e += b.stored_energy();
  const double* y = N_VGetArrayPointer(impl_->y);
  for (std::size_t k = 0; k < c.el.bouc_wen.size(); ++k) {
    const auto& w = c.el.bouc_wen[k];
    e += w.stored_energy(Core::rel(y, w.dofs()), y[c.zi(k)]);
  }
  return e;
}

void StructuralIntegrator::nonlinear_forces(Eigen::Ref<Eigen::VectorXd> out) const {
  const Core& c = impl_->core;
  out.setZero();
  const double* y = N_VGetArrayPointer(impl_->y);
  auto add = [&](const DofPair& d, double f) {
    out(d.i) += f;
    if (d.j >= 0) out(d.j) -= f;
  };
  for (const auto& b : c.el.bilinear) add(b.dofs(), b.trial(Core::rel(y, b.dofs())).force);
  for (std::size_t k = 0; k < c.el.bouc_wen.size(); ++k) {
    const auto& w = c.el.bouc_wen[k];
    add(w.dofs(), w.force(Core::rel(y, w.dofs()), y[c.zi(k)]));
  }
}

IntegratorStats StructuralIntegrator::stats() const {
  const Impl& s = *impl_;
  IntegratorStats st;
  st.not_converged = s.not_converged;
  if (s.nm) {
    st.steps = s.count;
    st.newton_iters = s.newmark.newton;
    st.linear_solves = s.newmark.solves;
    st.factorisations = 1;
    return st;
  }
  if (s.erk) {
    check(ERKStepGetNumSteps(s.mem, &st.steps), "ERKStepGetNumSteps");
    check(ERKStepGetNumRhsEvals(s.mem, &st.rhs_evals), "ERKStepGetNumRhsEvals");
    return st;
  }
  long fe = 0;
  check(ARKStepGetNumSteps(s.mem, &st.steps), "ARKStepGetNumSteps");
  check(ARKStepGetNumRhsEvals(s.mem, &fe, &st.rhs_evals), "ARKStepGetNumRhsEvals");
  check(ARKStepGetNumNonlinSolvIters(s.mem, &st.newton_iters), "ARKStepGetNumNonlinSolvIters");
  check(ARKStepGetNumNonlinSolvConvFails(s.mem, &st.newton_conv_fails),
        "ARKStepGetNumNonlinSolvConvFails");
  check(ARKStepGetNumJacEvals(s.mem, &st.jac_evals), "ARKStepGetNumJacEvals");
  check(ARKStepGetNumLinSolvSetups(s.mem, &st.lin_setups), "ARKStepGetNumLinSolvSetups");
  st.linear_solves = st.newton_iters;  // direct solvers: one solve per Newton iteration
  st.factorisations = s.cache.factorisations + s.schur.factorisations;
  return st;
}

const char* StructuralIntegrator::last_error() const { return impl_->errors.last; }

// ---------------------------------------------------------------------------

struct CvodeReference::Impl {
  Core core;
  CvodeOptions opt;
  double dt;
  long count = 0, internal = 0;
  double t = 0.0;
  SUNContext ctx = nullptr;
  N_Vector y = nullptr, atol = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS = nullptr;
  void* mem = nullptr;
  std::vector<double> ydot;  // boundary(): the RHS at the current state

  Impl(const Structure& s, NonlinearElements el, double dt_, CvodeOptions o)
      : core(s, std::move(el), dt_, true), opt(o), dt(dt_),
        ydot(static_cast<std::size_t>(core.N), 0.0) {}
  ~Impl() {
    if (mem != nullptr) CVodeFree(&mem);
    if (LS != nullptr) SUNLinSolFree(LS);
    if (A != nullptr) SUNMatDestroy(A);
    if (atol != nullptr) N_VDestroy(atol);
    if (y != nullptr) N_VDestroy(y);
    if (ctx != nullptr) SUNContext_Free(&ctx);
  }
};

CvodeReference::CvodeReference(const Structure& structure, NonlinearElements elements,
                               double dt_out, CvodeOptions o)
    : impl_(std::make_unique<Impl>(structure, std::move(elements), dt_out, o)) {
  Impl& s = *impl_;
  Core& c = s.core;
  if (!(o.rtol > 0.0 && o.atol_u > 0.0 && o.atol_v > 0.0 && o.atol_z > 0.0)) {
    throw std::invalid_argument("CvodeOptions: tolerances must be positive (rtol = " +
                                num(o.rtol) + ")");
  }
  if (o.linear_solver == LinearSolverKind::klu && !c.lumped) {
    throw std::invalid_argument("CvodeOptions: linear_solver = klu needs a lumped M");
  }
  if (o.linear_solver == LinearSolverKind::schur) {
    throw std::invalid_argument("CvodeOptions: linear_solver = schur is ARKODE-only; use dense or klu");
  }
  check(SUNContext_Create(nullptr, &s.ctx), "SUNContext_Create", Lib::other);
  const auto N = static_cast<sunindextype>(c.N);
  s.y = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  N_VConst(0.0, s.y);
  s.atol = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  c.set_atol(s.atol, o.atol_u, o.atol_v, o.atol_z, o.atol_u * 1e3);
  if (o.linear_solver == LinearSolverKind::klu) {
    s.A = not_null(SUNSparseMatrix(N, N, static_cast<sunindextype>(c.jval.size()), CSC_MAT, s.ctx),
                   "SUNSparseMatrix");
    s.LS = not_null(SUNLinSol_KLU(s.y, s.A, s.ctx), "SUNLinSol_KLU");
  } else {
    s.A = not_null(SUNDenseMatrix(N, N, s.ctx), "SUNDenseMatrix");
    s.LS = not_null(SUNLinSol_Dense(s.y, s.A, s.ctx), "SUNLinSol_Dense");
  }
  s.mem = not_null(CVodeCreate(CV_BDF, s.ctx), "CVodeCreate");
  check(CVodeInit(s.mem, &Core::rhs_cb, 0.0, s.y), "CVodeInit", Lib::cvode);
  check(CVodeSetUserData(s.mem, &c), "CVodeSetUserData", Lib::cvode);
  check(CVodeSVtolerances(s.mem, o.rtol, s.atol), "CVodeSVtolerances", Lib::cvode);
  check(CVodeSetLinearSolver(s.mem, s.LS, s.A), "CVodeSetLinearSolver", Lib::cvode);
  check(CVodeSetJacFn(s.mem, &Core::jac_cb), "CVodeSetJacFn", Lib::cvode);
  check(CVodeSetMaxNumSteps(s.mem, o.max_steps_per_interval), "CVodeSetMaxNumSteps", Lib::cvode);
}

CvodeReference::~CvodeReference() = default;

void CvodeReference::step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) {
  Impl& s = *impl_;
  require_finite_inputs("CvodeReference::step", ag0, ag1, r_e, s.core.interfaces.size());
  s.core.set_inputs(ag0, ag1, r_e, s.t);
  const double t1 = static_cast<double>(s.count + 1) * s.dt;
  // Restart at every output time: the inputs are only piecewise smooth, and a
  // multistep history across the kink would cost accuracy.
  check(CVodeReInit(s.mem, s.t, s.y), "CVodeReInit", Lib::cvode);
  check(CVodeSetStopTime(s.mem, t1), "CVodeSetStopTime", Lib::cvode);
  double tret = 0.0;
  check(CVode(s.mem, t1, s.y, &tret, CV_NORMAL), "CVode", Lib::cvode);
  long nst = 0;
  check(CVodeGetNumSteps(s.mem, &nst), "CVodeGetNumSteps", Lib::cvode);
  s.internal += nst;
  ++s.count;
  s.t = t1;
}

double CvodeReference::time() const { return impl_->t; }
Eigen::Map<const Eigen::VectorXd> CvodeReference::displacement() const {
  return {N_VGetArrayPointer(impl_->y), impl_->core.n};
}
Eigen::Map<const Eigen::VectorXd> CvodeReference::velocity() const {
  return {N_VGetArrayPointer(impl_->y) + impl_->core.n, impl_->core.n};
}
long CvodeReference::internal_steps() const { return impl_->internal; }

void CvodeReference::boundary(std::size_t interface, const Vec3& ag, std::span<const Vec6> r_e,
                              Vec6& x, Vec6& v, Vec6& a) {
  Impl& s = *impl_;
  Core& c = s.core;
  if (interface >= c.interfaces.size()) {
    throw std::invalid_argument("CvodeReference::boundary: interface = " +
                                std::to_string(interface) + ", model has " +
                                std::to_string(c.interfaces.size()));
  }
  require_finite_inputs("CvodeReference::boundary", ag, ag, r_e, c.interfaces.size());
  c.set_inputs(ag, ag, r_e, s.t);
  const double* y = N_VGetArrayPointer(s.y);
  c.rhs(s.t, y, s.ydot.data());
  const Interface& itf = c.interfaces[interface];
  for (std::size_t k = 0; k < 6; ++k) {
    double xs = 0.0, vs = 0.0, as = 0.0;
    for (std::size_t b = 0; b < itf.dofs.size(); ++b) {
      const double tkb = itf.T(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(b));
      xs += tkb * y[itf.dofs[b]];
      vs += tkb * y[c.n + itf.dofs[b]];
      as += tkb * s.ydot[static_cast<std::size_t>(c.n + itf.dofs[b])];
    }
    x[k] = xs;
    v[k] = vs;
    a[k] = as;
  }
}

}  // namespace marths::numsub
