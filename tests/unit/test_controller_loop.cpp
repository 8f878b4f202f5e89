// The controller's tick as a block (ControllerLoop): targets and DAQ scans
// in, Restoring and commands out, against an emulated plant that follows the
// command exactly one tick later (the lockstep pairing). No DDS, no clock.
#include "services/controller/controller_loop.hpp"
#include "tests/unit/controller_loop_params.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"

namespace marths::controller {
namespace {

constexpr std::uint64_t kHash = 0x1234abcd;
constexpr double kControlHz = 4096.0, kSimHz = 1024.0;
constexpr double kDt = 1.0 / kControlHz;

LoopParams params(bool lockstep = true) {
  return test_fixtures::small_box_loop_params(kHash, lockstep);
}

ControllerLoop make(const LoopParams& p, std::unique_ptr<kinematics::Kinematics> kin = nullptr) {
  if (!kin) kin = std::make_unique<kinematics::AxisKinematics>();
  return ControllerLoop(p, std::move(kin), Compensator(), Feedback());
}

// A sine in x (and a smaller one in ry), with its v and a.
TargetSample sine(std::uint64_t k, std::uint64_t last_step, double amplitude = 0.01) {
  const double w = 2.0 * std::numbers::pi * 2.0, t = static_cast<double>(k) / kSimHz;
  TargetSample s;
  s.target.step = k;
  s.target.x[0] = amplitude * std::sin(w * t);
  s.target.v[0] = amplitude * w * std::cos(w * t);
  s.target.a[0] = -amplitude * w * w * std::sin(w * t);
  s.target.x[4] = 0.1 * s.target.x[0];
  s.last_step = last_step;
  s.t = t;
  s.test_hash = kHash;
  return s;
}

// An emulated test: numsub answers Restoring(k) with Target(k+1) at once;
// the plant is at the last command when it is scanned (ext: the pose through
// the kinematics, force: a spring on each actuator).
struct Rig {
  explicit Rig(ControllerLoop& l, const lbcb::LbcbKinematics* b = nullptr) : loop(l), box(b) {}
  ControllerLoop& loop;
  const lbcb::LbcbKinematics* box;  // the strokes -> pose -> string pots; none: identity
  std::uint64_t last_step = 100;
  double amplitude = 0.01;
  bool numsub_answers = true;
  Vec6 stroke{};
  std::uint64_t command_tick = 0, scan_tick = 0;
  std::vector<TickOutputs> restorings, commands;

  TargetSample target(std::uint64_t k) { return sine(k, last_step, amplitude); }

  DaqScan scan() {
    DaqScan s;
    s.tick = ++scan_tick;
    s.command_tick = command_tick;
    s.test_hash = kHash;
    s.stroke = stroke;
    for (int i = 0; i < 6; ++i) s.force[i] = 1e5 * stroke[i];
    if (box) {
      Vec6 pose{};
      EXPECT_TRUE(box->forward_actuators(stroke, pose));
      box->sensor_inverse(pose, s.ext);
    } else {
      s.ext = stroke;
    }
    return s;
  }

  void start() {
    ASSERT_TRUE(loop.apply(Input::peers_ready).accepted);
    ASSERT_TRUE(loop.apply(Input::start).accepted);
    ASSERT_EQ(loop.offer_target(target(0)), Accept::ok);
    loop.commit_targets();
    ASSERT_TRUE(loop.has_target(0));
    loop.begin();
  }

  Status tick() { return tick(scan()); }

  Status tick(const DaqScan& scan) {
    TickOutputs out;
    Status st = loop.read(scan, out);
    if (out.restoring) {
      restorings.push_back(out);
      if (numsub_answers && out.restoring_step < last_step) {
        EXPECT_EQ(loop.offer_target(target(out.restoring_step + 1)), Accept::ok);
      }
    }
    if (st == Status::next) {
      loop.commit_targets();
      st = loop.update(out);
      if (st == Status::need_target) return st;
    }
    if (out.command) {
      stroke = out.stroke_cmd;
      command_tick = out.command_tick;
      commands.push_back(out);
    }
    return st;
  }

  // Ticks until the loop stops (at rest) or max ticks; returns the count.
  int run(int max) {
    int i = 0;
    for (; i < max; ++i) {
      if (tick() == Status::at_rest) break;
    }
    return i;
  }
};

void expect_near(const Vec6& a, const Vec6& b, double tol, const std::string& what) {
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(a[i], b[i], tol) << what << " [" << i << "]";
}

TEST(ControllerLoop, FollowsTheTargetThroughTheChainAndMeasuresEachStep) {
  ControllerLoop loop = make(params());
  Rig rig(loop);
  rig.last_step = 40;
  rig.start();
  rig.run(10000);
  EXPECT_EQ(loop.stop(), Stop::done);
  EXPECT_EQ(loop.phase(), Phase::done);
  // Restoring(k) measures the command that reached x_target(k), for every step.
  ASSERT_EQ(rig.restorings.size(), 41u);
  for (std::uint64_t k = 0; k <= 40; ++k) {
    const TickOutputs& r = rig.restorings[k];
    EXPECT_EQ(r.restoring_step, k);
    expect_near(r.x_meas, rig.target(k).target.x, 1e-15, "x_meas(" + std::to_string(k) + ")");
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(r.r_meas[i], 1e5 * rig.target(k).target.x[i], 1e-12);
  }
  // Commands: tick k N + j, linearly from x_k to x_{k+1}, then the ramp.
  ASSERT_GE(rig.commands.size(), 160u);
  for (std::uint64_t i = 1; i <= 160; ++i) {
    const TickOutputs& c = rig.commands[i - 1];
    EXPECT_EQ(c.command_tick, i);
    const std::uint64_t k = (i - 1) / 4, j = (i - 1) % 4 + 1;
    const double x0 = rig.target(k).target.x[0], x1 = rig.target(k + 1).target.x[0];
    EXPECT_NEAR(c.stroke_cmd[0], x0 + static_cast<double>(j) / 4.0 * (x1 - x0), 1e-15) << "tick " << i;
  }
  EXPECT_EQ(rig.commands.back().stroke_cmd, Vec6{});
  EXPECT_EQ(loop.state().late_targets, 0u);
}

TEST(ControllerLoop, MeasuresThePoseByForwardKinematicsAndTheForceByJTransposeF) {
  const lbcb::Geometry g = lbcb::load_pin_file(std::string(MARTHS_DATA_DIR) + "/lbcb/small_lbcb_pin_positions_in.txt");
  auto owned = std::make_unique<lbcb::LbcbKinematics>(g, lbcb::string_pots_along_axes(g, 0.5));
  const lbcb::LbcbKinematics& kin = *owned;
  ControllerLoop loop = make(params(), std::move(owned));
  Rig rig(loop, &kin);
  rig.last_step = 30;
  rig.start();
  rig.run(10000);
  EXPECT_EQ(loop.stop(), Stop::done);
  ASSERT_EQ(rig.restorings.size(), 31u);
  for (std::uint64_t k = 0; k <= 30; ++k) {
    const TickOutputs& r = rig.restorings[k];
    const Vec6 x = rig.target(k).target.x;
    expect_near(r.x_meas, x, 1e-9, "x_meas(" + std::to_string(k) + ")");
    Vec6 strokes{}, f{}, r_expected{};
    kin.inverse(x, strokes);
    for (int i = 0; i < 6; ++i) f[i] = 1e5 * strokes[i];
    kin.force(r.x_meas, f, r_expected);
    expect_near(r.r_meas, r_expected, 1e-6, "r_meas(" + std::to_string(k) + ")");
  }
}

TEST(ControllerLoop, LockstepWaitsForTheTargetInsteadOfPredicting) {
  ControllerLoop loop = make(params());
  Rig rig(loop);
  rig.numsub_answers = false;
  rig.start();
  EXPECT_EQ(rig.tick(), Status::need_target);  // Restoring(0) out, no Target(1)
  ASSERT_EQ(rig.restorings.size(), 1u);
  EXPECT_TRUE(rig.commands.empty());
  ASSERT_EQ(loop.offer_target(rig.target(1)), Accept::ok);
  loop.commit_targets();
  TickOutputs out;
  EXPECT_EQ(loop.update_waited(out), Status::ok);
  ASSERT_TRUE(out.command);
  EXPECT_EQ(out.command_tick, 1u);
  EXPECT_DOUBLE_EQ(out.stroke_cmd[0], 0.25 * rig.target(1).target.x[0]);
}

// The command's per-tick speed and acceleration over a span of commands.
struct Motion {
  double v_max = 0.0, a_max = 0.0;
};
Motion motion(const std::vector<TickOutputs>& c, std::size_t from, std::size_t to) {
  Motion m;
  for (std::size_t i = from + 1; i < to; ++i) {
    for (int d = 0; d < 6; ++d) {
      const double v = (c[i].stroke_cmd[d] - c[i - 1].stroke_cmd[d]) / kDt;
      m.v_max = std::max(m.v_max, std::abs(v));
      if (i >= from + 2) {
        const double a = (c[i].stroke_cmd[d] - 2.0 * c[i - 1].stroke_cmd[d] + c[i - 2].stroke_cmd[d]) / (kDt * kDt);
        m.a_max = std::max(m.a_max, std::abs(a));
      }
    }
  }
  return m;
}

TEST(ControllerLoop, PoseLimitTripsWithTheOffendingValueThenFreezesAndRampsWithinBounds) {
  LoopParams p = params();
  p.pose_limit[0] = 0.008;  // the sine's 0.01 m amplitude passes it
  ControllerLoop loop = make(p);
  Rig rig(loop);
  rig.start();
  Status st = Status::ok;
  for (int i = 0; i < 10000 && st != Status::halted; ++i) st = rig.tick();
  ASSERT_EQ(st, Status::halted);
  EXPECT_EQ(loop.stop(), Stop::pose_limit);
  EXPECT_EQ(loop.phase(), Phase::ramp_down);
  const HaltSnapshot& h = loop.state().halt;
  EXPECT_EQ(h.index, 0);
  EXPECT_GT(h.x_cmd[0], 0.008);
  EXPECT_LT(h.x_cmd[0], 0.0081);
  const Vec6 last = rig.commands.back().stroke_cmd;
  EXPECT_LE(last[0], 0.008);  // the command past the limit was never sent
  const std::size_t ramp_from = rig.commands.size();
  rig.run(100000);
  EXPECT_EQ(loop.phase(), Phase::aborted);
  EXPECT_EQ(loop.stop(), Stop::pose_limit);
  ASSERT_GT(rig.commands.size(), ramp_from + 10);
  // A freeze at the limit first (never on towards it), then the ramp.
  const int hold_ticks = static_cast<int>(std::ceil(p.ramp_hold_s / kDt));
  for (int i = 0; i < hold_ticks; ++i)
    EXPECT_EQ(rig.commands[ramp_from + static_cast<std::size_t>(i)].stroke_cmd, last) << "hold tick " << i;
  std::vector<TickOutputs> ramp(rig.commands.begin() + static_cast<long>(ramp_from) - 1, rig.commands.end());
  const Motion m = motion(ramp, 0, ramp.size());
  EXPECT_LE(m.v_max, p.ramp_velocity * (1.0 + 1e-9));
  EXPECT_LE(m.a_max, p.ramp_acceleration * (1.0 + 1e-6));
  EXPECT_EQ(rig.commands.back().stroke_cmd, Vec6{});
  EXPECT_EQ(loop.state().ramp_ticks, rig.commands.size() - ramp_from);
}

TEST(ControllerLoop, StrokeLimitTripsOnTheActuatorPastIt) {
  LoopParams p = params();
  p.stroke_limit[4] = 0.0005;  // ry is 0.1 x: 1 mm at the crest
  ControllerLoop loop = make(p);
  Rig rig(loop);
  rig.start();
  rig.run(100000);
  EXPECT_EQ(loop.stop(), Stop::stroke_limit);
  const HaltSnapshot& h = loop.state().halt;
  EXPECT_EQ(h.index, 4);
  EXPECT_GT(h.strokes[4], 0.0005);
  for (const TickOutputs& c : rig.commands) EXPECT_LE(std::abs(c.stroke_cmd[4]), 0.0005);
}

TEST(ControllerLoop, VelocityLimitTripsWithTheSpeedItWouldHaveHad) {
  LoopParams p = params();
  p.velocity_limit = 0.2;
  p.ramp_velocity = 0.005;
  ControllerLoop loop = make(p);
  Rig rig(loop);
  rig.amplitude = 0.02;  // 2 pi 2 Hz 0.02 m = 0.25 m/s at the zero crossing
  rig.start();
  rig.run(100000);
  EXPECT_EQ(loop.stop(), Stop::velocity_limit);
  const HaltSnapshot& h = loop.state().halt;
  EXPECT_EQ(h.index, 0);
  EXPECT_GT(h.velocity, 0.2);
  EXPECT_LT(h.velocity, 0.26);
  const Motion m = motion(rig.commands, 0, rig.commands.size());
  EXPECT_LE(m.v_max, 0.2);
  EXPECT_EQ(loop.phase(), Phase::aborted);
}

TEST(ControllerLoop, EndOfRecordStopsAlongTheMotionThenRampsToRest) {
  LoopParams p = params();
  ControllerLoop loop = make(p);
  Rig rig(loop);
  rig.last_step = 110;  // ends near a crest of the 2 Hz sine, moving
  rig.start();
  Status st = Status::ok;
  while (st != Status::halted) st = rig.tick();
  EXPECT_EQ(loop.stop(), Stop::done);
  const std::size_t halt_at = rig.commands.size();
  const double v0 = (rig.commands[halt_at - 1].stroke_cmd[0] - rig.commands[halt_at - 2].stroke_cmd[0]) / kDt;
  ASSERT_GT(std::abs(v0), 0.01);
  rig.run(100000);
  EXPECT_EQ(loop.phase(), Phase::done);
  const Motion stop = motion(rig.commands, halt_at - 2, rig.commands.size());
  EXPECT_LE(stop.v_max, std::max(std::abs(v0), p.ramp_velocity) * (1.0 + 1e-9));
  EXPECT_EQ(rig.commands.back().stroke_cmd, Vec6{});
}

TEST(ControllerLoop, HoldResumeAndAbort) {
  ControllerLoop loop = make(params());
  Rig rig(loop);
  rig.last_step = 100000;
  rig.start();
  for (int i = 0; i < 200; ++i) rig.tick();
  const Motion running = motion(rig.commands, 0, rig.commands.size());

  Transition tr = loop.control(Input::hold);
  ASSERT_TRUE(tr.accepted);
  EXPECT_EQ(tr.action, Action::slow_to_rest);
  EXPECT_EQ(loop.phase(), Phase::held);
  EXPECT_EQ(loop.state().hold_step, loop.state().k);
  tr = loop.control(Input::hold);
  EXPECT_FALSE(tr.accepted);
  EXPECT_STREQ(tr.refusal, "already held");
  const std::size_t held_from = rig.commands.size();
  int i = 0;
  while (!loop.at_rest_on_path() && i++ < 100000) rig.tick();
  ASSERT_TRUE(loop.at_rest_on_path());
  const std::uint64_t k_held = loop.state().k;
  const Vec6 rest = rig.commands.back().stroke_cmd;
  for (int t = 0; t < 100; ++t) rig.tick();
  EXPECT_EQ(loop.state().k, k_held);  // numsub waits: no new step
  EXPECT_EQ(rig.commands.back().stroke_cmd, rest);
  // Slowed along the path: never faster than running, no jump.
  EXPECT_LE(motion(rig.commands, held_from - 2, rig.commands.size()).v_max, running.v_max * (1.0 + 1e-9));

  tr = loop.control(Input::resume);
  ASSERT_TRUE(tr.accepted);
  EXPECT_EQ(tr.action, Action::speed_up);
  EXPECT_EQ(loop.phase(), Phase::running);
  const std::size_t resumed_from = rig.commands.size();
  for (int t = 0; t < 4000; ++t) rig.tick();
  EXPECT_GT(loop.state().k, k_held + 100);
  EXPECT_LE(motion(rig.commands, resumed_from - 2, rig.commands.size()).v_max, running.v_max * 1.01);

  tr = loop.control(Input::abort);
  ASSERT_TRUE(tr.accepted);
  EXPECT_EQ(tr.action, Action::ramp_to_rest);
  EXPECT_EQ(loop.phase(), Phase::ramp_down);
  EXPECT_FALSE(loop.halted());  // slowing along the path first
  Status st = Status::ok;
  for (int t = 0; t < 100000 && st != Status::halted; ++t) st = rig.tick();
  ASSERT_EQ(st, Status::halted);
  EXPECT_EQ(loop.stop(), Stop::aborted);
  tr = loop.control(Input::resume);  // once stopping, nothing more is taken
  EXPECT_FALSE(tr.accepted);
  EXPECT_EQ(tr.refusal, nullptr);
  rig.run(100000);
  EXPECT_EQ(loop.phase(), Phase::aborted);
  EXPECT_EQ(rig.commands.back().stroke_cmd, Vec6{});
}

TEST(ControllerLoop, RefusesANonFiniteTargetAndStops) {
  ControllerLoop loop = make(params());
  Rig rig(loop);
  rig.numsub_answers = false;
  rig.start();
  TargetSample bad = rig.target(1);
  bad.target.v[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(loop.offer_target(bad), Accept::non_finite);
  EXPECT_FALSE(loop.has_target(1));
  EXPECT_EQ(loop.state().non_finite_targets, 1u);
  EXPECT_EQ(rig.tick(), Status::halted);
  EXPECT_EQ(loop.stop(), Stop::non_finite_input);
  EXPECT_STREQ(loop.state().refused.topic, "Target");
  EXPECT_EQ(loop.state().refused.step, 1u);
  rig.run(100000);
  for (const TickOutputs& c : rig.commands)
    for (double s : c.stroke_cmd) EXPECT_TRUE(std::isfinite(s));
  EXPECT_EQ(loop.phase(), Phase::aborted);
}

TEST(ControllerLoop, RefusesANonFiniteOrForeignScan) {
  for (const bool foreign : {false, true}) {
    ControllerLoop loop = make(params());
    Rig rig(loop);
    rig.start();
    for (int i = 0; i < 20; ++i) rig.tick();
    DaqScan s = rig.scan();
    if (foreign) {
      s.test_hash = 0xbad;
    } else {
      s.force[2] = std::numeric_limits<double>::infinity();
    }
    EXPECT_EQ(loop.check_scan(s), foreign ? Accept::foreign : Accept::non_finite);
    EXPECT_EQ(rig.tick(), Status::halted) << foreign;
    EXPECT_EQ(loop.stop(), foreign ? Stop::foreign_sample : Stop::non_finite_input);
    EXPECT_STREQ(loop.state().refused.topic, "DaqSample");
    if (foreign) {
      EXPECT_EQ(loop.state().refused.hash, 0xbadu);
    } else {
      EXPECT_EQ(loop.state().refused.step, s.tick);
    }
  }
}

TEST(ControllerLoop, RefusesAForeignTarget) {
  ControllerLoop loop = make(params());
  Rig rig(loop);
  rig.numsub_answers = false;
  rig.start();
  TargetSample t = rig.target(1);
  t.test_hash = 0xf00;
  t.last_step = 0;  // not even this is used
  EXPECT_EQ(loop.offer_target(t), Accept::foreign);
  EXPECT_EQ(loop.state().n_steps, 100u);
  EXPECT_EQ(rig.tick(), Status::halted);
  EXPECT_EQ(loop.stop(), Stop::foreign_sample);
  EXPECT_EQ(loop.state().refused.hash, 0xf00u);
}

TEST(ControllerLoop, LateTargetsSlowTheTestThenHoldItOnlyAfterTheBound) {
  LoopParams p = params(false);
  p.ticks_per_step = 8;
  p.control_rate_hz = 8192.0;
  p.max_held_ticks = 100;
  PacerParams pp;
  pp.dt = 1.0 / p.control_rate_hz;
  pp.ticks_per_step = 8;
  pp.slow_at = 1.0;
  pp.change_time = 1.0 / kSimHz / 1.833;
  p.pacer = pp;
  ControllerLoop loop = make(p);
  Rig rig(loop);
  rig.last_step = 100000;
  rig.start();
  for (int i = 0; i < 400; ++i) rig.tick();
  EXPECT_EQ(loop.state().pacer->stats().events, 0u);
  // numsub pauses: the test slows to rest on the predicted path, no jump...
  rig.numsub_answers = false;
  const std::uint64_t k = loop.state().k;
  Status st = Status::ok;
  int ticks = 0;
  for (; ticks < 10000 && st != Status::halted; ++ticks) st = rig.tick();
  ASSERT_EQ(st, Status::halted);
  EXPECT_EQ(loop.stop(), Stop::late_hold);
  EXPECT_GE(loop.state().pacer->stats().events, 1u);
  EXPECT_EQ(loop.state().slow_first_step, k);  // Restoring(k) went unanswered
  EXPECT_EQ(loop.state().halt.held_ticks, 101);
  EXPECT_EQ(loop.state().halt.k, k);
  EXPECT_GE(loop.state().late_targets, 1u);
}

TEST(ControllerLoop, ALateTargetThatComesResumesTheTest) {
  LoopParams p = params(false);
  p.ticks_per_step = 8;
  p.control_rate_hz = 8192.0;
  p.max_held_ticks = 1000;
  PacerParams pp;
  pp.dt = 1.0 / p.control_rate_hz;
  pp.ticks_per_step = 8;
  pp.change_time = 1.0 / kSimHz / 1.833;
  p.pacer = pp;
  ControllerLoop loop = make(p);
  Rig rig(loop);
  rig.last_step = 100000;
  rig.start();
  for (int i = 0; i < 400; ++i) rig.tick();
  rig.numsub_answers = false;
  for (int i = 0; i < 200; ++i) ASSERT_NE(rig.tick(), Status::halted);
  EXPECT_TRUE(loop.state().pacer->stopped());
  ASSERT_EQ(loop.offer_target(rig.target(loop.state().k + 1)), Accept::ok);
  rig.numsub_answers = true;
  const std::uint64_t k = loop.state().k;
  for (int i = 0; i < 400; ++i) ASSERT_NE(rig.tick(), Status::halted);
  EXPECT_GT(loop.state().k, k + 20);
  EXPECT_EQ(loop.state().pacer->stats().events, 1u);
  EXPECT_EQ(loop.stop(), Stop::none);
}

TEST(ControllerLoop, AHaltFromOutsideKeepsTheFirstReason) {
  ControllerLoop loop = make(params());
  Rig rig(loop);
  rig.start();
  for (int i = 0; i < 50; ++i) rig.tick();
  EXPECT_EQ(loop.halt(Stop::peer_lost), Status::halted);
  EXPECT_EQ(loop.halt(Stop::pose_limit, 1), Status::halted);
  EXPECT_EQ(loop.stop(), Stop::peer_lost);
  EXPECT_EQ(loop.phase(), Phase::ramp_down);
  rig.run(100000);
  EXPECT_EQ(loop.phase(), Phase::aborted);
}

TEST(ControllerLoop, BeforeTheStartTheMachineTakesPeersAndStart) {
  ControllerLoop loop = make(params());
  EXPECT_FALSE(loop.apply(Input::start).accepted);
  EXPECT_TRUE(loop.apply(Input::peers_ready).accepted);
  EXPECT_EQ(loop.phase(), Phase::armed);
  EXPECT_TRUE(loop.apply(Input::start).accepted);
  EXPECT_EQ(loop.phase(), Phase::running);
}

TEST(ControllerLoop, ConfigurationNamesTheOffendingValue) {
  const auto message = [](LoopParams p) {
    try {
      make(p);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  LoopParams p = params();
  p.ramp_velocity = 0.6;
  EXPECT_NE(message(p).find("ramp_velocity 0.6 m/s is above velocity_limit 0.5"), std::string::npos) << message(p);
  p = params();
  p.stroke_limit[3] = -1.0;
  EXPECT_NE(message(p).find("stroke_limit[3] -1"), std::string::npos) << message(p);
  p = params();
  p.control_rate_hz = 0.0;
  EXPECT_NE(message(p).find("control_rate_hz 0"), std::string::npos) << message(p);
}

}  // namespace
}  // namespace marths::controller
