// The controller's tick allocates nothing: read and update through the
// whole chain (LBCB kinematics, feedforward, LQG feedback with its roll-off,
// the late-Target slow-down), a hold and a resume, a halt and the ramp to
// rest, after a warm-up. The C heap is interposed (malloc, calloc, realloc,
// the memalign family), which operator new goes through too. Counted on this
// thread, inside the measured window only.
#include "services/controller/controller_loop.hpp"

#include <gtest/gtest.h>

#include "tests/unit/alloc_counter.hpp"

#include <array>
#include <cmath>
#include <cstddef>
#include <memory>
#include <numbers>
#include <string>

#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "services/marths/design/feedforward.hpp"
#include "services/marths/design/lqg.hpp"

// Counts every heap allocation of the thread while t_counting is set
// (tests/unit/alloc_counter.cpp replaces malloc and its kin).
using marths_test::t_allocations;
using marths_test::t_counting;

namespace marths::controller {
namespace {

constexpr std::uint64_t kHash = 7;
constexpr double kControlHz = 8192.0, kSimHz = 1024.0;

LoopParams params() {
  LoopParams p;
  p.ticks_per_step = 8;
  p.control_rate_hz = kControlHz;
  p.sim_rate_hz = kSimHz;
  p.test_hash = kHash;
  p.pose_limit = {0.05, 0.05, 0.05, 0.2, 0.2, 0.2};
  p.stroke_limit = {0.05, 0.05, 0.05, 0.05, 0.05, 0.05};
  p.velocity_limit = 2.0;
  p.ramp_hold_s = 0.01;
  p.ramp_velocity = 0.005;
  p.ramp_acceleration = 0.05;
  p.max_held_ticks = 100000;
  PacerParams pp;
  pp.dt = 1.0 / kControlHz;
  pp.ticks_per_step = 8;
  pp.change_time = 1.0 / kSimHz / 1.833;
  p.pacer = pp;
  return p;
}

Compensator feedforward() {
  design::Feedforward ff;
  ff.order = 3;
  ff.g[0] = design::Matrix6::Identity();
  ff.g[1] = 1e-3 * design::Matrix6::Identity();
  ff.g[2] = 1e-6 * design::Matrix6::Identity();
  ff.g[3] = 1e-9 * design::Matrix6::Identity();
  Compensator c(ff, 1.0 / kSimHz);
  c.set_lowpass(100.0);
  return c;
}

Feedback feedback() {
  design::FeedbackMatrices m;
  m.dt = 1.0 / kControlHz;
  const Eigen::MatrixXd id = Eigen::MatrixXd::Identity(6, 6);
  m.ad = 0.9 * id;
  m.bd = 0.01 * id;
  m.c = id;
  m.m = 0.1 * id;
  m.kx = 0.05 * id;
  m.kz = 0.5 * id;
  m.filter = design::output_filter({60.0, 60.0, 60.0, 60.0, 60.0, 60.0}, m.dt);
  m.limit = {1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3};
  return Feedback(m, 1.0 / kControlHz);
}

TargetSample target(std::uint64_t k) {
  const double w = 2.0 * std::numbers::pi, t = static_cast<double>(k) / kSimHz;
  TargetSample s;
  s.target.step = k;
  for (int i = 0; i < 3; ++i) {
    const double amplitude = 0.005 * (1.0 + 0.2 * i);
    s.target.x[i] = amplitude * std::sin(w * t);
    s.target.v[i] = amplitude * w * std::cos(w * t);
    s.target.a[i] = -amplitude * w * w * std::sin(w * t);
  }
  s.target.x[5] = 0.002 * std::sin(w * t);
  s.last_step = 1000000;
  s.t = t;
  s.test_hash = kHash;
  return s;
}

TEST(ControllerAlloc, TheCountSeesAnAllocation) {
  t_allocations = 0;
  t_counting = true;
  std::array<double, 64>* volatile p = new std::array<double, 64>();  // volatile: not elided
  t_counting = false;
  delete p;
  EXPECT_GE(t_allocations, 1);
}

// The benchmark's sample controller (controller.compensation
// benchmark_sample): its per-tick update allocates nothing.
TEST(ControllerAlloc, BenchmarkSampleAllocatesNothing) {
  BenchmarkSample sample = make_benchmark_sample("benchmark_sample", 1.0 / 4096.0);
  ASSERT_TRUE(sample.active());
  Vec6 xt{}, xm{}, u{};
  double acc = 0.0;
  t_allocations = 0;
  t_counting = true;
  for (int k = 0; k < 4096; ++k) {
    for (int i = 0; i < 6; ++i) {
      xt[i] = 1e-3 * std::sin(0.01 * k + i);
      xm[i] = 0.9 * xt[i];
    }
    sample.update(xt, xm, u);
    acc += u[0];
  }
  t_counting = false;
  EXPECT_EQ(t_allocations, 0);
  EXPECT_TRUE(std::isfinite(acc));
}

// ff+fb, with or without the actuator-space adaptation beneath it.
void tick_allocates_nothing(AdaptiveStroke adaptive) {
  const lbcb::Geometry g = lbcb::load_pin_file(std::string(MARTHS_DATA_DIR) + "/lbcb/small_lbcb_pin_positions_in.txt");
  auto owned = std::make_unique<lbcb::LbcbKinematics>(g, lbcb::string_pots_along_axes(g, 0.5));
  const lbcb::LbcbKinematics& kin = *owned;
  const bool adapts = adaptive.active();
  ControllerLoop loop(params(), std::move(owned), feedforward(), feedback(), {}, adaptive);
  ASSERT_TRUE(loop.feedback().active());
  ASSERT_EQ(loop.adaptive().active(), adapts);

  // The plant is where it was commanded, seen through the string pots.
  Vec6 stroke{}, pose{};
  std::uint64_t command_tick = 0, scan_tick = 0;
  bool answer = true;
  const auto tick = [&]() {
    DaqScan s;
    s.tick = ++scan_tick;
    s.command_tick = command_tick;
    s.test_hash = kHash;
    s.stroke = stroke;
    for (int i = 0; i < 6; ++i) s.force[i] = 1e4 * stroke[i];
    (void)kin.forward_actuators(stroke, pose);
    kin.sensor_inverse(pose, s.ext);
    (void)loop.check_scan(s);
    TickOutputs out;
    Status st = loop.read(s, out);
    if (out.restoring && answer) (void)loop.offer_target(target(out.restoring_step + 1));
    if (st == Status::next) {
      loop.commit_targets();
      st = loop.update(out);
    }
    if (out.command) {
      stroke = out.stroke_cmd;
      command_tick = out.command_tick;
    }
    return st;
  };

  ASSERT_TRUE(loop.apply(Input::peers_ready).accepted);
  ASSERT_TRUE(loop.apply(Input::start).accepted);
  ASSERT_EQ(loop.offer_target(target(0)), Accept::ok);
  loop.commit_targets();
  loop.begin();
  for (int i = 0; i < 2000; ++i) {
    ASSERT_EQ(tick(), Status::ok) << "warm-up tick " << i << ": " << describe(loop.stop()) << " index "
                                  << loop.state().halt.index;
  }

  t_allocations = 0;
  t_counting = true;
  bool ok = true;
  for (int i = 0; i < 4000; ++i) ok = ok && tick() == Status::ok;
  answer = false;  // a late Target: the slow-down
  for (int i = 0; i < 400; ++i) ok = ok && tick() == Status::ok;
  answer = true;
  (void)loop.offer_target(target(loop.state().k + 1));
  for (int i = 0; i < 2000; ++i) ok = ok && tick() == Status::ok;
  ok = ok && loop.control(Input::hold).accepted;
  for (int i = 0; i < 20000 && !loop.at_rest_on_path(); ++i) ok = ok && tick() == Status::ok;
  ok = ok && loop.control(Input::resume).accepted;
  for (int i = 0; i < 4000; ++i) ok = ok && tick() == Status::ok;
  ok = ok && loop.halt(Stop::peer_lost) == Status::halted;
  int ramp = 0;
  while (tick() != Status::at_rest && ++ramp < 200000) {
  }
  t_counting = false;

  EXPECT_TRUE(ok);
  EXPECT_GE(loop.state().pacer->stats().events, 1u);
  EXPECT_EQ(loop.phase(), Phase::aborted);
  EXPECT_EQ(stroke, Vec6{});
  testing::Test::RecordProperty("allocations", std::to_string(t_allocations));
  EXPECT_EQ(t_allocations, 0) << "heap allocations in the ticks";
  if (adapts) {
    EXPECT_GT(loop.adaptive().updates(), 0u);
    EXPECT_GT(loop.adaptive().first_frozen(Freeze::hold), 0u);
    EXPECT_GT(loop.adaptive().first_frozen(Freeze::late_target), 0u);
  }
}

TEST(ControllerAlloc, TickAllocatesNothing) { tick_allocates_nothing(AdaptiveStroke()); }

TEST(ControllerAlloc, TickWithTheAdaptationAllocatesNothing) {
  AdaptiveParams p;
  p.control_dt = 1.0 / kControlHz;
  tick_allocates_nothing(AdaptiveStroke(p));
}

}  // namespace
}  // namespace marths::controller
