#include "services/numsub/cached_solver.hpp"

#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <algorithm>

#include "services/numsub/sundials_check.hpp"

namespace marths::numsub {

int CachedSolver::setup(SUNLinearSolver S, SUNMatrix A) {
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

SUNLinearSolver CachedSolver::make(SUNContext ctx, std::size_t len) {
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

}  // namespace marths::numsub
