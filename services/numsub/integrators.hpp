// Fixed-step integrators for large numerical substructures (paper Eq. 2 with
// hysteretic elements), RAII owners over SUNDIALS 6.4:
//   - ERK:  ARKODE ERKStep, 4th order explicit (cheap per step, conditionally stable)
//   - DIRK: ARKODE ARKStep, SDIRK 2 or ESDIRK 3, Newton with a fixed maximum of
//           iterations and a dense or KLU (sparse) linear solver
//   - Newmark: average acceleration (trapezoidal rule), not ARKODE: one sparse
//           LDL^T of M 4/dt^2 + C 2/dt + K factored once, one triangular solve
//           per step; nonlinear elements by exact Newton condensed onto the
//           elements' deformations (m unknowns, see integrators.cpp)
//   - CvodeReference: CVODE BDF at tight rtol/atol, offline reference responses.
// First-order form y = [u; u'; z (Bouc-Wen); E_h (Bouc-Wen dissipation)]:
//   u'' = M^-1 (-M iota a_g(t) - B r_E - C u' - K u - R_nl(u, u', z)).
// Inputs per step: a_g linear over the step, r_E held (ZOH), one Vec6 per
// interface of the Structure.
#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <span>

#include <Eigen/Dense>

#include "services/numsub/nonlinear_elements.hpp"
#include "services/numsub/numsub_model.hpp"
#include "services/numsub/structure_models.hpp"

namespace marths::numsub {

using Vec3 = std::array<double, 3>;

// newmark: unconditionally stable, 2nd order, no numerical damping; the
// linear_solver option does not apply (its own sparse LDL^T of the n x n
// effective stiffness), newton_iterations bounds the element Newton.
enum class Method { erk4, sdirk2, esdirk3, newmark };
// dense: SUNDenseMatrix + SUNLinSol_Dense on the 2n(+) first-order system.
// klu:   SUNSparseMatrix (CSC) + SUNLinSol_KLU on the same system.
// schur: linear structures only (no nonlinear elements, symmetric M, C, K):
//        the Newton system of the first-order form is condensed exactly to the
//        n x n SPD matrix M + g C + g^2 K (g = ARKODE's gamma), factored by a
//        sparse LDL^T once per gamma; half the size and symmetric, so about
//        an order of magnitude cheaper per solve than KLU on the 2n system.
enum class LinearSolverKind { dense, klu, schur };
enum class StepStatus { ok, not_converged };

struct IntegratorOptions {
  Method method = Method::sdirk2;
  LinearSolverKind linear_solver = LinearSolverKind::klu;
  // Bounded cost: at most this many Newton iterations per stage. A stage that
  // has not converged by then fails the step (StepStatus::not_converged), it is
  // never accepted silently.
  int newton_iterations = 3;
  double newton_conv_coef = 0.1;  // ARKStepSetNonlinConvCoef
  // Tangent of the bilinear elements in the Newton matrix. consistent: exact
  // tangent, one refactorisation per yield/unload event (at most one per
  // step). initial (k0): modified Newton, the matrix never changes (factored
  // once) but convergence is linear, so it needs a looser rtol to stay within
  // the iteration budget.
  enum class BilinearTangent { initial, consistent };
  BilinearTangent bilinear_tangent = BilinearTangent::consistent;
  // ARKStepSetLSetupFrequency. The per-step ARKStepReset makes ARKODE rebuild
  // the Newton matrix every step anyway; the factorisation is skipped when the
  // matrix is unchanged (linear models: factored once).
  int jacobian_every = 1;
  // Weights of the Newton convergence test (WRMS norm); with a fixed step they
  // set when Newton stops, not the step's truncation error. Tighter values
  // than these hit the round-off floor of frames with stiff axial/rotary
  // modes (measured: rtol 1e-8 fails even while elastic).
  double rtol = 1e-4;
  double atol_u = 1e-7;   // m (and rad)
  double atol_v = 1e-6;   // m/s
  double atol_z = 1e-9;   // m, Bouc-Wen z
  double atol_e = 1e-6;   // J, dissipated energy
};

struct IntegratorStats {
  long steps = 0;
  long rhs_evals = 0;
  long newton_iters = 0;      // newmark: Newton iterations on the elements' deformations
  long linear_solves = 0;     // sparse solves with the n- or 2n-sized matrix
  long newton_conv_fails = 0;
  long jac_evals = 0;
  long lin_setups = 0;       // ARKODE's Newton-matrix rebuilds (every step, see step())
  long factorisations = 0;   // actual LU/KLU factorisations (skipped if A is unchanged)
  long not_converged = 0;  // steps reported as StepStatus::not_converged
};

class StructuralIntegrator {
 public:
  // Validates the structure and elements. Throws std::invalid_argument for a
  // non-positive dt, an ERK dt outside the stability region of the (power-
  // iteration estimated) fastest mode, KLU or nonlinear elements with a
  // non-lumped M, a dense solver beyond 4000 states, or bad options (naming
  // the field). Throws std::runtime_error if SUNDIALS fails (function, flag).
  StructuralIntegrator(const Structure& structure, NonlinearElements elements, double dt,
                       IntegratorOptions options = {});
  ~StructuralIntegrator();
  StructuralIntegrator(const StructuralIntegrator&) = delete;
  StructuralIntegrator& operator=(const StructuralIntegrator&) = delete;

  // One step t -> t + dt. r_e: one Vec6 per interface (size must match; an
  // empty span is allowed only for a model without interfaces). Allocation-
  // free. On not_converged the state is left at the start of the step and the
  // time does not advance: the caller decides (the node stops the test).
  // Throws std::invalid_argument on non-finite input or a size mismatch.
  StepStatus step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e);

  void set_state(const Eigen::VectorXd& u, const Eigen::VectorXd& v);
  double time() const;
  Eigen::Index dofs() const;
  Eigen::Map<const Eigen::VectorXd> displacement() const;
  Eigen::Map<const Eigen::VectorXd> velocity() const;
  // u'' at the current state with the given inputs into a preallocated vector
  // of size dofs() (no allocation).
  void acceleration(const Vec3& ag, std::span<const Vec6> r_e, Eigen::Ref<Eigen::VectorXd> out);
  // Cartesian x = T u_b and v of interface k (acceleration via acceleration()).
  void boundary(std::size_t interface, Vec6& x, Vec6& v) const;
  void boundary(std::size_t interface, const Vec3& ag, std::span<const Vec6> r_e, Vec6& x,
                Vec6& v, Vec6& a);

  const NonlinearElements& elements() const;
  double bouc_wen_z(std::size_t k) const;
  // Energy dissipated by all hysteretic elements and their recoverable
  // strain energy, at the current (committed) state, J.
  double hysteretic_dissipated() const;
  double hysteretic_stored() const;
  // Total force of the nonlinear elements on each DOF at the current state.
  void nonlinear_forces(Eigen::Ref<Eigen::VectorXd> out) const;

  IntegratorStats stats() const;
  // SUNDIALS' message for the last failure (empty if none); for the non-RT
  // side, after a not_converged step.
  const char* last_error() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct CvodeOptions {
  double rtol = 1e-10;
  double atol_u = 1e-13;
  double atol_v = 1e-12;
  double atol_z = 1e-13;
  long max_steps_per_interval = 200000;
  LinearSolverKind linear_solver = LinearSolverKind::dense;
};

// Offline reference: CVODE BDF with Newton and an exact Jacobian. Re-initialised
// at every output step, since r_E jumps and a_g kinks there. Bilinear elements
// are integrated in rate form (their plastic-branch force is a state with
// f' = (1-alpha) k0 d' while elastic or unloading, 0 while yielding), i.e. a
// formulation independent of the return mapping used by StructuralIntegrator.
class CvodeReference {
 public:
  CvodeReference(const Structure& structure, NonlinearElements elements, double dt_out,
                 CvodeOptions options = {});
  ~CvodeReference();
  CvodeReference(const CvodeReference&) = delete;
  CvodeReference& operator=(const CvodeReference&) = delete;
  void step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e);
  double time() const;
  Eigen::Map<const Eigen::VectorXd> displacement() const;
  Eigen::Map<const Eigen::VectorXd> velocity() const;
  // Cartesian x, v, a of interface k at the current state (a from the
  // equations of motion with the given inputs), as StructuralIntegrator's.
  void boundary(std::size_t interface, const Vec3& ag, std::span<const Vec6> r_e, Vec6& x,
                Vec6& v, Vec6& a);
  long internal_steps() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace marths::numsub
