#include "services/numsub/cholmod_ldlt.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace marths::numsub {

void CholmodLdlt::factor(const SparseMat& a, const char* what) {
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

bool CholmodLdlt::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) noexcept {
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

}  // namespace marths::numsub
