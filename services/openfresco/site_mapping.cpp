#include "services/openfresco/site_mapping.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace marths::openfresco {

SiteMapping::SiteMapping(int n_dofs, std::vector<double> T, double length_factor, double force_factor)
    : n_(n_dofs), T_(std::move(T)) {
  if (n_ < 1 || T_.size() != static_cast<std::size_t>(6 * n_)) {
    throw std::invalid_argument(fmt::format("SiteMapping: {} entries of T for {} client DOFs (6 x n expected)", T_.size(), n_));
  }
  if (!(length_factor > 0.0 && std::isfinite(length_factor)) || !(force_factor > 0.0 && std::isfinite(force_factor))) {
    throw std::invalid_argument(fmt::format("SiteMapping: units {:g} m and {:g} N must be positive", length_factor, force_factor));
  }
  for (int i = 0; i < 6; ++i) {
    length_[i] = i < 3 ? length_factor : 1.0;
    force_[i] = i < 3 ? force_factor : force_factor * length_factor;
  }
}

Vec6 SiteMapping::to_cartesian(std::span<const double> d) const {
  if (d.size() != static_cast<std::size_t>(n_)) {
    throw std::invalid_argument(fmt::format("SiteMapping: {} client values, expected {}", d.size(), n_));
  }
  Vec6 x{};
  for (int i = 0; i < 6; ++i) {
    double s = 0.0;
    for (int j = 0; j < n_; ++j) s += T_[static_cast<std::size_t>(i * n_ + j)] * d[static_cast<std::size_t>(j)];
    x[i] = s * length_[i];
  }
  return x;
}

std::vector<double> SiteMapping::displacement_to_client(const Vec6& x) const {
  std::vector<double> d(static_cast<std::size_t>(n_), 0.0);
  for (int j = 0; j < n_; ++j)
    for (int i = 0; i < 6; ++i) d[static_cast<std::size_t>(j)] += T_[static_cast<std::size_t>(i * n_ + j)] * x[i] / length_[i];
  return d;
}

std::vector<double> SiteMapping::force_to_client(const Vec6& r) const {
  std::vector<double> q(static_cast<std::size_t>(n_), 0.0);
  for (int j = 0; j < n_; ++j)
    for (int i = 0; i < 6; ++i) q[static_cast<std::size_t>(j)] += T_[static_cast<std::size_t>(i * n_ + j)] * r[i] / force_[i];
  return q;
}

std::vector<double> SiteMapping::column_major(const std::vector<double>& m) const {
  const auto n = static_cast<std::size_t>(n_);
  if (m.size() != n * n) throw std::invalid_argument(fmt::format("SiteMapping: a matrix of {} entries, expected {}", m.size(), n * n));
  std::vector<double> c(n * n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) c[j * n + i] = m[i * n + j];
  return c;
}

}  // namespace marths::openfresco
