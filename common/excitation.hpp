// The system-identification excitation (paper 3.3 iii): multi-input
// band-limited random motion of the six Cartesian DOF, independent per DOF,
// with a cosine fade-in and fade-out so that the command never steps. Pure
// math, no DDS: marths-excite publishes it, marths sysid checks it first.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "common/config.hpp"
#include "common/vec6.hpp"

namespace marths::sysid {


struct ExcitationParams {
  double rate_hz = 1024.0;       // sample rate (the simulation rate)
  double duration_s = 60.0;      // record length, fades included
  double band_low_hz = 0.1;      // pass band of the random motion
  double band_high_hz = 25.0;
  Vec6 rms{};                    // per DOF, SI (m, rad), outside the fades
  double fade_s = 1.0;           // cosine taper at each end
  std::uint64_t seed = 1;        // DOF d uses seed·6 + d: the six are independent
  // Throws ConfigError naming the sysid.* field and its value.
  void validate() const;
};

ExcitationParams excitation_params(const TestDefinition& t);

// Samples 0..n-1 at rate_hz (n = round(duration·rate) + 1): x, and its
// velocity and acceleration (spectral derivatives of the periodic,
// faded record, so v and a are the exact derivatives of the band-limited x).
struct Excitation {
  std::vector<Vec6> x, v, a;
  double dt = 0.0;
  Vec6 peak{};        // max |x| per DOF
};

// Throws ConfigError on bad parameters.
Excitation make_excitation(const ExcitationParams& p);

// Checks the whole record against the controller's limits before anything
// moves: |x| within `fraction` of controller.pose_limit and the actuator
// strokes (nominal inverse kinematics for plant.model lbcb) within `fraction`
// of controller.stroke_limit. Throws ConfigError naming the DOF or actuator,
// the peak and the limit.
void check_limits(const Excitation& e, const TestDefinition& t, double fraction = 0.8);

}  // namespace marths::sysid
