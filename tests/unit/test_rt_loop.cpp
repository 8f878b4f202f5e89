#include "common/rt_loop.hpp"

#include <gtest/gtest.h>

#include <thread>

namespace marths {
namespace {

TEST(Histogram, QuantilesToOneBucket) {
  Histogram h;
  for (int i = 1; i <= 1000; ++i) h.add(i * 1000);  // 1..1000 us
  EXPECT_EQ(h.count(), 1000u);
  EXPECT_EQ(h.min(), 1000);
  EXPECT_EQ(h.max(), 1'000'000);
  EXPECT_NEAR(static_cast<double>(h.quantile(0.5)), 500e3, 2e3);
  EXPECT_NEAR(static_cast<double>(h.quantile(0.99)), 990e3, 2e3);
  EXPECT_EQ(h.quantile(1.0), 1'000'000);
  h.add(5'000'000'000);  // beyond the last bucket: still the exact maximum
  EXPECT_EQ(h.max(), 5'000'000'000);
}

TEST(Histogram, WideAreaLatenciesToOneCoarseBucket) {
  // A 20 +- 5 ms link: above the fine range, quantiles to 100 us.
  Histogram h;
  for (int i = 0; i <= 1000; ++i) h.add(15'000'000 + i * 10'000);  // 15..25 ms
  EXPECT_NEAR(static_cast<double>(h.quantile(0.5)), 20e6, 0.11e6);
  EXPECT_NEAR(static_cast<double>(h.quantile(0.99)), 24.9e6, 0.11e6);
  EXPECT_EQ(h.quantile(1.0), 25'000'000);
  Histogram far;
  far.add(400'000'000);
  far.add(400'000'000);
  far.add(900'000'000);
  EXPECT_NEAR(static_cast<double>(far.quantile(0.5)), 400e6, 0.11e6);
}

TEST(PeriodicLoop, CountsCyclesAndStopsWhenTheBodySaysSo) {
  rt::PeriodicLoop loop(1'000'000);  // 1 ms
  int calls = 0;
  loop.run([&](std::uint64_t cycle) noexcept {
    EXPECT_EQ(cycle, static_cast<std::uint64_t>(calls));
    return ++calls < 20;
  });
  EXPECT_EQ(calls, 20);
  EXPECT_EQ(loop.cycles(), 20u);
  EXPECT_EQ(loop.period_histogram().count(), 19u);
}

TEST(PeriodicLoop, OverrunsAreCountedAndSkippedNotBurst) {
  // A body that takes 2.5 periods: each such cycle misses at least two
  // periods, and the loop must not run the missed ones back to back.
  const std::int64_t period = 2'000'000;
  rt::PeriodicLoop loop(period);
  int calls = 0;
  std::int64_t last_start = 0, min_gap = INT64_MAX;
  loop.run([&](std::uint64_t) noexcept {
    const std::int64_t now = monotonic_ns();
    if (last_start) min_gap = std::min(min_gap, now - last_start);
    last_start = now;
    std::this_thread::sleep_for(std::chrono::nanoseconds(period * 5 / 2));
    return ++calls < 5;
  });
  EXPECT_GE(loop.overruns(), 8u);
  // No burst: consecutive cycles start at least the body's duration apart.
  EXPECT_GE(min_gap, period * 5 / 2);
}

TEST(PeriodicLoop, RejectsBadPeriodAndPhase) {
  EXPECT_THROW(rt::PeriodicLoop(0), std::invalid_argument);
  EXPECT_THROW(rt::PeriodicLoop(1000, 1000), std::invalid_argument);
}

TEST(ThreadOptions, RefusalsAreWarningsNotErrors) {
  // Whatever this machine allows, the call returns and names what it refused.
  const auto warnings = rt::configure_current_thread({0, -1, false});
  for (const auto& w : warnings) EXPECT_FALSE(w.empty());
}

}  // namespace
}  // namespace marths
