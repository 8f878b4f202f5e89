// Cost of the per-tick LBCB kinematics (goal: a forward solve well under
// 5 µs, a small part of a 244 µs tick at 4096 Hz).
#include <benchmark/benchmark.h>

#include <string>

#include "common/lbcb_kinematics.hpp"

namespace {

using marths::lbcb::LbcbKinematics;
using marths::lbcb::Mat6;
using marths::lbcb::Vec6;

const LbcbKinematics& box() {
  static const LbcbKinematics k = [] {
    const auto g = marths::lbcb::load_pin_file(std::string(MARTHS_DATA_DIR) +
                                               "/lbcb/small_lbcb_pin_positions_in.txt");
    return LbcbKinematics(g, marths::lbcb::string_pots_along_axes(g));
  }();
  return k;
}

// A pose well inside Table 1 with all six components non-zero.
constexpr Vec6 kPose = {0.02, -0.01, 0.008, 0.05, -0.04, 0.03};

void BM_ForwardWarm(benchmark::State& state) {
  const LbcbKinematics& k = box();
  Vec6 pots{};
  k.sensor_inverse(kPose, pots);
  // One tick (1/4096 s) earlier at 0.2 m/s and 0.2 rad/s.
  Vec6 start = kPose;
  for (double& v : start) v -= 0.2 / 4096.0;
  for (auto _ : state) {
    Vec6 q = start;
    benchmark::DoNotOptimize(k.forward(pots, q));
    benchmark::DoNotOptimize(q);
  }
}
BENCHMARK(BM_ForwardWarm);

void BM_ForwardCold(benchmark::State& state) {
  const LbcbKinematics& k = box();
  Vec6 pots{};
  k.sensor_inverse(kPose, pots);
  for (auto _ : state) {
    Vec6 q{};
    benchmark::DoNotOptimize(k.forward(pots, q));
    benchmark::DoNotOptimize(q);
  }
}
BENCHMARK(BM_ForwardCold);

void BM_Inverse(benchmark::State& state) {
  const LbcbKinematics& k = box();
  Vec6 s{};
  for (auto _ : state) {
    k.inverse(kPose, s);
    benchmark::DoNotOptimize(s);
  }
}
BENCHMARK(BM_Inverse);

void BM_Jacobian(benchmark::State& state) {
  const LbcbKinematics& k = box();
  Mat6 j;
  for (auto _ : state) {
    k.jacobian(kPose, j);
    benchmark::DoNotOptimize(j.data());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Jacobian);

void BM_Force(benchmark::State& state) {
  const LbcbKinematics& k = box();
  const Vec6 f = {100, -50, 30, 200, -80, 60};
  Vec6 r{};
  for (auto _ : state) {
    k.force(kPose, f, r);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_Force);

}  // namespace
