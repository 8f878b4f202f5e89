// Sparse LDL^T of a symmetric positive definite matrix with CHOLMOD.
#pragma once

#include <cholmod.h>

#include <Eigen/Dense>

#include "services/numsub/structure_models.hpp"

namespace marths::numsub {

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
  void factor(const SparseMat& a, const char* what);
  // x = A^-1 b; false if CHOLMOD fails. Allocation-free after the first call
  // (in factor()): cholmod_solve2 (SuiteSparse 5) leaves its workspace Y as
  // 1 x n after a solve and wants it 4 x n on the next, reallocating it, so
  // its shape is restored here when its storage is large enough.
  bool solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) noexcept;

 private:
  cholmod_common c_{};
  cholmod_factor* l_ = nullptr;
  cholmod_dense *b_ = nullptr, *x_ = nullptr, *y_ = nullptr, *e_ = nullptr;
};

}  // namespace marths::numsub
