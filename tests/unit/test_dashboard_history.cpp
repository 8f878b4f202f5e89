// The dashboard's history (services/marths/dashboard_history.hpp), without
// DDS: the plot of the last minute, decimated, from Targets and their
// Restoring; that its storage is fixed (nothing allocated per sample, for an
// hour of a test at 2048 steps a second, with and without lost Restoring);
// and what happens at a new test, a repeated Target and an out-of-order one;
// the plots as the page gets them (JSON, read back by nlohmann).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include <nlohmann/json.hpp>

#include "services/marths/dashboard_history.hpp"
#include "tests/unit/alloc_counter.hpp"

namespace {

using marths::launcher::append_plots_json;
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

// The plots of a snapshot: the window's points of the excited DOFs only,
// each series as the history holds it, the error as measured less target,
// a value that is not finite as null (JSON has no NaN), and the wake-up
// lateness of the same window. Written a second time into the same
// buffer, they allocate nothing.
TEST(PlotsJson, TheWindowsPointsOfTheExcitedDofs) {
  PlotHistory h;
  constexpr double rate = 1000.0;  // steps a second: a point every 5 steps
  for (std::uint64_t k = 0; k < 20000; ++k) {  // 20 s
    const double t = static_cast<double>(k) / rate;
    Sample s = sample(k, t);
    s.x[2] = -2e-3 * std::cos(t);  // z moves too
    s.x_meas[2] = s.x[2] + 3e-6;
    if (k == 19995) s.r_meas[2] = std::numeric_limits<double>::quiet_NaN();
    h.target(k, t, s.x);
    ASSERT_TRUE(h.restoring(k, s.x_meas, s.r_meas));
  }
  Ring<std::array<double, 3>> wake(100);
  for (int i = 0; i < 30; ++i) wake.push_back({static_cast<double>(i), 10.0 + i, 40.0 + i});

  std::string out;
  append_plots_json(out, h, wake, 2.0);
  const nlohmann::json j = nlohmann::json::parse(out);
  const auto& t = j.at("t");
  const auto& p = h.points();
  ASSERT_EQ(t.size(), 401u);  // 2 s at 200 a second, both ends
  EXPECT_DOUBLE_EQ(t.front().get<double>(), p.back().t - 2.0);
  EXPECT_EQ(t.back().get<double>(), p.back().t);
  ASSERT_EQ(j.at("dofs").size(), 2u);
  for (const char* d : {"x", "z"}) {
    const int i = d[0] == 'x' ? 0 : 2;
    const auto& dof = j.at("dofs").at(d);
    for (const char* s : {"x_target", "x_meas", "error", "r_meas"}) ASSERT_EQ(dof.at(s).size(), 401u) << d << s;
    const std::size_t first = p.size() - 401;
    for (std::size_t n = 0; n < 401; n += 50) {
      const auto& q = p[first + n];
      EXPECT_EQ(dof.at("x_target")[n].get<double>(), q.x_target[i]) << d << n;  // shortest round trip: exact
      EXPECT_EQ(dof.at("x_meas")[n].get<double>(), q.x_meas[i]) << d << n;
      EXPECT_EQ(dof.at("error")[n].get<double>(), q.x_meas[i] - q.x_target[i]) << d << n;
    }
  }
  const auto& rz = j.at("dofs").at("z").at("r_meas");
  EXPECT_TRUE(rz[400].is_null());  // step 19995, the last point
  EXPECT_TRUE(rz[399].is_number());
  const auto& w = j.at("wake");
  ASSERT_EQ(w.at("t").size(), 3u);  // 27, 28, 29 s
  EXPECT_EQ(w.at("t")[0].get<double>(), 27.0);
  EXPECT_EQ(w.at("p99_us")[2].get<double>(), 39.0);
  EXPECT_EQ(w.at("max_us")[1].get<double>(), 68.0);

  const std::size_t size = out.size();
  t_allocations = 0;
  t_counting = true;
  out.clear();
  append_plots_json(out, h, wake, 2.0);
  t_counting = false;
  EXPECT_EQ(t_allocations, 0);
  EXPECT_EQ(out.size(), size);

  // Nothing yet: empty series, no DOF.
  out.clear();
  append_plots_json(out, PlotHistory{}, Ring<std::array<double, 3>>(4), 10.0);
  const nlohmann::json e = nlohmann::json::parse(out);
  EXPECT_TRUE(e.at("t").empty());
  EXPECT_TRUE(e.at("dofs").empty());
  EXPECT_TRUE(e.at("wake").at("t").empty());
}

}  // namespace
