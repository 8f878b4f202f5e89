// A SUNLinearSolver wrapper that skips the factorisation of an unchanged
// Newton matrix (dense LU or KLU inside).
#pragma once

#include <cstddef>
#include <vector>

#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>

namespace marths::numsub {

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
  static int setup(SUNLinearSolver S, SUNMatrix A);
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

  SUNLinearSolver make(SUNContext ctx, std::size_t len);
};

}  // namespace marths::numsub
