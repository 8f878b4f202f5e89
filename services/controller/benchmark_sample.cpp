#include "services/controller/benchmark_sample.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace marths::controller {

Section1 tustin(double n1, double n0, double d1, double d0, double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt))
    throw std::invalid_argument(fmt::format("benchmark_sample: step {} s must be positive", dt));
  // s = c (1 - z^-1) / (1 + z^-1), c = 2 / dt: multiply through by (1 + z^-1).
  const double c = 2.0 / dt;
  const double den0 = d1 * c + d0, den1 = d0 - d1 * c;
  if (den0 == 0.0 || !std::isfinite(den0))
    throw std::invalid_argument(fmt::format("benchmark_sample: ({} s + {}) is singular under Tustin at {} s", d1, d0, dt));
  return Section1{(n1 * c + n0) / den0, (n0 - n1 * c) / den0, den1 / den0};
}

BenchmarkSample::BenchmarkSample(const BenchmarkSampleParams& p, double control_dt, const std::array<bool, 6>& driven)
    : active_(true), driven_(driven) {
  for (const auto& [name, v] : {std::pair{"lead_b1", p.lead_b1}, std::pair{"lead_b0", p.lead_b0},
                                std::pair{"lead_a0", p.lead_a0}, std::pair{"kp", p.kp}, std::pair{"ki", p.ki}}) {
    if (!std::isfinite(v) || v < 0.0)
      throw std::invalid_argument(fmt::format("benchmark_sample: {} {} must be finite and >= 0", name, v));
  }
  lead_ = tustin(p.lead_b1, p.lead_b0, 1.0, p.lead_a0, control_dt);
  // Kp + Ki / s = (Kp s + Ki) / s.
  pi_ = tustin(p.kp, p.ki, 1.0, 0.0, control_dt);
}

BenchmarkSample make_benchmark_sample(const std::string& mode, double control_dt, const std::array<bool, 6>& driven) {
  if (mode != "benchmark_sample") return BenchmarkSample();
  return BenchmarkSample(BenchmarkSampleParams{}, control_dt, driven);
}

}  // namespace marths::controller
