// The first-order form of the structural equations, y = [u; u'; z; E_h]
// (plus the rate-form bilinear forces for the CVODE reference): its
// right-hand side and exact Jacobian, with the SUNDIALS callbacks that reach
// them through the user-data pointer.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include <Eigen/Dense>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_matrix.h>

#include "services/numsub/integrator_options.hpp"
#include "services/numsub/nonlinear_elements.hpp"
#include "services/numsub/structure_models.hpp"

namespace marths::numsub {

// The first-order system shared by the ARKODE integrators and the CVODE
// reference: RHS and an exact Jacobian on a sparsity pattern fixed at
// construction (so KLU refactors numerically only and nothing is allocated).
struct FirstOrderSystem {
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

  // rate: bilinear elements as ODE states (CVODE reference) instead of by
  // return mapping. Validates the structure, the elements and dt.
  FirstOrderSystem(const Structure& s, NonlinearElements elements, double dt, bool rate);

  double mi(Eigen::Index i) const { return minv(i); }

  void build_jacobian_pattern();

  void set_inputs(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e, double t0);

  static double rel(const double* u, const DofPair& d) {
    return d.j >= 0 ? u[d.i] - u[d.j] : u[d.i];
  }
  void add_force(double* dv, const DofPair& d, double f) const {
    dv[d.i] -= mi(d.i) * f;
    if (d.j >= 0) dv[d.j] += mi(d.j) * f;
  }

  void rhs(double time, const double* y, double* yd) const noexcept;

  void jacobian_values(const double* y) noexcept;

  void fill(SUNMatrix J) const noexcept;

  static int rhs_cb(double t, N_Vector y, N_Vector yd, void* user) noexcept;
  static int jac_cb(double, N_Vector y, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
                    N_Vector) noexcept;

  void set_atol(N_Vector atol, double au, double av, double az, double ae) const;

  // Fastest mode of the initial tangent, by power iteration on M^-1 K0 (the
  // matrix is similar to a symmetric one, so the Rayleigh-type estimate
  // converges to its largest eigenvalue from below).
  double omega_max_estimate() const;
};

}  // namespace marths::numsub
