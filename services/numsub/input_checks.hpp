// Validation of the integrators' inputs, shared by the fixed-step integrator
// and the CVODE reference. Only the failure path formats text.
#pragma once

#include <cstddef>
#include <span>
#include <string>

#include "services/numsub/integrator_options.hpp"

namespace marths::numsub {

// x as printf's %g, for messages.
std::string num(double x);

// Throws std::invalid_argument naming `who` and the offending entry when r_e
// does not have one Vec6 per interface or an input is not finite.
void require_finite_inputs(const char* who, const Vec3& ag0, const Vec3& ag1,
                           std::span<const Vec6> r_e, std::size_t n_interfaces);

}  // namespace marths::numsub
