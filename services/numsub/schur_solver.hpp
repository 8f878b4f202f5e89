// The Newton system of a linear structure's first-order form condensed to
// the n x n symmetric M + g C + g^2 K, as a matrix-embedded SUNLinearSolver.
#pragma once

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>

#include "services/numsub/structure_models.hpp"

namespace marths::numsub {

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

  void init(const Structure& s);

  static SchurSolver& of(SUNLinearSolver S) { return *static_cast<SchurSolver*>(S->content); }
  static SUNLinearSolver_Type gettype(SUNLinearSolver) { return SUNLINEARSOLVER_MATRIX_EMBEDDED; }
  static SUNLinearSolver_ID getid(SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; }
  static int initialize(SUNLinearSolver S) {
    of(S).gamma = -1.0;
    return SUNLS_SUCCESS;
  }
  static int setup(SUNLinearSolver S, SUNMatrix);
  static int solve(SUNLinearSolver S, SUNMatrix, N_Vector x, N_Vector b, double);
  static sunindextype lastflag(SUNLinearSolver S) { return of(S).last; }
  static int free_shell(SUNLinearSolver S) {
    SUNLinSolFreeEmpty(S);
    return SUNLS_SUCCESS;
  }
  SUNLinearSolver make(SUNContext ctx);
};

}  // namespace marths::numsub
