#include "services/numsub/input_checks.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace marths::numsub {

std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

void require_finite_inputs(const char* who, const Vec3& ag0, const Vec3& ag1,
                           std::span<const Vec6> r_e, std::size_t n_interfaces) {
  if (r_e.size() != n_interfaces) {
    throw std::invalid_argument(std::string(who) + ": r_e has " + std::to_string(r_e.size()) +
                                " interfaces, model has " + std::to_string(n_interfaces));
  }
  for (std::size_t i = 0; i < 3; ++i) {
    if (!std::isfinite(ag0[i]) || !std::isfinite(ag1[i])) {
      throw std::invalid_argument(std::string(who) + ": ground acceleration[" +
                                  std::to_string(i) + "] is not finite");
    }
  }
  for (std::size_t k = 0; k < r_e.size(); ++k) {
    for (std::size_t i = 0; i < 6; ++i) {
      if (!std::isfinite(r_e[k][i])) {
        throw std::invalid_argument(std::string(who) + ": r_e[" + std::to_string(k) + "][" +
                                    std::to_string(i) + "] = " + num(r_e[k][i]));
      }
    }
  }
}


}  // namespace marths::numsub
