// Plant uncertainty for robustness studies: one draw of the RTHS
// benchmark's parametric uncertainty, per seed. One sigma, per actuator:
// beta1 +-3.3, beta2 +-3.3e3, a3 +-1.3 (the benchmark's servo-valve and
// actuator parameters, around the test definition's nominal values); the
// specimen's stiffness +-20 % (one factor, one specimen), or an absolute
// std (plant.uncertainty.stiffness_std: the benchmark's k_e + 50e3 N(0,1)
// N/m, data/rths_benchmark/README.distributed.md), as the same factor.
//
// Each standard normal is truncated at 3 sigma (drawn again beyond it), and
// a3 is kept at 0.1 or above (3.3 - 3 x 1.3 < 0 would be an actuator that
// gains oil; a3 is a leakage coefficient). The normals come from
// std::mt19937_64 (its sequence is fixed by the standard) through our own
// Box-Muller, not std::normal_distribution (whose algorithm is the
// library's): a seed gives the same plant with any compiler. Pure math.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "services/plant/plant_model.hpp"

namespace marths::plant {

struct UncertaintySigma {
  double beta1 = 3.3, beta2 = 3.3e3, a3 = 1.3;
  double stiffness = 0.2;  // relative
  // When > 0: the std in N/m of the specimen stiffness whose nominal is
  // stiffness_nominal (N/m), in place of the relative one.
  double stiffness_abs = 0.0, stiffness_nominal = 0.0;
  double truncate = 3.0;   // in sigmas
  double a3_min = 0.1;
};

struct UncertaintyDraw {
  std::uint64_t seed = 0;
  Vec6 beta1{}, beta2{}, a3{};   // the plant's values (nominal + draw)
  double stiffness_factor = 1.0; // specimen stiffness = nominal x this
};

// The draw for `seed` around `nominal` (per actuator).
UncertaintyDraw draw_uncertainty(std::uint64_t seed, const std::array<ActuatorParams, 6>& nominal,
                                 const UncertaintySigma& sigma = {});

// Sets beta1, beta2 and a3 of each actuator to the draw's.
void apply_uncertainty(const UncertaintyDraw& d, std::array<ActuatorParams, 6>& actuators) noexcept;

// One line: the seed and every drawn value.
std::string describe(const UncertaintyDraw& d);

}  // namespace marths::plant
