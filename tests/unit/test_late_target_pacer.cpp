// The event-driven slow-down for late Targets, alone: driven through the
// controller's own phase arithmetic (advance by the rate; a new interval
// once the phase passes N with the Target there) with Targets that arrive a
// given number of ticks after their interval began, as over a slow link.
#include "services/controller/late_target_pacer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

namespace marths::controller {
namespace {

constexpr double kDt = 1.0 / 2048.0;  // the delayed-link system test's control rate

struct Paced {
  std::vector<double> rate;        // per tick
  std::vector<bool> have_next;     // per tick
  std::uint64_t steps = 0;         // intervals completed
  double worst_overshoot = -1e9;   // max of phase + rate - (N - 1) without the Target
  bool stuck_at_end = false;       // the phase had to be held at N (the old behaviour)
};

// latency(k): ticks after interval k began (Restoring(k) sent) until
// Target(k+1) is there; runs `ticks` control ticks.
Paced drive(LateTargetPacer& p, int n, long ticks, const std::function<long(std::uint64_t)>& latency) {
  Paced out;
  double phase = 1.0;
  std::uint64_t k = 0;
  long begun = 0;
  for (long t = 0; t < ticks; ++t) {
    const bool have = t - begun >= latency(k);
    const double r = p.next(have, phase);
    out.rate.push_back(r);
    out.have_next.push_back(have);
    if (!have) out.worst_overshoot = std::max(out.worst_overshoot, phase + r - (n - 1.0));
    if (phase + r <= n) {
      phase += r;
    } else if (have) {
      phase = phase + r - n;
      ++k;
      begun = t + 1;
    } else {
      phase = n;
      out.stuck_at_end = true;
    }
  }
  out.steps = k;
  return out;
}

// |rate change| per tick, and |rate' change| per tick, over a run.
struct Smoothness {
  double max_dr = 0.0, max_ddr = 0.0;
};
Smoothness smoothness(const std::vector<double>& r) {
  Smoothness s;
  double prev_rd = 0.0;
  for (std::size_t i = 1; i < r.size(); ++i) {
    const double rd = (r[i] - r[i - 1]) / kDt;
    s.max_dr = std::max(s.max_dr, std::abs(r[i] - r[i - 1]));
    s.max_ddr = std::max(s.max_ddr, std::abs(rd - prev_rd));
    prev_rd = rd;
  }
  return s;
}

PacerParams params(int n, double slow_at = 1.0, double change_time = 0.02) {
  PacerParams p;
  p.dt = kDt;
  p.ticks_per_step = n;
  p.slow_at = slow_at;
  p.change_time = change_time;
  return p;
}

TEST(LateTargetPacer, StopDistanceAndFitRateAreInverse) {
  const LateTargetPacer p(params(128));
  for (double d : {0.01, 0.5, 1.0, 3.0, 10.0, 17.0, 18.0}) {
    const double r = p.fit_rate(d);
    ASSERT_LT(r, 1.0) << d;
    EXPECT_NEAR(p.stop_distance(r), d, 1e-9 * std::max(1.0, d)) << d;
  }
  EXPECT_EQ(p.fit_rate(1e6), 1.0);
  EXPECT_EQ(p.fit_rate(0.0), 0.0);
  // A stop from full speed at T = 20 ms: 0.917 T of wall time, half of it in ticks of phase.
  EXPECT_NEAR(p.stop_distance(1.0), (1.0 / 1.5 + 0.25) * 0.02 / 2.0 / kDt, 1e-9);
}

TEST(LateTargetPacer, TargetsInTimeKeepTheNominalRate) {
  LateTargetPacer p(params(128));
  const Paced run = drive(p, 128, 20000, [](std::uint64_t) { return 60L; });  // half way: in time
  for (double r : run.rate) ASSERT_EQ(r, 1.0);
  EXPECT_EQ(p.stats().events, 0u);
  EXPECT_EQ(p.stats().stretch_s, 0.0);
  EXPECT_GE(run.steps, 20000u / 128u - 1u);
}

// Every Target later than its interval lasts (time_scale 2 over a 44-ms
// round trip: 64 ticks of 31 ms, Targets after 90 ticks): the test runs
// slower instead of holding and jumping, never passes the stop point, and
// the rate neither jumps nor changes its derivative faster than the bounds.
TEST(LateTargetPacer, LateTargetsSlowTheTestSmoothly) {
  const int n = 64;
  LateTargetPacer p(params(n));
  const long late = 90;
  const Paced run = drive(p, n, 40000, [late](std::uint64_t k) { return late + static_cast<long>(k % 7) * 3; });
  EXPECT_FALSE(run.stuck_at_end);
  EXPECT_LE(run.worst_overshoot, 1e-12) << "passed the stop point without the Target";
  const Smoothness s = smoothness(run.rate);
  EXPECT_LE(s.max_dr, p.max_rate_change() * kDt * (1.0 + 1e-9)) << "the rate jumped";
  EXPECT_EQ(p.stats().hard_clips, 0u);
  EXPECT_LE(s.max_ddr, 2.0 * p.max_rate_accel() * kDt) << "rate' stepped: the command's acceleration would";
  EXPECT_GT(run.steps, 300u);
  EXPECT_GT(p.stats().events, run.steps / 2);
  EXPECT_GT(p.stats().stretch_s, 0.0);
  // The stretch is the wall time beyond nominal: steps * N ticks at rate 1.
  const double nominal_s = static_cast<double>(run.steps) * n * kDt;
  EXPECT_NEAR(40000 * kDt - p.stats().stretch_s, nominal_s, 2.0 * n * kDt);
  std::printf("late by 90..108 ticks of 64: %llu steps in 40000 ticks, %llu slow-downs, stretched %.3f s, "
              "rate >= %.3f, max |d rate| %.4f (bound %.4f), max |d rate'| %.2f /s (bound %.2f)\n",
              static_cast<unsigned long long>(run.steps), static_cast<unsigned long long>(p.stats().events),
              p.stats().stretch_s, p.stats().min_rate, s.max_dr, p.max_rate_change() * kDt, s.max_ddr,
              p.max_rate_accel() * kDt);
}

// A Target that does not come: the actuators slow to rest on the predicted
// path before the interval's end and stay; when it comes, the rate rises
// back to exactly 1, smoothly, and the test goes on at the nominal rate.
TEST(LateTargetPacer, AMissingTargetStopsOnThePathThenRecovers) {
  const int n = 128;
  LateTargetPacer p(params(n, 0.5));
  const long gap_step = 10, gap = 3000;  // Target(11) 1.5 s late
  const Paced run = drive(p, n, 12000, [&](std::uint64_t k) { return k == gap_step ? gap : 40L; });
  EXPECT_FALSE(run.stuck_at_end);
  EXPECT_LE(run.worst_overshoot, 1e-12);
  const Smoothness s = smoothness(run.rate);
  EXPECT_LE(s.max_dr, p.max_rate_change() * kDt * (1.0 + 1e-9));
  EXPECT_LE(s.max_ddr, 2.0 * p.max_rate_accel() * kDt);
  EXPECT_EQ(p.stats().hard_clips, 0u);
  EXPECT_EQ(p.stats().min_rate, 0.0);
  EXPECT_EQ(p.stats().events, 1u);
  // Stopped for about the gap less the slow-down's share; then nominal.
  EXPECT_GT(p.stats().stopped_s, (gap - 2 * n) * kDt);
  EXPECT_LT(p.stats().stopped_s, gap * kDt);
  EXPECT_EQ(run.rate.back(), 1.0);
  EXPECT_GE(run.steps, static_cast<std::uint64_t>((12000 - gap) / n - 2));
  // Recovered within the change time plus a tick after the Target came.
  std::size_t arrived = 0;
  for (std::size_t i = 1; i < run.rate.size(); ++i)
    if (run.rate[i - 1] == 0.0 && run.have_next[i]) {
      arrived = i;
      break;
    }
  ASSERT_GT(arrived, 0u);
  std::size_t back = arrived;
  while (back < run.rate.size() && run.rate[back] < 1.0) ++back;
  EXPECT_LE(static_cast<double>(back - arrived) * kDt, 0.02 + 2 * kDt);
}

// Slow-down from slow_at: the rate starts falling at that point of a late
// interval, not later, and does not move before it.
TEST(LateTargetPacer, SlowAtIsTheLatenessBound) {
  const int n = 128;
  LateTargetPacer p(params(n, 0.25, 0.01));
  double phase = 1.0;
  double first_slow = -1.0;
  for (int t = 0; t < n && first_slow < 0.0; ++t) {
    const double r = p.next(false, phase);
    if (r < 1.0) first_slow = phase;
    phase += r;
  }
  EXPECT_GE(first_slow, 0.25 * n);
  EXPECT_LT(first_slow, 0.25 * n + 1.0);
}

// Short steps at the default bounds (controller.slow_down_time = step /
// 1.833). From 5 ticks per step on (where the controller uses it) a Target
// there by the interval's second tick never slows the test. Below, a stop
// takes most of an interval, and still a Target a tick late must not stop
// the test at an interval's end for good (it once did: Restoring was never
// sent, so no Target could come).
TEST(LateTargetPacer, ShortStepsAlwaysCrossTheirEnd) {
  for (int n : {2, 3, 4, 5, 8}) {
    for (long late : {0L, 1L, 2L, 5L}) {
      LateTargetPacer p(params(n, 1.0, n * kDt / (2.0 * (1.0 / 1.5 + 0.25))));
      const Paced run = drive(p, n, 4000, [late](std::uint64_t) { return late; });
      EXPECT_FALSE(run.stuck_at_end) << n << " " << late;
      EXPECT_LE(run.worst_overshoot, 1e-12) << n << " " << late;
      if (n >= 5 && late <= 1) {
        EXPECT_EQ(p.stats().events, 0u) << n << " " << late;
        EXPECT_GE(run.steps, static_cast<std::uint64_t>(4000 / n - 1)) << n << " " << late;
      } else {
        // Progress: at most a few intervals' worth of ticks per step.
        EXPECT_GE(run.steps, static_cast<std::uint64_t>(4000 / (4 * (n + late)))) << n << " " << late;
      }
    }
  }
}

TEST(LateTargetPacer, BadParametersNameTheValue) {
  auto what = [](const PacerParams& p) {
    try {
      LateTargetPacer x(p);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(what(params(1)).find("ticks_per_step 1"), std::string::npos);
  EXPECT_NE(what(params(64, 1.5)).find("slow_at 1.5"), std::string::npos);
  EXPECT_NE(what(params(64, 0.0)).find("slow_at 0"), std::string::npos);
  EXPECT_NE(what(params(64, 1.0, -1.0)).find("change_time -1"), std::string::npos);
}

}  // namespace
}  // namespace marths::controller
