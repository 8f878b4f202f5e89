#include "services/numsub/schur_solver.hpp"

#include <arkode/arkode_arkstep.h>

#include <stdexcept>
#include <string>

#include "services/numsub/sundials_check.hpp"

namespace marths::numsub {

void SchurSolver::init(const Structure& s) {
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

int SchurSolver::setup(SUNLinearSolver S, SUNMatrix) {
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

int SchurSolver::solve(SUNLinearSolver S, SUNMatrix, N_Vector x, N_Vector b, double) {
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

SUNLinearSolver SchurSolver::make(SUNContext ctx) {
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

}  // namespace marths::numsub
