// Cost of the actuator-space adaptation per control tick (the +adaptive
// modes): the block's update (six 3-parameter RLS steps, 24 biquads, the
// bounded, rate-limited coefficients) and the loop's whole adapt() step
// with it (six inverse kinematics of the LBCB for phi and the measured
// strokes). Both against a 244 us tick at 4096 Hz.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <string>

#include "common/lbcb_kinematics.hpp"
#include "services/controller/adaptive_stroke.hpp"

namespace {

using marths::controller::AdaptiveParams;
using marths::controller::AdaptiveStroke;
using marths::controller::Freeze;

void BM_AdaptiveStrokeUpdate(benchmark::State& state) {
  AdaptiveParams p;
  p.control_dt = 1.0 / 4096.0;
  AdaptiveStroke a(p);
  std::array<AdaptiveStroke::Vec3, 6> phi;
  marths::Vec6 e{}, d{};
  long k = 0;
  for (auto _ : state) {
    const double t = static_cast<double>(++k) / 4096.0;
    for (int i = 0; i < 6; ++i) {
      phi[i] = {1e-3 * std::sin(6.0 * t + i), 6e-3 * std::cos(6.0 * t + i), -3.6e-2 * std::sin(6.0 * t + i)};
      e[i] = 1e-5 * std::sin(6.0 * t + i + 0.3);
    }
    a.update(phi, e, Freeze::none, d);
    benchmark::DoNotOptimize(d);
  }
}
BENCHMARK(BM_AdaptiveStrokeUpdate);

// The inverse kinematics adapt() adds: the target, +-h v, +-h a, the measured pose.
void BM_AdaptiveKinematics(benchmark::State& state) {
  const auto g = marths::lbcb::load_pin_file(std::string(MARTHS_DATA_DIR) + "/lbcb/small_lbcb_pin_positions_in.txt");
  const marths::lbcb::LbcbKinematics k(g, marths::lbcb::string_pots_along_axes(g));
  const marths::Vec6 x = {0.02, -0.01, 0.008, 0.05, -0.04, 0.03};
  marths::Vec6 s{};
  for (auto _ : state) {
    for (int j = 0; j < 6; ++j) {
      marths::Vec6 q = x;
      q[static_cast<std::size_t>(j)] += 1e-5;
      k.inverse(q, s);
      benchmark::DoNotOptimize(s);
    }
  }
}
BENCHMARK(BM_AdaptiveKinematics);

}  // namespace
