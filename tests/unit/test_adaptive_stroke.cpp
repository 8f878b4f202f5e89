// The actuator-space adaptation (AdaptiveStroke) against known plants: a
// gain and a delay that differ from the nominal per actuator, whose exact
// inverse is known, so the learned coefficients are asserted against their
// analytic values; its bounds, its rate limit and its freezing, alone and
// inside the controller's loop (hold, late Target, interlock). No DDS.
#include "services/controller/adaptive_stroke.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "common/formats/controller_file.hpp"
#include "services/controller/controller_loop.hpp"
#include "tests/unit/controller_loop_params.hpp"

namespace marths::controller {
namespace {

using Vec3 = AdaptiveStroke::Vec3;
constexpr double kRate = 4096.0, kDt = 1.0 / kRate;

AdaptiveParams params() {
  AdaptiveParams p;
  p.control_dt = kDt;
  p.rate = {2.0, 0.05, 1e-3};  // fast enough that the tests need seconds, not minutes
  return p;
}

// Three sines (0.7, 1.9 and 4.3 Hz), amplitude ~1 mm, with their exact
// derivatives: an earthquake-like band for actuator i (phases differ).
Vec3 signal(double t, int i) {
  const double f[3] = {0.7, 1.9, 4.3}, a[3] = {1e-3, 6e-4, 3e-4};
  Vec3 s = Vec3::Zero();
  for (int k = 0; k < 3; ++k) {
    const double w = 2.0 * std::numbers::pi * f[k], ph = 0.9 * i + 1.3 * k;
    s[0] += a[k] * std::sin(w * t + ph);
    s[1] += a[k] * w * std::cos(w * t + ph);
    s[2] -= a[k] * w * w * std::sin(w * t + ph);
  }
  return s;
}

// A plant whose actuator i answers y(k) = g_i u(k - 1 - d_i): the nominal
// (g 1, d 0) with the loop's one-tick pairing is the identity, so the
// nominal feedforward is the target stroke itself and the exact correction
// is u(k) = s(k + d)/g:  c = [1/g - 1, d dt / g, (d dt)^2 / (2 g)].
struct DelayGainPlant {
  std::array<double, 6> g{}, d{};
  std::array<std::deque<double>, 6> u;
  DelayGainPlant(std::array<double, 6> gain, std::array<double, 6> delay) : g(gain), d(delay) {
    for (int i = 0; i < 6; ++i) u[i].assign(static_cast<std::size_t>(d[i]) + 1, 0.0);
  }
  // y of this tick, then the command of this tick goes in.
  double answer(int i) const { return g[i] * u[i].front(); }
  void command(int i, double c) {
    u[i].push_back(c);
    u[i].pop_front();
  }
  Vec3 exact(int i) const {
    const double tau = d[i] * kDt;
    return Vec3(1.0 / g[i] - 1.0, tau / g[i], tau * tau / (2.0 * g[i]));
  }
};

// Runs `seconds` of the signal through the plant with the correction.
// freeze(t): why not to adapt at time t. Returns the rms stroke error over
// the last second, per actuator.
std::array<double, 6> run(AdaptiveStroke& a, DelayGainPlant& plant, double seconds, double t0 = 0.0,
                          Freeze (*freeze)(double) = nullptr) {
  std::array<Vec3, 6> phi;
  Vec6 e{}, delta{};
  std::array<double, 6> prev_s{}, sq{};
  int n_last = 0;
  const long n = std::lround(seconds * kRate);
  for (long k = 0; k < n; ++k) {
    const double t = t0 + static_cast<double>(k) * kDt;
    for (int i = 0; i < 6; ++i) {
      phi[i] = signal(t, i);
      e[i] = prev_s[i] - plant.answer(i);  // this scan against the previous tick's target
    }
    if (k > n - static_cast<long>(kRate)) {
      for (int i = 0; i < 6; ++i) sq[i] += e[i] * e[i];
      ++n_last;
    }
    a.update(phi, e, freeze ? freeze(t) : Freeze::none, delta);
    for (int i = 0; i < 6; ++i) {
      plant.command(i, phi[i][0] + delta[i]);  // nominal feedforward: the target stroke
      prev_s[i] = phi[i][0];
    }
  }
  for (double& v : sq) v = std::sqrt(v / std::max(1, n_last));
  return sq;
}

TEST(AdaptiveStroke, LearnsEachActuatorsGainAndDelayToTheirAnalyticValues) {
  // Six actuators, six plants: faster, slower, weaker, stronger.
  DelayGainPlant plant({1.0, 0.9, 1.1, 0.95, 1.0, 1.05}, {0, 8, 4, 12, 6, 0});
  AdaptiveStroke a(params());
  const auto err = run(a, plant, 20.0);
  for (int i = 0; i < 6; ++i) {
    const Vec3 c = a.coefficients()[i], x = plant.exact(i);
    EXPECT_NEAR(c[0], x[0], 2e-3) << "gain of actuator " << i;
    EXPECT_NEAR(c[1], x[1], 2e-5) << "lead of actuator " << i << " (s)";  // 0.02 ms of up to 3.2 ms
    EXPECT_NEAR(c[2], x[2], 2e-6) << "lead^2 of actuator " << i << " (s^2)";
    // The stroke error left: a small fraction of the 1 mm motion (without
    // the correction an 8-tick delay alone leaves ~ 0.2 mm rms at 1.9 Hz).
    EXPECT_LT(err[i], 5e-6) << "rms error of actuator " << i << " (m)";
  }
  EXPECT_EQ(a.frozen(), Freeze::none);
  EXPECT_GT(a.updates(), 0u);
}

TEST(AdaptiveStroke, StaysAtZeroOnTheNominalPlant) {
  DelayGainPlant plant({1, 1, 1, 1, 1, 1}, {0, 0, 0, 0, 0, 0});
  AdaptiveStroke a(params());
  run(a, plant, 5.0);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(a.coefficients()[i][j], 0.0, 1e-9) << i << " " << j;
}

TEST(AdaptiveStroke, CoefficientsStayWithinTheirBoundsAndRate) {
  // A gain of 0.5 needs c0 = 1: the bound (0.3) holds it; a delay of 200
  // ticks (49 ms) needs a lead past its bound (20 ms).
  DelayGainPlant plant({0.5, 1.0, 1.0, 1.0, 1.0, 1.0}, {0, 200, 0, 0, 0, 0});
  AdaptiveParams p = params();
  p.rate = {0.5, 0.02, 2e-4};
  AdaptiveStroke a(p);
  run(a, plant, 0.2);
  // The rate bound: 0.5 /s over 0.2 s is 0.1 at most.
  EXPECT_LE(std::abs(a.coefficients()[0][0]), 0.5 * 0.2 + 1e-12);
  EXPECT_LE(std::abs(a.coefficients()[1][1]), 0.02 * 0.2 + 1e-12);
  run(a, plant, 10.0, 0.2);
  EXPECT_DOUBLE_EQ(a.coefficients()[0][0], p.limit[0]);
  EXPECT_DOUBLE_EQ(a.coefficients()[1][1], p.limit[1]);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_LE(std::abs(a.coefficients()[i][j]), p.limit[j]) << i << " " << j;
  // The estimate itself is past the bound: only the applied value is held.
  EXPECT_GT(a.estimate()[0][0], p.limit[0]);
}

TEST(AdaptiveStroke, FreezingKeepsTheCoefficientsAndTheirCorrectionThenSettlesBeforeAdapting) {
  DelayGainPlant plant({0.9, 0.9, 0.9, 0.9, 0.9, 0.9}, {8, 8, 8, 8, 8, 8});
  AdaptiveParams p = params();
  p.settle_s = 0.1;
  AdaptiveStroke a(p);
  run(a, plant, 1.0);  // part of the way
  const auto c1 = a.coefficients();
  ASSERT_GT(c1[0][0], 0.01);
  // Frozen for a second (a hold, say): nothing moves, the correction stays.
  run(a, plant, 1.0, 1.0, [](double) { return Freeze::hold; });
  EXPECT_EQ(a.frozen(), Freeze::hold);
  EXPECT_EQ(a.coefficients(), c1);
  std::array<Vec3, 6> phi;
  for (int i = 0; i < 6; ++i) phi[i] = signal(2.0, i);
  Vec6 d{};
  a.correction(phi, d);
  EXPECT_NEAR(d[0], c1[0].dot(phi[0]), 1e-15);
  EXPECT_NE(d[0], 0.0);
  EXPECT_EQ(a.first_frozen(Freeze::hold), static_cast<std::uint64_t>(kRate) + 1);
  EXPECT_EQ(a.first_frozen(Freeze::late_target), 0u);
  // Released: 0.1 s of settling (still frozen), then it adapts again.
  run(a, plant, 0.09, 2.0);
  EXPECT_EQ(a.frozen(), Freeze::settling);
  EXPECT_EQ(a.coefficients(), c1);
  run(a, plant, 0.02, 2.09);
  EXPECT_EQ(a.frozen(), Freeze::none);
  run(a, plant, 10.0, 2.11);
  EXPECT_NEAR(a.coefficients()[0][0], plant.exact(0)[0], 2e-3);
  // An interlock: frozen for good, whatever the loop says next.
  const auto c2 = a.coefficients();
  a.freeze_for_good(Freeze::interlock);
  run(a, plant, 0.5, 12.11);
  EXPECT_EQ(a.frozen(), Freeze::interlock);
  EXPECT_EQ(a.coefficients(), c2);
  EXPECT_GT(a.first_frozen(Freeze::interlock), 0u);
}

TEST(AdaptiveStroke, AtRestItDoesNotEstimate) {
  AdaptiveStroke a(params());
  std::array<Vec3, 6> phi{};
  for (Vec3& v : phi) v.setZero();
  Vec6 e{}, d{};
  for (int k = 0; k < 4096; ++k) {
    for (int i = 0; i < 6; ++i) e[i] = 1e-6 * std::sin(0.37 * k + i);  // sensor noise, no motion
    a.update(phi, e, Freeze::none, d);
  }
  EXPECT_EQ(a.updates(), 0u);
  for (const Vec3& c : a.coefficients()) EXPECT_EQ(c, Vec3::Zero());
}

TEST(AdaptiveStroke, ParametersNameTheOffendingValue) {
  auto error = [](AdaptiveParams p) {
    try {
      AdaptiveStroke a(p);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  AdaptiveParams p = params();
  p.forgetting_s = -1;
  EXPECT_NE(error(p).find("forgetting -1"), std::string::npos) << error(p);
  p = params();
  p.filter_hz = 3000;
  EXPECT_NE(error(p).find("filter 3000 Hz"), std::string::npos) << error(p);
  p = params();
  p.limit[1] = std::nan("");
  EXPECT_NE(error(p).find("lead_limit nan"), std::string::npos) << error(p);
  p = params();
  p.control_dt = 0;
  EXPECT_NE(error(p).find("control_dt 0"), std::string::npos) << error(p);
}

// ---- inside the loop ----

constexpr std::uint64_t kHash = 0x5eed;

Compensator identity_feedforward() {
  formats::Feedforward ff;
  ff.order = 1;
  ff.g[0] = formats::Matrix6::Identity();
  ff.g[1] = formats::Matrix6::Zero();
  return Compensator(ff, 1.0 / 1024.0);
}

// A sine in every DOF (axis kinematics: the strokes are the pose), with the
// plant of each actuator a gain and a delay.
struct AdaptiveRig {
  ControllerLoop& loop;
  DelayGainPlant plant;
  std::uint64_t last_step = 100000, scan_tick = 0, command_tick = 0;
  bool numsub_answers = true;
  // Ticks from Restoring(k) to Target(k+1): 0 is a numsub without latency
  // (lockstep waits for it anyway); in realtime 1 or more, as numsub
  // computes step k + 1 only once Restoring(k) has arrived.
  int answer_delay = 0;
  std::optional<std::pair<int, TargetSample>> answer{};  // due at tick count, Target
  int tick_count = 0;
  Vec6 y{};

  TargetSample target(std::uint64_t k) const {
    const double t = static_cast<double>(k) / 1024.0;
    TargetSample s;
    s.target.step = k;
    for (int i = 0; i < 6; ++i) {
      const Vec3 v = signal(t, i);
      s.target.x[i] = v[0] - signal(0.0, i)[0];  // from rest: no step in the first command
      s.target.v[i] = v[1];
      s.target.a[i] = v[2];
    }
    s.last_step = last_step;
    s.t = t;
    s.test_hash = kHash;
    return s;
  }
  void start() { test_fixtures::start_loop(loop, target(0)); }
  Status tick() {
    DaqScan s;
    s.tick = ++scan_tick;
    s.command_tick = command_tick;
    s.test_hash = kHash;
    for (int i = 0; i < 6; ++i) y[i] = plant.answer(i);
    s.stroke = s.ext = y;
    TickOutputs out;
    Status st = loop.read(s, out);
    ++tick_count;
    if (out.restoring && numsub_answers && out.restoring_step < last_step)
      answer = {tick_count + answer_delay, target(out.restoring_step + 1)};
    if (answer && answer->first <= tick_count) {
      EXPECT_EQ(loop.offer_target(answer->second), Accept::ok);
      answer.reset();
    }
    if (st == Status::next) {
      loop.commit_targets();
      st = loop.update(out);
      if (st == Status::need_target) return st;
    }
    if (out.command) {
      for (int i = 0; i < 6; ++i) plant.command(i, out.stroke_cmd[i]);
      command_tick = out.command_tick;
    }
    return st;
  }
  void ticks(int n) {
    for (int i = 0; i < n; ++i) tick();
  }
};

ControllerLoop adaptive_loop(const LoopParams& p) {
  AdaptiveParams a = params();
  a.control_dt = 1.0 / p.control_rate_hz;
  a.settle_s = 0.05;
  return ControllerLoop(p, std::make_unique<kinematics::AxisKinematics>(), identity_feedforward(), Feedback(), {},
                        AdaptiveStroke(a));
}

TEST(AdaptiveStrokeInTheLoop, LearnsThePlantBeneathTheFeedforward) {
  LoopParams p = test_fixtures::small_box_loop_params(kHash, true);
  ControllerLoop loop = adaptive_loop(p);
  AdaptiveRig rig{loop, DelayGainPlant({0.9, 1.0, 1.1, 1.0, 0.95, 1.0}, {8, 4, 0, 12, 6, 0})};
  rig.start();
  rig.ticks(20 * 4096);
  const AdaptiveStroke& a = loop.adaptive();
  EXPECT_EQ(a.frozen(), Freeze::none);
  for (int i = 0; i < 6; ++i) {
    // The loop's target is interpolated linearly between steps (1024 Hz) and
    // its a is stepwise: the values are those of the sampled signal, close
    // to the analytic ones.
    const Vec3 x = rig.plant.exact(i);
    EXPECT_NEAR(a.coefficients()[i][0], x[0], 4e-3) << i;
    EXPECT_NEAR(a.coefficients()[i][1], x[1], 5e-5) << i;
  }
}

// In realtime Target(k+1) answers Restoring(k), which the loop sends at the
// interval's first tick: that tick is predicted in every interval, by
// design, and nothing is late for the loop. The adaptation learns through
// it as in lockstep.
TEST(AdaptiveStrokeInTheLoop, AdaptsInRealtimeWhenNumsubAnswersAtTheNextTick) {
  LoopParams p = test_fixtures::small_box_loop_params(kHash, false);
  ControllerLoop loop = adaptive_loop(p);
  AdaptiveRig rig{loop, DelayGainPlant({0.9, 1.0, 1.1, 1.0, 0.95, 1.0}, {8, 4, 0, 12, 6, 0})};
  rig.answer_delay = 1;
  rig.start();
  rig.ticks(20 * 4096);
  EXPECT_EQ(loop.state().late_targets, 0u);
  const AdaptiveStroke& a = loop.adaptive();
  EXPECT_EQ(a.first_frozen(Freeze::late_target), 0u);
  EXPECT_EQ(a.frozen(), Freeze::none);
  EXPECT_GT(a.updates(), 0u);
  for (int i = 0; i < 6; ++i) {
    const Vec3 x = rig.plant.exact(i);
    EXPECT_NEAR(a.coefficients()[i][0], x[0], 4e-3) << i;
    EXPECT_NEAR(a.coefficients()[i][1], x[1], 5e-5) << i;
  }
}

TEST(AdaptiveStrokeInTheLoop, AHoldFreezesItUntilTheTestRunsAgain) {
  LoopParams p = test_fixtures::small_box_loop_params(kHash, true);
  ControllerLoop loop = adaptive_loop(p);
  AdaptiveRig rig{loop, DelayGainPlant({0.9, 0.9, 0.9, 0.9, 0.9, 0.9}, {8, 8, 8, 8, 8, 8})};
  rig.start();
  rig.ticks(4096);
  ASSERT_EQ(loop.adaptive().frozen(), Freeze::none);
  ASSERT_TRUE(loop.control(Input::hold).accepted);
  rig.tick();
  EXPECT_EQ(loop.adaptive().frozen(), Freeze::hold);
  const auto c = loop.adaptive().coefficients();
  int i = 0;
  while (!loop.at_rest_on_path() && i++ < 100000) rig.tick();
  rig.ticks(2000);
  EXPECT_EQ(loop.adaptive().frozen(), Freeze::hold);
  EXPECT_EQ(loop.adaptive().coefficients(), c);
  ASSERT_TRUE(loop.control(Input::resume).accepted);
  rig.ticks(100);
  EXPECT_EQ(loop.adaptive().frozen(), Freeze::hold);  // speeding up: the time rate is not one
  EXPECT_EQ(loop.adaptive().coefficients(), c);
  rig.ticks(8000);
  EXPECT_EQ(loop.adaptive().frozen(), Freeze::none);
  EXPECT_NE(loop.adaptive().coefficients(), c);
}

TEST(AdaptiveStrokeInTheLoop, ALateTargetFreezesIt) {
  LoopParams p = test_fixtures::small_box_loop_params(kHash, false);
  p.max_held_ticks = 400;
  PacerParams pp;
  pp.dt = 1.0 / p.control_rate_hz;
  pp.ticks_per_step = p.ticks_per_step;
  pp.slow_at = 1.0;
  pp.change_time = 1.0 / 1024.0 / 1.833;
  p.pacer = pp;
  ControllerLoop loop = adaptive_loop(p);
  AdaptiveRig rig{loop, DelayGainPlant({0.9, 0.9, 0.9, 0.9, 0.9, 0.9}, {8, 8, 8, 8, 8, 8})};
  rig.start();
  rig.ticks(4096);
  ASSERT_EQ(loop.adaptive().frozen(), Freeze::none);
  const auto c = loop.adaptive().coefficients();
  rig.numsub_answers = false;  // numsub pauses
  rig.ticks(8);
  EXPECT_EQ(loop.adaptive().frozen(), Freeze::late_target);
  EXPECT_GT(loop.adaptive().first_frozen(Freeze::late_target), 0u);
  // Within the interval being predicted it may still have moved by the
  // rate bound for a tick or two at most; from the freeze on it does not.
  const auto c_frozen = loop.adaptive().coefficients();
  for (int i = 0; i < 6; ++i) EXPECT_LE(std::abs(c_frozen[i][0] - c[i][0]), 8 * 2.0 * kDt) << i;
  Status st = Status::ok;
  for (int t = 0; t < 10000 && st != Status::halted; ++t) st = rig.tick();
  ASSERT_EQ(st, Status::halted);
  EXPECT_EQ(loop.stop(), Stop::late_hold);
  EXPECT_EQ(loop.adaptive().coefficients(), c_frozen);
  EXPECT_EQ(loop.adaptive().frozen(), Freeze::stopped);
}

TEST(AdaptiveStrokeInTheLoop, AnInterlockFreezesItForGood) {
  LoopParams p = test_fixtures::small_box_loop_params(kHash, true);
  ControllerLoop loop = adaptive_loop(p);
  AdaptiveRig rig{loop, DelayGainPlant({0.9, 0.9, 0.9, 0.9, 0.9, 0.9}, {8, 8, 8, 8, 8, 8})};
  rig.start();
  rig.ticks(4096);
  const auto c = loop.adaptive().coefficients();
  ASSERT_NE(c[0][0], 0.0);
  // A foreign Target: the loop halts (an interlock) at its next update.
  TargetSample bad = rig.target(loop.state().k + 5);
  bad.test_hash = kHash + 1;
  EXPECT_EQ(loop.offer_target(bad), Accept::foreign);
  Status st = Status::ok;
  for (int t = 0; t < 10 && st != Status::halted; ++t) st = rig.tick();
  ASSERT_EQ(st, Status::halted);
  EXPECT_EQ(loop.stop(), Stop::foreign_sample);
  EXPECT_EQ(loop.adaptive().frozen(), Freeze::interlock);
  const auto c_halt = loop.adaptive().coefficients();
  for (int t = 0; t < 4000; ++t) rig.tick();  // the ramp to rest
  EXPECT_EQ(loop.adaptive().coefficients(), c_halt);
  EXPECT_EQ(loop.adaptive().frozen(), Freeze::interlock);
}

TEST(AdaptiveStrokeInTheLoop, NeedsTheFeedforward) {
  LoopParams p = test_fixtures::small_box_loop_params(kHash, true);
  AdaptiveParams a = params();
  EXPECT_THROW(ControllerLoop(p, std::make_unique<kinematics::AxisKinematics>(), Compensator(), Feedback(), {},
                              AdaptiveStroke(a)),
               std::invalid_argument);
  a.control_dt = 1.0 / 8192.0;
  EXPECT_THROW(ControllerLoop(p, std::make_unique<kinematics::AxisKinematics>(), identity_feedforward(), Feedback(),
                              {}, AdaptiveStroke(a)),
               std::invalid_argument);
}

}  // namespace
}  // namespace marths::controller
