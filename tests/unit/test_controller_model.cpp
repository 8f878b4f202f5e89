#include "services/controller/controller_model.hpp"

#include <gtest/gtest.h>

#include <vector>

#include <cmath>
#include <limits>

namespace marths::controller {
namespace {

StepTarget target(std::uint64_t k, double x, double v = 0.0, double a = 0.0) {
  StepTarget s;
  s.step = k;
  s.x[0] = x;
  s.v[0] = v;
  s.a[0] = a;
  return s;
}

TEST(TargetInterpolator, LinearBetweenStepsReachingTheEnd) {
  TargetInterpolator ip(4, 1.0 / 1024.0);
  ip.begin(target(0, 1.0));
  ip.set_next(target(1, 2.0));
  Vec6 x{};
  const double expected[] = {1.25, 1.5, 1.75, 2.0};
  for (int j = 1; j <= 4; ++j) {
    ip.command(j, x);
    EXPECT_DOUBLE_EQ(x[0], expected[j - 1]);
    EXPECT_DOUBLE_EQ(x[1], 0.0);
  }
}

TEST(TargetInterpolator, PredictsWithTaylorUntilTheTargetArrives) {
  const double dt = 1.0 / 1024.0;
  TargetInterpolator ip(4, dt);
  ip.begin(target(5, 1e-3, 0.02, -0.5));
  EXPECT_FALSE(ip.has_next());
  Vec6 x{};
  ip.command(2, x);
  const double tau = 0.5 * dt;
  EXPECT_NEAR(x[0], 1e-3 + 0.02 * tau - 0.25 * tau * tau, 1e-18);
  const double predicted = x[0];
  ip.set_next(target(6, 1.1e-3));
  // Corrected from the last command on, without a jump, reaching x_{k+1}
  // at the end of the interval.
  ip.command(3, x);
  EXPECT_NEAR(x[0], predicted + 0.5 * (1.1e-3 - predicted), 1e-18);
  ip.command(4, x);
  EXPECT_DOUBLE_EQ(x[0], 1.1e-3);
}

TEST(TargetInterpolator, NoJumpWhenALateTargetArrivesInExpandedTime) {
  // 40 ticks per step (expanded time); the target arrives after tick 30,
  // far from the prediction: the command must still move in small steps.
  TargetInterpolator ip(40, 1.0 / 256.0);
  ip.begin(target(0, 0.0, 0.01, 0.0));
  Vec6 x{}, prev{};
  double max_step = 0.0;
  for (int j = 1; j <= 40; ++j) {
    if (j == 31) ip.set_next(target(1, 2e-4));
    ip.command(j, x);
    if (j > 1) max_step = std::max(max_step, std::abs(x[0] - prev[0]));
    prev = x;
  }
  EXPECT_DOUBLE_EQ(x[0], 2e-4);
  // Steps of the prediction: 0.01 m/s * dt/40 = 1e-6 m; of the correction:
  // (2e-4 - 0.01 * 30/40 / 256) / 10 = 1.7e-5 m. Nothing larger.
  EXPECT_LT(max_step, 1.8e-5);
}

TEST(RampDown, HoldsThenReachesRestWithBoundedVelocityAndAcceleration) {
  const double dt = 1.0 / 4096.0, v_max = 0.005, a_max = 0.05;
  RampDown r;
  const Vec6 from{0.02, -0.01, 0.0, 0.004, 0.0, 0.001};
  r.start(from, 0.25, v_max, a_max, dt);
  Vec6 x{}, prev = from;
  double prev_v = 0.0, max_v = 0.0, max_a = 0.0;
  int ticks = 0;
  while (r.next(x)) {
    ++ticks;
    if (ticks <= 1024) {
      EXPECT_EQ(x, from) << "holds for 0.25 s first";
    }
    const double v = std::abs(x[0] - prev[0]) / dt;  // x moves farthest
    max_v = std::max(max_v, v);
    max_a = std::max(max_a, std::abs(v - prev_v) / dt);
    // Every axis moves in proportion: the ramp is a straight line.
    EXPECT_NEAR(x[1] / from[1], x[0] / from[0], 1e-12);
    prev = x;
    prev_v = v;
    ASSERT_LT(ticks, 100000);
  }
  EXPECT_EQ(x, Vec6{});
  EXPECT_LE(max_v, v_max * (1 + 1e-9));
  EXPECT_LE(max_a, a_max * (1 + 1e-6));
  // 20 mm at 5 mm/s with 0.1 s ramps at each end: about 4.1 s plus the hold.
  EXPECT_NEAR(ticks * dt, 0.25 + 0.02 / v_max + v_max / a_max, 0.01);
}

TEST(RampDown, FromMotionStopsAlongItThenRamps) {
  // Moving at v0 when the halt comes: a uniform stop (no velocity step) over
  // the hold time, then the ramp at its own bounds.
  const double dt = 1.0 / 4096.0, v_max = 0.005, a_max = 0.05, hold = 0.25;
  const Vec6 from{0.01, -0.004, 0, 0, 0, 0};
  const Vec6 v0{0.02, -0.008, 0, 0, 0, 0};
  RampDown r;
  r.start(from, hold, v_max, a_max, dt, v0);
  const double t_stop = hold;
  EXPECT_NEAR(r.rest_point()[0], 0.01 + 0.5 * 0.02 * t_stop, 0.02 / 4096);  // T rounded up to a tick
  std::vector<double> x{from[0] - v0[0] * dt, from[0]};  // moving at v0 before
  Vec6 out{};
  while (r.next(out)) {
    x.push_back(out[0]);
    if (out[0] != 0.0) {
      EXPECT_NEAR(out[1] / out[0], -0.4, 1e-9) << "one straight line";
    }
    ASSERT_LT(x.size(), 200000u);
  }
  EXPECT_EQ(x.back(), 0.0);
  const double a_stop = std::max(a_max, 0.02 / t_stop);
  for (std::size_t i = 2; i < x.size(); ++i) {
    EXPECT_LE(std::abs(x[i] - x[i - 1]) / dt, 0.02 * (1 + 1e-9)) << i;
    EXPECT_LE(std::abs(x[i] - 2 * x[i - 1] + x[i - 2]) / (dt * dt), a_stop * (1 + 1e-3)) << i;
  }
}

TEST(RampDown, TheStopNeverPassesAStrokeLimit) {
  // 40 mm/s towards a 50 mm limit from 49 mm: the stop is shortened to end
  // on the limit at the latest, and then ramps back.
  const double dt = 1.0 / 4096.0;
  RampDown r;
  const Vec6 limit{0.05, 0.05, 0.05, 0.05, 0.05, 0.05};
  r.start(Vec6{0.049, 0, 0, 0, 0, 0}, 0.25, 0.005, 0.05, dt, Vec6{0.04, 0, 0, 0, 0, 0}, limit);
  Vec6 out{};
  double top = 0.0;
  while (r.next(out)) top = std::max(top, out[0]);
  EXPECT_LE(top, 0.05);
  EXPECT_GT(top, 0.0499);
  EXPECT_EQ(out[0], 0.0);
}

TEST(RampDown, ShortDistancesEndAtRestWithoutAFinalStop) {
  // Whatever the distance, the last tick lands on zero and the per-tick
  // second difference (the acceleration the plant sees) stays within a_max.
  const double dt = 1.0 / 4096.0, v_max = 0.005, a_max = 0.05;
  for (double d : {0.0, 1e-9, 3.7e-7, 1.234e-5, 4.9e-4, 5e-4, 0.0131, 0.05}) {
    RampDown r;
    r.start(Vec6{d, -0.5 * d, 0, 0, 0, 0}, 0.0, v_max, a_max, dt);
    std::vector<double> x{d, d};  // at rest before the ramp
    Vec6 out{};
    while (r.next(out)) {
      x.push_back(out[0]);
      ASSERT_LT(x.size(), 100000u);
    }
    EXPECT_EQ(x.back(), 0.0) << d;
    x.push_back(0.0);  // at rest after the end
    x.push_back(0.0);
    for (std::size_t i = 2; i < x.size(); ++i) {
      EXPECT_LE(std::abs(x[i] - x[i - 1]) / dt, v_max * (1 + 1e-9)) << d << " at " << i;
      EXPECT_LE(std::abs(x[i] - 2 * x[i - 1] + x[i - 2]) / (dt * dt), a_max * (1 + 1e-6)) << d << " at " << i;
    }
  }
}

TEST(Limits, NeverPassesABreachOrNonFinite) {
  const Vec6 limit{0.05, 0.025, 0.025, 0.2, 0.2, 0.2};
  int index = 0;
  EXPECT_EQ(check_strokes(Vec6{0.01, 0, 0, 0, 0, 0}, limit, index), LimitCheck::ok);
  EXPECT_EQ(index, -1);
  EXPECT_EQ(check_strokes(Vec6{0.0, 0.026, 0, 0, 0, 0}, limit, index), LimitCheck::stroke_limit);
  EXPECT_EQ(index, 1);
  EXPECT_EQ(check_strokes(Vec6{0, 0, 0, std::numeric_limits<double>::quiet_NaN(), 0, 0}, limit, index),
            LimitCheck::non_finite);
  EXPECT_EQ(index, 3);
}

}  // namespace
}  // namespace marths::controller
