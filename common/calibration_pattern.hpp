// The quasi-static calibration pattern (paper 3.3 ii) as a path of Targets.
// Pure math, no DDS: marths-excite publishes the path, `marths calibrate`
// finds each pose's hold in the record by the same schedule.
//
// The path starts at rest, ramps (cosine in the pose) to each pose in turn,
// holds it, and ramps back to rest at the end; the scan window of a pose is
// the last calibration.scans control ticks of its hold, ending a margin
// before the hold does (the controller follows its Targets a step or two
// late).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "common/config.hpp"
#include "common/excitation.hpp"
#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"

namespace marths::calibrate {

using lbcb::Vec6;

// Half ranges of the calibration pattern: ±60 % of Table 1 in translation
// (x ±30 mm, y, z ±15 mm) and ±7° in rotation.
std::array<double, 6> default_pattern_range() noexcept;

// `n` poses uniform in the box ±half_range (seeded), keeping only those whose
// strokes (IK of `kin`) stay within `stroke_fraction` of the capacity; the
// rest pose is not included. Throws std::runtime_error if n poses cannot be
// found in 1000·n draws.
std::vector<Vec6> random_pattern(int n, const std::array<double, 6>& half_range, std::uint64_t seed,
                                 const lbcb::LbcbKinematics& kin, const lbcb::Capacity& capacity,
                                 double stroke_fraction = 0.85);

// The poses of a test's calibration pass: `validation` (calibration.seed + 1),
// or for `fit` the validation poses (their errors before the fit) and then
// the fitting poses (calibration.seed), all drawn through the nominal
// geometry of plant.lbcb.pins. `validation_count` says how many come first.
struct PassPoses {
  std::vector<Vec6> poses;
  int validation_count = 0;
};
PassPoses pass_poses(const TestDefinition& t, const std::string& pass);

// One pose's place on the path, in simulation steps and in seconds on the
// test's clock (step / rates.simulation).
struct PoseWindow {
  Vec6 target{};
  std::uint64_t ramp_start = 0, hold_start = 0, hold_end = 0;  // steps
  double scan_start_s = 0.0, scan_end_s = 0.0;                  // the scan window
};

struct QuasiStaticPath {
  sysid::Excitation path;           // x, v, a per step from step 0 (at rest)
  std::vector<PoseWindow> windows;  // one per pose, in order
};

// Throws ConfigError on a schedule that does not fit (a hold shorter than its
// scan window).
QuasiStaticPath quasi_static_path(const std::vector<Vec6>& poses, const TestDefinition& t);

}  // namespace marths::calibrate
