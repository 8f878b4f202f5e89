// The plant emulator as a pure model: six servo-hydraulic actuators, one per
// Cartesian DOF for now (the six-actuator LBCB replaces this in a later issue),
// each moving its share of the specimen. No DDS inside.
//
// Each actuator follows the published RTHS benchmark model (SI):
//   servo-valve    q'' + beta1 q' + beta2 q = a1b0 * kp * (gain * stroke_cmd - stroke)
//   actuator       f' = q - a3 f - a2 x'        (a2 x': control-structure interaction)
//   specimen       m x'' + c x' + k x = f
// with unity displacement feedback on the actuator's LVDT (stroke = x) through
// the inner-loop proportional gain kp. The linear system is discretised exactly
// (zero-order hold on the command) at the plant step.
#pragma once

#include <array>
#include <complex>
#include <cstdint>
#include <random>

#include <Eigen/Dense>
#include "common/vec6.hpp"

namespace marths::plant {


struct ActuatorParams {
  double a1b0 = 2.1283e13;
  double a2 = 4.2297e6;
  double a3 = 3.3;
  double beta1 = 425.0;
  double beta2 = 9.9976e4;
  double kp = 1.4;          // inner-loop proportional gain (see README: tuned)
  // The command's gain into the loop, so that x = gain T(s) x_cmd: the RTHS
  // benchmark's transfer-system gain (1.0261) with kp 1 and unit feedback.
  double gain = 1.0;
};

struct SpecimenParams {     // per DOF, at the actuator
  double mass = 29.13;      // kg, moving mass (piston, platform share, specimen)
  double damping = 50.0;    // N s/m
  double stiffness = 19902.6;  // N/m
};

// A channel: +-range full scale, Gaussian noise (std), quantised to `bits`.
struct SensorParams {
  double range = 0.0508;
  double noise_std = 0.0;
  int bits = 16;
};

struct PlantParams {
  std::array<ActuatorParams, 6> actuator{};
  std::array<SpecimenParams, 6> specimen{};
  std::array<SensorParams, 6> stroke{};   // LVDTs, m
  std::array<SensorParams, 6> force{};    // load cells, N
  std::array<SensorParams, 6> ext{};      // external string pots, m
  std::uint64_t seed = 1;
  // Throws std::invalid_argument naming the field and value (non-positive
  // mass, range, bits outside 2..24, non-finite, unstable closed loop).
  void validate() const;
};

// What the DAQ reads in one scan (noisy, quantised).
struct DaqReading {
  Vec6 stroke{};
  Vec6 force{};
  Vec6 ext{};
};

// Quantise v to `bits` over [-range, +range] (mid-tread), saturating at the
// ends of the range.
double quantize(double v, double range, int bits) noexcept;

class AxisPlant {
 public:
  // dt: the plant step (the control period). Precomputes the exact ZOH
  // discretisation. Throws std::invalid_argument on bad parameters.
  AxisPlant(const PlantParams& params, double dt);

  // Real-time safe: advance one step with the commands held. Allocates nothing.
  void step(const Vec6& stroke_cmd) noexcept;
  // Real-time safe: one DAQ scan of the current state.
  void measure(DaqReading& out) noexcept;

  // True (noise-free) state of actuator i: displacement, velocity, force.
  double displacement(int i) const noexcept;
  double velocity(int i) const noexcept;
  double force(int i) const noexcept;
  double dt() const noexcept { return dt_; }

  // Continuous-time closed-loop transfer stroke_cmd -> x of actuator i at
  // frequency f (Hz), from the model's equations: for tests and tuning.
  std::complex<double> frequency_response(int i, double f_hz) const;

 private:
  PlantParams params_;
  double dt_;
  // Per actuator: x_{k+1} = Ad x_k + Bd u_k, state [q, q', f, x, x'].
  std::array<Eigen::Matrix<double, 5, 5>, 6> ad_{};
  std::array<Eigen::Matrix<double, 5, 1>, 6> bd_{};
  std::array<Eigen::Matrix<double, 5, 1>, 6> state_{};
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace marths::plant
