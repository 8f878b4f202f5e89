// The dashboard's history (services/marths/dashboard_history.hpp), without
// DDS: the plot of the last minute, decimated, from Targets and their
// Restoring; that its storage is fixed (nothing allocated per sample, for an
// hour of a test at 2048 steps a second, with and without lost Restoring);
// and what happens at a new test, a repeated Target and an out-of-order one.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "services/marths/dashboard_history.hpp"
#include "tests/unit/alloc_counter.hpp"

namespace {

using marths::launcher::kMaxWindowS;
using marths::launcher::kPlotRateHz;
using marths::launcher::PlotHistory;
using marths::launcher::Ring;
using marths_test::t_allocations;
using marths_test::t_counting;

struct Sample {
  double x[6] = {}, x_meas[6] = {}, r_meas[6] = {};
};

Sample sample(std::uint64_t step, double t) {
  Sample s;
  s.x[0] = 1e-3 * std::sin(t);  // the ground motion moves x only
  s.x_meas[0] = s.x[0] + 1e-6 * static_cast<double>(step % 7);
  s.r_meas[0] = 20.0 * s.x_meas[0];
  return s;
}

TEST(Ring, KeepsTheNewestInOrderWithinItsCapacity) {
  Ring<int> r(3);
  EXPECT_TRUE(r.empty());
  for (int i = 1; i <= 5; ++i) r.push_back(i);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r.capacity(), 3u);
  EXPECT_EQ(r[0], 3);
  EXPECT_EQ(r[1], 4);
  EXPECT_EQ(r[2], 5);
  EXPECT_EQ(r.front(), 3);
  EXPECT_EQ(r.back(), 5);
  r.pop_front();
  EXPECT_EQ(r.front(), 4);
  r.push_back(6);
  r.push_back(7);  // full again: 5 goes
  EXPECT_EQ(r[0], 5);
  EXPECT_EQ(r.back(), 7);
  r.clear();
  EXPECT_TRUE(r.empty());
  r.pop_front();  // on an empty ring: nothing
  EXPECT_EQ(r.size(), 0u);
}

// An hour at 2048 steps a second: the plot holds the last minute at
// kPlotRateHz, every point paired with its own Target, and after the
// constructor not one allocation is made.
TEST(PlotHistory, AnHourAllocatesNothingAndKeepsTheLastMinute) {
  constexpr double rate = 2048.0;
  constexpr std::uint64_t steps = static_cast<std::uint64_t>(3600 * rate);
  PlotHistory h;
  std::size_t max_points = 0, max_pending = 0;
  t_allocations = 0;
  t_counting = true;
  for (std::uint64_t k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) / rate;
    const Sample s = sample(k, t);
    h.target(k, t, s.x);
    if (k % 1000 == 999) continue;  // a Restoring lost now and then
    if (!h.restoring(k, s.x_meas, s.r_meas)) {
      t_counting = false;
      FAIL() << "the Target of step " << k << " was not found";
    }
    if (h.points().size() > max_points) max_points = h.points().size();
    if (h.pending() > max_pending) max_pending = h.pending();
  }
  t_counting = false;
  EXPECT_EQ(t_allocations, 0);
  EXPECT_LE(max_points, PlotHistory::kMaxPoints);
  EXPECT_LE(max_pending, 2u);  // the lost one waits until the next Restoring

  const auto& p = h.points();
  ASSERT_GT(p.size(), 2u);
  const double span = p.back().t - p.front().t;
  EXPECT_LE(span, kMaxWindowS);
  EXPECT_GE(span, kMaxWindowS - 2.0 / kPlotRateHz);
  // At most kPlotRateHz points a second, none closer than a decimation period.
  EXPECT_LE(static_cast<double>(p.size()), kPlotRateHz * kMaxWindowS + 1.0);
  for (std::size_t i = 1; i < p.size(); ++i) ASSERT_GE(p[i].t - p[i - 1].t, 1.0 / kPlotRateHz - 1e-12) << i;
  // Each point pairs the Target of its step with that step's Restoring.
  for (std::size_t i = 0; i < p.size(); i += 997) {
    const std::uint64_t k = static_cast<std::uint64_t>(std::llround(p[i].t * rate));
    const Sample s = sample(k, p[i].t);
    EXPECT_EQ(p[i].x_target[0], s.x[0]) << i;
    EXPECT_EQ(p[i].x_meas[0], s.x_meas[0]) << i;
    EXPECT_EQ(p[i].r_meas[0], s.r_meas[0]) << i;
  }
  EXPECT_TRUE(h.excited(0));
  for (int d = 1; d < 6; ++d) EXPECT_FALSE(h.excited(d)) << d;
}

// Every Restoring lost (a best-effort reader that falls behind): the Targets
// waiting stay at kMaxPending, the oldest dropped, and nothing is allocated.
TEST(PlotHistory, TargetsWithoutRestoringStayBounded) {
  PlotHistory h;
  t_allocations = 0;
  t_counting = true;
  Sample s;
  for (std::uint64_t k = 0; k < 100000; ++k) h.target(k, static_cast<double>(k) / 1024.0, s.x);
  t_counting = false;
  EXPECT_EQ(t_allocations, 0);
  EXPECT_EQ(h.pending(), PlotHistory::kMaxPending);
  EXPECT_FALSE(h.restoring(100000 - PlotHistory::kMaxPending - 1, s.x_meas, s.r_meas));  // dropped
  EXPECT_TRUE(h.restoring(99999, s.x_meas, s.r_meas));  // the newest still waits
  EXPECT_EQ(h.pending(), 0u);  // and the older ones went with it
  EXPECT_EQ(h.points().size(), 1u);
}

TEST(PlotHistory, NewTestRepeatedAndLateSamples) {
  PlotHistory h;
  Sample s;
  for (std::uint64_t k = 0; k < 4096; ++k) {
    h.target(k, static_cast<double>(k) / 1024.0, s.x);
    ASSERT_TRUE(h.restoring(k, s.x_meas, s.r_meas));
  }
  // A point every 6 steps at 1024 Hz (5 steps are less than 1 / 200 s apart).
  const std::size_t n = h.points().size();
  EXPECT_EQ(n, 4095u / 6u + 1u);
  // A Restoring of a step already plotted, late (out of order), while the
  // next Target waits: nothing matches it, the plot and the waiting Target
  // stay as they are.
  h.target(4096, 4.0, s.x);
  EXPECT_FALSE(h.restoring(100, s.x_meas, s.r_meas));
  EXPECT_EQ(h.points().size(), n);
  EXPECT_EQ(h.pending(), 1u);
  // The same step's Target twice: the newer counts.
  Sample a = s, b = s;
  a.x[1] = 1.0;
  b.x[1] = 2.0;
  h.target(5000, 5000.0 / 1024.0, a.x);
  h.target(5000, 5000.0 / 1024.0, b.x);
  ASSERT_TRUE(h.restoring(5000, s.x_meas, s.r_meas));
  EXPECT_EQ(h.points().back().x_target[1], 2.0);
  EXPECT_TRUE(h.excited(1));
  // A new test starts at step 0 again: the plot restarts with it.
  h.target(0, 0.0, s.x);
  ASSERT_TRUE(h.restoring(0, s.x_meas, s.r_meas));
  ASSERT_EQ(h.points().size(), 1u);
  EXPECT_EQ(h.points().front().t, 0.0);
}

}  // namespace
