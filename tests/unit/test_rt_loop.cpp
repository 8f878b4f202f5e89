#include "common/rt_loop.hpp"
#include "common/tick_breakdown.hpp"

#include <gtest/gtest.h>
#include <sched.h>

#include <string>
#include <thread>
#include <utility>
#include <vector>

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
  EXPECT_EQ(loop.overran_ticks(), 5u);  // every cycle ran late, each counted once
  // No burst: consecutive cycles start at least the body's duration apart.
  EXPECT_GE(min_gap, period * 5 / 2);
}

TEST(PeriodicLoop, RejectsBadPeriodAndPhase) {
  EXPECT_THROW(rt::PeriodicLoop(0), std::invalid_argument);
  EXPECT_THROW(rt::PeriodicLoop(1000, 1000), std::invalid_argument);
}

// The breakdown's bookkeeping on a made-up clock: tick i reads for
// (2 + 1) us in two parts, computes for (7 + 8 + i % 10) us in two parts,
// writes for 1 us; what follows the last lap is no phase's.
TEST(TickBreakdown, SumsEachPhaseOverItsPartsPerTick) {
  using B = rt::TickBreakdown;
  static_assert(noexcept(std::declval<B&>().begin(0)) && noexcept(std::declval<B&>().lap(B::kRead, 0)) &&
                noexcept(std::declval<B&>().end()) && noexcept(std::declval<B&>().delivered(0, 0, 0)));
  B b;
  EXPECT_EQ(b.slowest_total_ns(), 0);
  std::int64_t t = 1'000'000;
  for (int i = 0; i < 100; ++i) {
    b.begin(t);
    b.lap(B::kRead, t += 2'000);
    b.lap(B::kCompute, t += 7'000);
    b.lap(B::kRead, t += 1'000);
    b.lap(B::kCompute, t += 8'000 + (i % 10) * 1'000);
    b.lap(B::kWrite, t += 1'000);
    b.end();
    t += 200'000;  // asleep until the next period
  }
  for (const B::Phase p : {B::kRead, B::kCompute, B::kWrite}) EXPECT_EQ(b.phase(p).count(), 100u);
  EXPECT_EQ(b.phase(B::kRead).min(), 3'000);
  EXPECT_EQ(b.phase(B::kRead).max(), 3'000);
  EXPECT_EQ(b.phase(B::kWrite).max(), 1'000);
  EXPECT_EQ(b.phase(B::kCompute).min(), 15'000);
  EXPECT_EQ(b.phase(B::kCompute).max(), 24'000);
  EXPECT_EQ(b.phase(B::kCompute).quantile(0.5), 20'000);  // 15..24 us, ten ticks each: to one bucket
  EXPECT_EQ(b.phase(B::kCompute).quantile(0.99), 24'000);
  // The slowest tick: the first with i % 10 == 9.
  EXPECT_EQ(b.slowest_total_ns(), 28'000);
  EXPECT_EQ(b.slowest_phase_ns(B::kRead), 3'000);
  EXPECT_EQ(b.slowest_phase_ns(B::kCompute), 24'000);
  EXPECT_EQ(b.slowest_phase_ns(B::kWrite), 1'000);
  // A tick that only reads: the other phases count a zero.
  b.begin(t);
  b.lap(B::kRead, t + 500'000);
  b.end();
  EXPECT_EQ(b.phase(B::kWrite).count(), 101u);
  EXPECT_EQ(b.phase(B::kWrite).min(), 0);
  EXPECT_EQ(b.phase(B::kRead).max(), 500'000);
  EXPECT_EQ(b.slowest_total_ns(), 500'000);
  EXPECT_EQ(b.slowest_phase_ns(B::kCompute), 0);
}

TEST(TickBreakdown, DeliveryPerTopicFromTheSourceTimestamp) {
  rt::TickBreakdown b;
  const std::int64_t wall = 1'700'000'000'000'000'000;
  // The first tick's takes (what queued up before the loop) are not counted.
  b.begin(0);
  b.delivered(0, wall - 900'000'000, wall);
  b.end();
  EXPECT_EQ(b.delivery(0).count(), 0u);
  for (int i = 0; i < 50; ++i) b.delivered(0, wall + i * 244'000, wall + i * 244'000 + 40'000 + i * 1'000);
  b.delivered(1, wall, wall + 3'000'000);
  b.delivered(1, 0, wall);   // no source timestamp: not a delivery time
  b.delivered(2, wall, wall + 1);  // not a timed topic
  b.delivered(-1, wall, wall + 1);
  EXPECT_EQ(b.delivery(0).count(), 50u);
  EXPECT_EQ(b.delivery(0).min(), 40'000);
  EXPECT_EQ(b.delivery(0).max(), 89'000);
  EXPECT_EQ(b.delivery(0).quantile(0.5), 65'000);
  EXPECT_EQ(b.delivery(1).count(), 1u);
  EXPECT_EQ(b.delivery(1).max(), 3'000'000);
}

// In a real loop: every tick is filed once, whatever the body's branch.
TEST(TickBreakdown, EveryTickOfAPeriodicLoopIsFiled) {
  using B = rt::TickBreakdown;
  B b;
  rt::PeriodicLoop loop(1'000'000);
  loop.run([&](std::uint64_t cycle) noexcept {
    b.begin(monotonic_ns());
    b.lap(B::kRead, monotonic_ns());
    if (cycle % 2 == 0) b.lap(B::kWrite, monotonic_ns());
    b.end();
    return cycle + 1 < 20;
  });
  EXPECT_EQ(loop.cycles(), 20u);
  for (const B::Phase p : {B::kRead, B::kCompute, B::kWrite}) EXPECT_EQ(b.phase(p).count(), 20u);
  EXPECT_EQ(b.phase(B::kCompute).max(), 0);  // never lapped
  EXPECT_GE(b.slowest_total_ns(), b.slowest_phase_ns(B::kRead));
}

TEST(ThreadOptions, RefusalsAreWarningsNotErrors) {
  // Whatever this machine allows, the call returns and names what it refused.
  const auto warnings = rt::configure_current_thread({0, -1, false});
  for (const auto& w : warnings) EXPECT_FALSE(w.empty());
}

// A thread kept off CPU c runs on the others it was allowed, and so do the
// threads it starts; kept off every CPU it may use, it stays where it was.
// (On a thread of its own: the test process keeps its affinity.)
TEST(KeepOffCpus, MovesTheThreadAndItsChildrenOffTheLoopsCpus) {
  cpu_set_t allowed;
  ASSERT_EQ(sched_getaffinity(0, sizeof(allowed), &allowed), 0);
  if (CPU_COUNT(&allowed) < 2) GTEST_SKIP() << "one CPU allowed: nothing to move to";
  int loop_cpu = -1;
  std::vector<int> all;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (!CPU_ISSET(c, &allowed)) continue;
    if (loop_cpu < 0) loop_cpu = c;
    all.push_back(c);
  }
  std::string said, said_all;
  bool child_off = false, off = false, unchanged = false;
  std::thread([&] {
    said_all = rt::keep_off_cpus(all);
    cpu_set_t s;
    sched_getaffinity(0, sizeof(s), &s);
    unchanged = CPU_EQUAL(&s, &allowed);
    said = rt::keep_off_cpus({loop_cpu, -1});
    sched_getaffinity(0, sizeof(s), &s);
    off = !CPU_ISSET(loop_cpu, &s) && CPU_COUNT(&s) == CPU_COUNT(&allowed) - 1;
    std::thread([&] {
      cpu_set_t c;
      sched_getaffinity(0, sizeof(c), &c);
      child_off = !CPU_ISSET(loop_cpu, &c);
    }).join();
  }).join();
  EXPECT_TRUE(off) << said;
  EXPECT_TRUE(child_off);
  EXPECT_EQ(said.rfind("on CPU ", 0), 0u) << said;
  EXPECT_EQ(said.find(std::to_string(loop_cpu) + ","), std::string::npos) << said;
  EXPECT_TRUE(unchanged) << said_all;
  EXPECT_NE(said_all.find("left where it is"), std::string::npos) << said_all;
  cpu_set_t mine;
  ASSERT_EQ(sched_getaffinity(0, sizeof(mine), &mine), 0);
  EXPECT_TRUE(CPU_EQUAL(&mine, &allowed));
}

}  // namespace
}  // namespace marths
