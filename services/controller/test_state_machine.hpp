// The test's state machine (TestControl in, TestState out), as a pure
// function of the phase and one input, so that every transition is tested
// alone (tests/unit/test_test_state_machine.cpp). The controller owns it: it
// is the service that can bring the actuators to rest.
//
//   idle --peers_ready--> armed --start--> running <--hold/resume--> held
//   running | held --abort, interlock, peer_lost--> ramp_down --at_rest--> aborted
//   running --end_of_record--> ramp_down --at_rest--> done
//   idle | armed --abort, peer_lost--> aborted (nothing has moved)
//
// An input that does not apply in a phase is refused (the phase stays) with
// the reason, e.g. `resume` while running; the node reports it as an Event.
// A fault (interlock, peer_lost) always wins: it applies in every phase in
// which the actuators may still move.
#pragma once

#include <cstdint>

namespace marths::controller {

// Same order as marths_TestPhase in idl/marths.idl (checked in the node).
enum class Phase : std::uint8_t { idle, armed, running, held, ramp_down, done, aborted };

enum class Input : std::uint8_t {
  peers_ready,    // every endpoint matched: the test may be started
  start,          // TestControl START
  hold,           // TestControl HOLD
  resume,         // TestControl RESUME
  abort,          // TestControl ABORT
  interlock,      // a limit, a non-finite value, a sample of another test
  peer_lost,      // liveliness or deadline: a service is gone
  end_of_record,  // the last step was measured
  at_rest,        // the ramp to rest has finished
};

// What the node must do on the transition.
enum class Action : std::uint8_t {
  none,        // refused, or nothing to do
  arm,         // publish ARMED, wait for START
  run,         // start (or continue) the loop
  slow_to_rest,  // bring the test's time rate to 0 along the path (hold)
  speed_up,    // bring the test's time rate back to 1 (resume)
  ramp_to_rest,  // hold where the actuators are, then ramp them to zero
  finish,      // the actuators are at rest: publish the final phase, exit
};

// The machine's whole state: the phase, and whether the ramp under way
// began at the end of the record (it then ends in done, else in aborted).
struct MachineState {
  Phase phase = Phase::idle;
  bool record_ended = false;
};

struct Transition {
  MachineState next;
  Action action;
  bool accepted;
  const char* refusal;  // why an input was refused (nullptr when accepted)
};

constexpr const char* to_string(Phase p) noexcept {
  switch (p) {
    case Phase::idle: return "idle";
    case Phase::armed: return "armed";
    case Phase::running: return "running";
    case Phase::held: return "held";
    case Phase::ramp_down: return "ramp-down";
    case Phase::done: return "done";
    case Phase::aborted: return "aborted";
  }
  return "?";
}

constexpr const char* to_string(Input i) noexcept {
  switch (i) {
    case Input::peers_ready: return "peers_ready";
    case Input::start: return "start";
    case Input::hold: return "hold";
    case Input::resume: return "resume";
    case Input::abort: return "abort";
    case Input::interlock: return "interlock";
    case Input::peer_lost: return "peer_lost";
    case Input::end_of_record: return "end_of_record";
    case Input::at_rest: return "at_rest";
  }
  return "?";
}

// TestControl's command after the start, by the value of marths_TestCommand
// in idl/marths.idl (START 0, HOLD 1, RESUME 2, ABORT 3; checked in the
// node): START is the one the test runs on and gives nothing; any other
// value, known or not, is an operator's input, and one that is not HOLD or
// RESUME is read as ABORT, the side on which nothing moves but to rest.
inline constexpr std::int64_t kCommandStart = 0, kCommandHold = 1, kCommandResume = 2, kCommandAbort = 3;
constexpr bool input_after_start(std::int64_t command, Input& in) noexcept {
  if (command == kCommandStart) return false;
  in = command == kCommandHold ? Input::hold : command == kCommandResume ? Input::resume : Input::abort;
  return true;
}

constexpr bool is_final(Phase p) noexcept { return p == Phase::done || p == Phase::aborted; }

// The transition function. Real-time safe (constexpr, no allocation).
constexpr Transition transition(MachineState s, Input in) noexcept {
  const Phase p = s.phase;
  const auto ok = [&s](Phase n, Action a) { return Transition{{n, s.record_ended}, a, true, nullptr}; };
  const auto refuse = [&s](const char* why) { return Transition{s, Action::none, false, why}; };
  if (is_final(p)) return refuse("the test is over");
  switch (in) {
    case Input::peers_ready:
      return p == Phase::idle ? ok(Phase::armed, Action::arm) : refuse("already armed");
    case Input::start:
      if (p == Phase::armed) return ok(Phase::running, Action::run);
      return refuse(p == Phase::idle ? "not armed: a service has not matched its peers"
                                     : "already started");
    case Input::hold:
      if (p == Phase::running) return ok(Phase::held, Action::slow_to_rest);
      return refuse(p == Phase::held ? "already held" : "only a running test can be held");
    case Input::resume:
      if (p == Phase::held) return ok(Phase::running, Action::speed_up);
      return refuse("only a held test can be resumed");
    case Input::abort:
    case Input::interlock:
    case Input::peer_lost:
      if (p == Phase::idle || p == Phase::armed) return ok(Phase::aborted, Action::finish);
      if (p == Phase::ramp_down) return refuse("already ramping to rest");
      return ok(Phase::ramp_down, Action::ramp_to_rest);
    case Input::end_of_record:
      if (p == Phase::running) return Transition{{Phase::ramp_down, true}, Action::ramp_to_rest, true, nullptr};
      return refuse("the record ends only while running");
    case Input::at_rest:
      if (p == Phase::ramp_down) return ok(s.record_ended ? Phase::done : Phase::aborted, Action::finish);
      return refuse("not ramping");
  }
  return refuse("unknown input");
}

// The rate at which the test's time advances, between 0 (held: the command
// stays where it is on the path) and 1 (running). A hold does not stop the
// actuators where the HOLD arrived, which would be a step in velocity: it
// slows the test's time down, so the command goes on along the same path at
// a speed that falls smoothly to zero (smoothstep in time: continuous
// velocity and acceleration); resume is the same backwards. The command then
// never leaves the path, so a resume has nothing to jump back to.
//   velocity  = rate * path velocity,
//   accel     = rate^2 * path acceleration + rate' * path velocity,
// with |rate'| <= 1.5 / duration.
class TimeRate {
 public:
  // Starts a change towards `to` (0 or 1) over `duration_s`, sampled every dt.
  void change_to(double to, double duration_s, double dt) noexcept {
    from_ = rate_;
    to_ = to;
    steps_ = duration_s > dt ? static_cast<long>(duration_s / dt) : 1;
    i_ = 0;
  }
  // Advances one tick; returns the rate for it.
  double next() noexcept {
    if (i_ < steps_) {
      ++i_;
      const double s = static_cast<double>(i_) / static_cast<double>(steps_);
      rate_ = from_ + (to_ - from_) * s * s * (3.0 - 2.0 * s);
    }
    return rate_;
  }
  double rate() const noexcept { return rate_; }
  bool settled() const noexcept { return i_ >= steps_; }

 private:
  double rate_ = 1.0, from_ = 1.0, to_ = 1.0;
  long steps_ = 0, i_ = 0;
};

}  // namespace marths::controller
