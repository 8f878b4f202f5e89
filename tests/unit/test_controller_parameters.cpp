// The operator's tunables of the controller (parameters.hpp) and their
// application by the loop (ControllerLoop::change): the value's checks, the
// state's, and that a change is never a step in the command. No DDS.
#include "services/controller/parameters.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

#include "common/formats/controller_file.hpp"
#include "services/controller/controller_loop.hpp"
#include "tests/unit/controller_loop_params.hpp"

namespace marths::controller {
namespace {

constexpr std::uint64_t kHash = 0x5eed;
constexpr double kControlHz = 4096.0, kSimHz = 1024.0;

LoopParams params() {
  return test_fixtures::small_box_loop_params(kHash, true);
}

// A small stable LQG-like block without a roll-off: enough to act on the command.
Feedback feedback() {
  formats::FeedbackGains m;
  m.dt = 1.0 / kControlHz;
  const Eigen::MatrixXd id = Eigen::MatrixXd::Identity(6, 6);
  m.ad = 0.9 * id;
  m.bd = 0.01 * id;
  m.c = id;
  m.m = 0.1 * id;
  m.kx = 0.5 * id;
  m.kz = 5.0 * id;
  m.limit = {2e-3, 2e-3, 2e-3, 1e-2, 1e-2, 1e-2};
  return Feedback(m, 1.0 / kControlHz);
}

TargetSample sine(std::uint64_t k) {
  const double w = 2.0 * std::numbers::pi * 2.0, t = static_cast<double>(k) / kSimHz;
  TargetSample s;
  s.target.step = k;
  s.target.x[0] = 0.01 * std::sin(w * t);
  s.target.v[0] = 0.01 * w * std::cos(w * t);
  s.target.a[0] = -0.01 * w * w * std::sin(w * t);
  s.last_step = 100000;
  s.t = t;
  s.test_hash = kHash;
  return s;
}

// The lockstep pairing against a plant that lags the command: it reaches
// only 90 % of it, so the feedback has an error to act on.
struct Rig {
  explicit Rig(ControllerLoop& l) : loop(l) {}
  ControllerLoop& loop;
  Vec6 stroke{};
  std::uint64_t command_tick = 0, scan_tick = 0;
  std::vector<Vec6> commands, targets;

  void start() { test_fixtures::start_loop(loop, sine(0)); }
  Status tick() {
    DaqScan s;
    s.tick = ++scan_tick;
    s.command_tick = command_tick;
    s.test_hash = kHash;
    for (int i = 0; i < 6; ++i) s.stroke[i] = s.ext[i] = 0.9 * stroke[i];
    TickOutputs out;
    Status st = loop.read(s, out);
    if (out.restoring) {
      EXPECT_EQ(loop.offer_target(sine(out.restoring_step + 1)), Accept::ok);
    }
    if (st == Status::next) {
      loop.commit_targets();
      st = loop.update(out);
    }
    if (out.command) {
      stroke = out.stroke_cmd;
      command_tick = out.command_tick;
      commands.push_back(out.stroke_cmd);
      targets.push_back(loop.state().fb_target);
    }
    return st;
  }
};

TEST(ControllerParameters, ValuesAreCheckedAgainstTheirBoundsAndEachOther) {
  Tunables now;
  now.velocity_limit = 0.5;
  now.ramp_velocity = 0.005;
  const ParamSpec& gain = spec(ParamId::feedback_gain_scale);
  EXPECT_EQ(check_value(gain, 0.5, now), "");
  EXPECT_EQ(check_value(gain, 0.0, now), "");
  EXPECT_EQ(check_value(gain, 1.5, now), "controller.feedback_gain_scale: value 1.5 1 outside its bounds [0, 1]");
  EXPECT_NE(check_value(gain, std::numeric_limits<double>::quiet_NaN(), now).find("not a finite number"),
            std::string::npos);
  const ParamSpec& vlim = spec(ParamId::velocity_limit);
  EXPECT_NE(check_value(vlim, 0.0, now).find("outside its bounds (0, 10]"), std::string::npos);
  EXPECT_NE(check_value(vlim, 0.001, now).find("below controller.ramp_velocity 0.005 m/s"), std::string::npos);
  EXPECT_NE(check_value(spec(ParamId::ramp_velocity), 0.6, now).find("above controller.velocity_limit 0.5"),
            std::string::npos);
  EXPECT_NE(check_value(spec(ParamId::feedforward), 0.5, now).find("neither 1 (on) nor 0 (off)"), std::string::npos);
  EXPECT_EQ(find_param("controller.velocity_limit"), &vlim);
  EXPECT_EQ(find_param("controller.nope"), nullptr);
}

TEST(ControllerParameters, SmoothValueIsContinuousAndEndsOnItsGoal) {
  SmoothValue v(1.0);
  v.change_to(0.0, 100);
  double last = 1.0, max_step = 0.0;
  for (int i = 0; i < 100; ++i) {
    const double x = v.next();
    max_step = std::max(max_step, std::abs(x - last));
    last = x;
  }
  EXPECT_EQ(last, 0.0);
  EXPECT_TRUE(v.settled());
  EXPECT_LE(max_step, 1.5 / 100 + 1e-12);  // smoothstep's peak slope: 1.5 / duration
}

TEST(ControllerParameters, TheStateDecidesWhenAChangeMayApply) {
  ControllerLoop loop(params(), std::make_unique<kinematics::AxisKinematics>(), Compensator(), Feedback());
  ParamApplied a;
  // Not offered: no feedback, no compensator in this loop.
  EXPECT_EQ(loop.change({ParamId::feedback_gain_scale, 0.5}, a), Refusal::not_offered);
  EXPECT_EQ(loop.change({ParamId::feedforward, 0.0}, a), Refusal::not_offered);
  // Before the start: at rest, a raise is allowed.
  EXPECT_EQ(loop.change({ParamId::velocity_limit, 0.6}, a), Refusal::none);
  EXPECT_EQ(a.old_value, 0.5);
  EXPECT_EQ(a.new_value, 0.6);
  EXPECT_EQ(loop.tunables().velocity_limit, 0.6);
  Rig rig(loop);
  rig.start();
  for (int i = 0; i < 300; ++i) rig.tick();
  // Running: lowered yes, raised no, and never below an actuator's speed now.
  EXPECT_EQ(loop.change({ParamId::velocity_limit, 0.7}, a), Refusal::raise_not_at_rest);
  EXPECT_EQ(loop.change({ParamId::velocity_limit, 0.4}, a), Refusal::none);
  EXPECT_EQ(loop.change({ParamId::velocity_limit, 0.01}, a), Refusal::below_speed);
  EXPECT_EQ(a.index, 0);
  EXPECT_GT(a.speed, 0.01);
  EXPECT_EQ(loop.change({ParamId::target_late_hold, 0.05}, a), Refusal::none);
  EXPECT_EQ(loop.state().max_held_ticks, 205);
  // Held at rest: raised again.
  ASSERT_TRUE(loop.control(Input::hold).accepted);
  for (int i = 0; i < 100000 && !loop.at_rest_on_path(); ++i) rig.tick();
  ASSERT_TRUE(loop.at_rest_on_path());
  EXPECT_EQ(loop.change({ParamId::velocity_limit, 0.8}, a), Refusal::none);
  ASSERT_TRUE(loop.control(Input::abort).accepted);
  Status st = Status::ok;
  for (int i = 0; i < 100000 && st != Status::halted; ++i) st = rig.tick();
  ASSERT_EQ(st, Status::halted);
  EXPECT_EQ(loop.change({ParamId::ramp_velocity, 0.004}, a), Refusal::ramping);
  for (int i = 0; i < 1000000 && st != Status::at_rest; ++i) st = rig.tick();
  EXPECT_EQ(loop.change({ParamId::ramp_velocity, 0.004}, a), Refusal::over);
}

TEST(ControllerParameters, AGainChangeWhileRunningIsRampedWithoutAStepInTheCommand) {
  // Two identical runs; in one the gain scale goes from 1 to 0 at tick `at`.
  ControllerLoop loop(params(), std::make_unique<kinematics::AxisKinematics>(), Compensator(), feedback());
  ControllerLoop twin(params(), std::make_unique<kinematics::AxisKinematics>(), Compensator(), feedback());
  Rig rig(loop), same(twin);
  rig.start();
  same.start();
  for (int i = 0; i < 4096; ++i) {
    ASSERT_EQ(rig.tick(), Status::ok);
    ASSERT_EQ(same.tick(), Status::ok);
  }
  const std::size_t at = rig.commands.size();
  // What the feedback adds to the command there: an unramped change would
  // put all of it into one tick.
  const double u = rig.commands[at - 1][0] - rig.targets[at - 1][0];
  ASSERT_GT(std::abs(u), 1e-5);
  ParamApplied a;
  ASSERT_EQ(loop.change({ParamId::feedback_gain_scale, 0.0}, a), Refusal::none);
  EXPECT_EQ(a.old_value, 1.0);
  EXPECT_EQ(a.new_value, 0.0);
  EXPECT_EQ(a.tick, loop.state().tick);
  const auto ramp = static_cast<std::size_t>(kParamRampS * kControlHz);
  for (std::size_t i = 0; i < ramp + 100; ++i) {
    ASSERT_EQ(rig.tick(), Status::ok);
    ASSERT_EQ(same.tick(), Status::ok);
  }
  // The change's part of the command (the runs' difference) per tick: the
  // ramp's own share is 1.5 / 2048 of u at most, the closed loop's answer
  // to it adds a little; an unramped change would be all of u in one tick.
  double max_step = 0.0;
  for (std::size_t k = at; k < rig.commands.size(); ++k) {
    const double d1 = rig.commands[k][0] - same.commands[k][0];
    const double d0 = rig.commands[k - 1][0] - same.commands[k - 1][0];
    max_step = std::max(max_step, std::abs(d1 - d0));
  }
  EXPECT_GT(max_step, 0.0);
  EXPECT_LE(max_step, std::abs(u) / 50.0);
  // At gain 0 the command is the target itself.
  EXPECT_EQ(rig.commands.back()[0], rig.targets.back()[0]);
}

}  // namespace
}  // namespace marths::controller
