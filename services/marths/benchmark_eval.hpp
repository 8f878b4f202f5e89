// The RTHS benchmark's evaluation of a run (evaluation.benchmark_j: true):
// its criteria J1..J9 (common/metrics.hpp) from what the run recorded and
// two offline integrations with numsub's reference integrator (CVODE BDF,
// services/numsub/cvode_reference.hpp):
//   the reference: the whole structure, unpartitioned: numsub's model with
//     the physical specimen's mass, damping and stiffness (plant.specimen,
//     along the interface's T) added back, under the same ground forcing;
//   the hybrid result's other floors: numsub's model driven again by the
//     recorded restoring force (Restoring(k) held over step k, as numsub
//     takes it), whose interface displacement must agree with the recorded
//     targets (reconstruction_error, the check that it is the same run).
// Floor 1 of the hybrid result is the recorded target itself. The benchmark
// structure: 3 DOFs (floors 1..3, relative to the ground), one interface of
// one DOF at floor 1, plant.model axis. Offline, not real-time.
#pragma once

#include <array>
#include <span>
#include <string>

#include "common/config.hpp"
#include "common/metrics.hpp"

namespace marths::launcher {

struct BenchmarkEvaluation {
  metrics::BenchmarkJ j{};
  std::size_t steps = 0;              // the completed steps they cover
  double reconstruction_error = 0.0;  // max |x_target - T u_rebuilt| / max |x_target|
  double reference_peak_m = 0.0;      // peak |floor 1| of the reference
  std::string reference;              // one line: what the reference is
};

// x_target, x_meas, r_meas: one Cartesian 6-vector per completed step (the
// run's site). Throws std::runtime_error naming what does not fit.
BenchmarkEvaluation evaluate_benchmark(const TestDefinition& t, std::span<const std::array<double, 6>> x_target,
                                       std::span<const std::array<double, 6>> x_meas,
                                       std::span<const std::array<double, 6>> r_meas);

}  // namespace marths::launcher
