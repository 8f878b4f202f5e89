// The test's state machine, every transition alone, and the time rate of a
// hold against its velocity and acceleration bounds.
#include "services/controller/test_state_machine.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace marths::controller {
namespace {

Transition on(Phase p, Input in, bool record_ended = false) { return transition({p, record_ended}, in); }

TEST(TestStateMachine, NominalPathToDone) {
  MachineState s;
  for (auto [in, expect] : std::vector<std::pair<Input, Phase>>{{Input::peers_ready, Phase::armed},
                                                                 {Input::start, Phase::running},
                                                                 {Input::hold, Phase::held},
                                                                 {Input::resume, Phase::running},
                                                                 {Input::end_of_record, Phase::ramp_down},
                                                                 {Input::at_rest, Phase::done}}) {
    const Transition t = transition(s, in);
    ASSERT_TRUE(t.accepted) << to_string(in) << " in " << to_string(s.phase) << ": " << t.refusal;
    EXPECT_EQ(t.next.phase, expect) << to_string(in);
    s = t.next;
  }
}

TEST(TestStateMachine, ActionsOfEachTransition) {
  EXPECT_EQ(on(Phase::idle, Input::peers_ready).action, Action::arm);
  EXPECT_EQ(on(Phase::armed, Input::start).action, Action::run);
  EXPECT_EQ(on(Phase::running, Input::hold).action, Action::slow_to_rest);
  EXPECT_EQ(on(Phase::held, Input::resume).action, Action::speed_up);
  EXPECT_EQ(on(Phase::running, Input::abort).action, Action::ramp_to_rest);
  EXPECT_EQ(on(Phase::held, Input::abort).action, Action::ramp_to_rest);
  EXPECT_EQ(on(Phase::ramp_down, Input::at_rest).action, Action::finish);
}

TEST(TestStateMachine, FaultsEndInAbortedFromEveryMovingPhase) {
  for (Input in : {Input::abort, Input::interlock, Input::peer_lost}) {
    for (Phase p : {Phase::running, Phase::held}) {
      const Transition t = on(p, in);
      EXPECT_TRUE(t.accepted) << to_string(in) << " in " << to_string(p);
      EXPECT_EQ(t.next.phase, Phase::ramp_down);
      EXPECT_EQ(on(t.next.phase, Input::at_rest).next.phase, Phase::aborted);
    }
    // Before the start nothing has moved: straight to aborted.
    EXPECT_EQ(on(Phase::idle, in).next.phase, Phase::aborted);
    EXPECT_EQ(on(Phase::armed, in).next.phase, Phase::aborted);
    EXPECT_EQ(on(Phase::armed, in).action, Action::finish);
  }
}

TEST(TestStateMachine, AFaultDuringTheFinalRampKeepsItsOutcome) {
  // The ramp after the record is already going to rest; an abort then is
  // refused (nothing to add) and the test still ends in done.
  const Transition t = on(Phase::ramp_down, Input::abort, true);
  EXPECT_FALSE(t.accepted);
  EXPECT_EQ(t.next.phase, Phase::ramp_down);
  EXPECT_EQ(transition(t.next, Input::at_rest).next.phase, Phase::done);
  // A ramp after an abort ends in aborted.
  EXPECT_EQ(on(Phase::ramp_down, Input::at_rest, false).next.phase, Phase::aborted);
}

TEST(TestStateMachine, RefusalsKeepThePhaseAndSayWhy) {
  struct Case {
    Phase p;
    Input in;
  };
  for (Case c : {Case{Phase::idle, Input::start}, Case{Phase::running, Input::start},
                 Case{Phase::running, Input::resume}, Case{Phase::held, Input::hold},
                 Case{Phase::armed, Input::hold}, Case{Phase::held, Input::end_of_record},
                 Case{Phase::running, Input::at_rest}, Case{Phase::armed, Input::peers_ready},
                 Case{Phase::done, Input::start}, Case{Phase::aborted, Input::resume},
                 Case{Phase::done, Input::abort}}) {
    const Transition t = on(c.p, c.in);
    EXPECT_FALSE(t.accepted) << to_string(c.in) << " in " << to_string(c.p);
    EXPECT_EQ(t.next.phase, c.p);
    EXPECT_EQ(t.action, Action::none);
    ASSERT_NE(t.refusal, nullptr);
    EXPECT_GT(std::string(t.refusal).size(), 5u);
  }
  EXPECT_NE(std::string(on(Phase::idle, Input::start).refusal).find("not armed"), std::string::npos);
}

TEST(TestStateMachine, EveryPhaseAndInputHasAnAnswer) {
  for (int p = 0; p <= static_cast<int>(Phase::aborted); ++p) {
    for (int i = 0; i <= static_cast<int>(Input::at_rest); ++i) {
      const Transition t = on(static_cast<Phase>(p), static_cast<Input>(i));
      EXPECT_EQ(t.accepted, t.refusal == nullptr);
      if (is_final(static_cast<Phase>(p))) {
        EXPECT_FALSE(t.accepted);
      }
    }
  }
}

// A hold along a sine path: the command x(tau) = A sin(w tau), where the
// test's time tau advances by rate * dt per tick. The command's velocity
// and acceleration (finite differences of the commands) stay within the
// bounds of the class comment, and the command comes to rest on the path.
TEST(TimeRate, HoldAndResumeAlongAPathWithinBounds) {
  const double dt = 1.0 / 4096, A = 0.01, w = 2 * M_PI * 1.0, T = 0.5;
  TimeRate rate;
  double tau = 0.0;
  std::vector<double> x;
  auto run = [&](int ticks) {
    for (int i = 0; i < ticks; ++i) {
      tau += rate.next() * dt;
      x.push_back(A * std::sin(w * tau));
    }
  };
  run(2048);
  rate.change_to(0.0, T, dt);
  run(static_cast<int>(T / dt) + 500);
  EXPECT_TRUE(rate.settled());
  EXPECT_DOUBLE_EQ(rate.rate(), 0.0);
  const double held = x.back();
  run(1000);
  EXPECT_EQ(x.back(), held) << "held: the command stays where it came to rest";
  rate.change_to(1.0, T, dt);
  run(static_cast<int>(T / dt) + 2048);
  EXPECT_DOUBLE_EQ(rate.rate(), 1.0);

  const double v_path = A * w, a_path = A * w * w;
  double v_max = 0, a_max = 0;
  for (std::size_t i = 2; i < x.size(); ++i) {
    v_max = std::max(v_max, std::abs(x[i] - x[i - 1]) / dt);
    a_max = std::max(a_max, std::abs(x[i] - 2 * x[i - 1] + x[i - 2]) / (dt * dt));
  }
  EXPECT_LE(v_max, v_path * (1 + 1e-6));
  EXPECT_LE(a_max, a_path + 1.5 / T * v_path + 1e-6);
}

TEST(TimeRate, ZeroDurationIsOneTick) {
  TimeRate rate;
  rate.change_to(0.0, 0.0, 1e-3);
  EXPECT_DOUBLE_EQ(rate.next(), 0.0);
  EXPECT_TRUE(rate.settled());
}

}  // namespace
}  // namespace marths::controller
