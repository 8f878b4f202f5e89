// The integrators' common vocabulary: methods, linear solvers, options and
// statistics (see integrators.hpp for what each method is).
#pragma once

#include <array>

#include "services/numsub/numsub_model.hpp"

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

}  // namespace marths::numsub
