// The RTHS benchmark's own sample controller (Silva et al. 2020, the
// distributed Controller_2018_6_11_15_20_29.mat and controller_model.slx;
// data/rths_benchmark/README.distributed.md): the baseline every participant
// of the benchmark was measured against. controller.compensation:
// benchmark_sample.
//
//   x_cmd = PI(G_T x_t - x_m)
//   G_T(s) = (50.8316 s + 8570.397) / (s + 8570.397)   phase lead on the target
//   PI(s)  = Kp + Ki / s,  Kp 2, Ki 95                  on the difference
//
// both discretised by Tustin (s = 2/T (z - 1)/(z + 1)) at the control rate,
// per Cartesian DOF the test drives (the benchmark's is one axis; a DOF not
// driven keeps x_cmd = x_t: a PI there would only integrate and amplify its
// sensor's noise), with x_t the
// target of this tick (interpolated) and x_m the scan of this tick, as the
// distributed model wires them. It replaces the command: no feedforward
// besides it, no design, no model.
//
// Ports: in x_t, x_m; out x_cmd. State per DOF: the lead's previous input
// and output, the PI's previous error and integral. update() is noexcept
// and allocates nothing. Pure math, no DDS.
#pragma once

#include <array>
#include <string>

#include "services/controller/controller_model.hpp"

namespace marths::controller {

struct BenchmarkSampleParams {
  double lead_b1 = 50.8316, lead_b0 = 8570.397, lead_a0 = 8570.397;  // G_T = (b1 s + b0) / (s + a0)
  double kp = 2.0, ki = 95.0;
};

// First-order discrete section y[k] = b0 u[k] + b1 u[k-1] - a1 y[k-1]
// (z-domain numerator b0 + b1 z^-1, denominator 1 + a1 z^-1).
struct Section1 {
  double b0 = 0.0, b1 = 0.0, a1 = 0.0;
};

// Tustin of (n1 s + n0) / (d1 s + d0) at step dt. Throws std::invalid_argument
// for a non-positive dt or a singular denominator.
Section1 tustin(double n1, double n0, double d1, double d0, double dt);

class BenchmarkSample {
 public:
  BenchmarkSample() = default;  // inactive
  // Throws std::invalid_argument naming the offending value.
  // driven: the Cartesian DOFs it acts on (the others pass x_t through).
  BenchmarkSample(const BenchmarkSampleParams& p, double control_dt, const std::array<bool, 6>& driven);

  bool active() const noexcept { return active_; }
  const std::array<bool, 6>& driven() const noexcept { return driven_; }
  const Section1& lead() const noexcept { return lead_; }
  const Section1& pi() const noexcept { return pi_; }

  void update(const Vec6& x_t, const Vec6& x_m, Vec6& x_cmd) noexcept {
    for (std::size_t i = 0; i < 6; ++i) {
      if (!driven_[i]) {
        x_cmd[i] = x_t[i];
        continue;
      }
      const double r = lead_.b0 * x_t[i] + lead_.b1 * u_[i] - lead_.a1 * r_[i];
      u_[i] = x_t[i];
      r_[i] = r;
      const double e = r - x_m[i];
      const double c = pi_.b0 * e + pi_.b1 * e_[i] - pi_.a1 * c_[i];
      e_[i] = e;
      c_[i] = c;
      x_cmd[i] = c;
    }
  }

  void reset() noexcept { u_ = r_ = e_ = c_ = Vec6{}; }

 private:
  bool active_ = false;
  std::array<bool, 6> driven_{};
  Section1 lead_, pi_;
  Vec6 u_{}, r_{}, e_{}, c_{};  // previous lead input and output, PI input and output
};

// From controller.compensation: active for benchmark_sample, on `driven`.
BenchmarkSample make_benchmark_sample(const std::string& mode, double control_dt,
                                      const std::array<bool, 6>& driven = {true, true, true, true, true, true});

}  // namespace marths::controller
