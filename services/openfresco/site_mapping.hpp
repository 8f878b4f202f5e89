// The client's DOFs and units against the interface's Cartesian DOFs in SI:
// pure math, no sockets, no DDS (tests/unit/test_openfresco_protocol.cpp).
//
//   Target:    x = L T d,   v = L T d',   a = L T d''   (L: the client's
//              length unit in m on x y z, 1 on the rotations)
//   responses: d_meas = T^T (x_meas / L),  q = T^T (r_meas / F)  (F: the
//              client's force unit in N on x y z, force*length on moments)
// T is numerical.transformation (6 x n, row-major), or the selection that
// numerical.dofs names. Matrices go to the client as it expects them:
// column-major n x n, in its units as the definition gives them.
#pragma once

#include <span>
#include <vector>

#include "common/config.hpp"
#include "common/vec6.hpp"

namespace marths::openfresco {

class SiteMapping {
 public:
  // Throws std::invalid_argument naming the offending value (a T of the
  // wrong size, a non-positive unit).
  SiteMapping(int n_dofs, std::vector<double> T, double length_factor, double force_factor);
  static SiteMapping from(const TestDefinition::Numerical& n) {
    return SiteMapping(n.n_dofs, n.T, n.length_factor, n.force_factor);
  }

  int n_dofs() const noexcept { return n_; }
  // Client vector (n entries, client units) to Cartesian SI.
  Vec6 to_cartesian(std::span<const double> d) const;
  // Cartesian SI displacement, force to client vectors (n entries).
  std::vector<double> displacement_to_client(const Vec6& x) const;
  std::vector<double> force_to_client(const Vec6& r) const;
  // Row-major n x n to the wire's column-major order.
  std::vector<double> column_major(const std::vector<double>& row_major) const;

 private:
  int n_;
  std::vector<double> T_;
  Vec6 length_{}, force_{};
};

}  // namespace marths::openfresco
