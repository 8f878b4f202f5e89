// Newmark average acceleration for the structure and its nonlinear elements,
// outside ARKODE (IntegratorOptions::method = newmark).
#pragma once

#include <span>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/LU>

#include "services/numsub/cholmod_ldlt.hpp"
#include "services/numsub/first_order_system.hpp"
#include "services/numsub/integrator_options.hpp"
#include "services/numsub/nonlinear_elements.hpp"
#include "services/numsub/structure_models.hpp"

namespace marths::numsub {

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

  void init(const Structure& s, const NonlinearElements& el, double dt_, const IntegratorOptions& o);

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
  bool element(const NonlinearElements& el, Eigen::Index e, double d, double& f, double& t);

  // One step on y = [u; v; z; E_h]; y is only written on success.
  bool step(FirstOrderSystem& c, NonlinearElements& el, const Vec3& ag0, const Vec3& ag1,
            std::span<const Vec6> r_e, double* y) noexcept;
};

}  // namespace marths::numsub
