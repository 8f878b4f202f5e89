// The emulated reference instrument (a Krypton K600 optical CMM, a laser
// tracker): what it reads of the platform's true pose, within its stated
// accuracy (a uniform error, translation for x y z, rotation for rx ry rz).
// One reading for the plant's ReferencePose (plant.reference) and for
// marths-rig's instrument log. Real-time safe.
#pragma once

#include <random>

#include "common/vec6.hpp"

namespace marths::plant {

inline Vec6 instrument_reading(const Vec6& true_pose, double translation_accuracy, double rotation_accuracy,
                               std::mt19937_64& rng) noexcept {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Vec6 r{};
  for (int j = 0; j < 6; ++j) r[j] = true_pose[j] + (j < 3 ? translation_accuracy : rotation_accuracy) * u(rng);
  return r;
}

}  // namespace marths::plant
