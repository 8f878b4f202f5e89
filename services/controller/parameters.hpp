// The controller's tunable parameters: what an operator may change while the
// test runs (ParameterRequest in, Parameter and ParameterReply out), named by
// their key in the test definition, in SI.
//
//   controller.feedback_gain_scale  0..1   any time, ramped   the LQG's output scale
//   controller.feedback_authority   0..1   any time, ramped   fraction of the design's limit
//   controller.feedforward          0 | 1  at rest, ramped    the compensator on or off
//   controller.velocity_limit       m/s    lowered any time, raised at rest
//   controller.ramp_hold            s      any time           the halt's stop before the ramp
//   controller.ramp_velocity        m/s    any time           the ramp to rest's bounds
//   controller.ramp_acceleration    m/s^2  any time
//   controller.target_late_hold     s      any time           longest rest for a late Target
//
// A request is checked twice: its value (bounds, and the other parameters it
// must agree with) by check_value() outside the loop, which may format the
// reason; the state it may change in (at rest, not ramping to rest, not
// below the actuators' speed of the moment) by the loop itself at the tick
// that applies it (ControllerLoop::change, real-time safe). Where a value
// acts on the command it goes from the old value to the new one over
// kParamRampS (SmoothValue), so a change is never a step in the command.
// Pure: no DDS, no clock (tests/unit/test_controller_parameters.cpp).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

namespace marths::controller {

enum class ParamId : std::uint8_t {
  feedback_gain_scale, feedback_authority, feedforward, velocity_limit, ramp_hold, ramp_velocity,
  ramp_acceleration, target_late_hold
};
inline constexpr int kParamCount = 8;

// Same order as marths_ParameterWhen (checked in the node).
enum class When : std::uint8_t { any_time, at_rest, lower_any_time };

// A change that acts on the command reaches its value over this time.
inline constexpr double kParamRampS = 0.5;

struct ParamSpec {
  ParamId id;
  const char* name;  // the test definition's key
  const char* unit;  // SI
  double min, max;
  bool min_exclusive;
  When when;
  bool ramped;
};

inline constexpr ParamSpec kParams[kParamCount] = {
    {ParamId::feedback_gain_scale, "controller.feedback_gain_scale", "1", 0.0, 1.0, false, When::any_time, true},
    {ParamId::feedback_authority, "controller.feedback_authority", "1", 0.0, 1.0, false, When::any_time, true},
    {ParamId::feedforward, "controller.feedforward", "on/off", 0.0, 1.0, false, When::at_rest, true},
    {ParamId::velocity_limit, "controller.velocity_limit", "m/s", 0.0, 10.0, true, When::lower_any_time, false},
    {ParamId::ramp_hold, "controller.ramp_hold", "s", 0.0, 60.0, false, When::any_time, false},
    {ParamId::ramp_velocity, "controller.ramp_velocity", "m/s", 0.0, 1.0, true, When::any_time, false},
    {ParamId::ramp_acceleration, "controller.ramp_acceleration", "m/s^2", 0.0, 100.0, true, When::any_time, false},
    {ParamId::target_late_hold, "controller.target_late_hold", "s", 0.0, 3600.0, true, When::any_time, false},
};

inline const ParamSpec& spec(ParamId id) noexcept { return kParams[static_cast<int>(id)]; }

// nullptr for a name that is no parameter.
inline const ParamSpec* find_param(std::string_view name) noexcept {
  for (const ParamSpec& p : kParams)
    if (name == p.name) return &p;
  return nullptr;
}

constexpr const char* to_string(When w) noexcept {
  switch (w) {
    case When::any_time: return "any time";
    case When::at_rest: return "at rest";
    case When::lower_any_time: return "lowered any time, raised at rest";
  }
  return "?";
}

// The values in force (a ramped one: its goal).
struct Tunables {
  double feedback_gain_scale = 1.0;
  double feedback_authority = 1.0;
  double feedforward = 1.0;  // 1 on, 0 off
  double velocity_limit = 0.5;
  double ramp_hold_s = 0.25;
  double ramp_velocity = 0.005;
  double ramp_acceleration = 0.05;
  double target_late_hold_s = 0.1;

  double get(ParamId id) const noexcept {
    switch (id) {
      case ParamId::feedback_gain_scale: return feedback_gain_scale;
      case ParamId::feedback_authority: return feedback_authority;
      case ParamId::feedforward: return feedforward;
      case ParamId::velocity_limit: return velocity_limit;
      case ParamId::ramp_hold: return ramp_hold_s;
      case ParamId::ramp_velocity: return ramp_velocity;
      case ParamId::ramp_acceleration: return ramp_acceleration;
      case ParamId::target_late_hold: return target_late_hold_s;
    }
    return 0.0;
  }
  void set(ParamId id, double v) noexcept {
    switch (id) {
      case ParamId::feedback_gain_scale: feedback_gain_scale = v; break;
      case ParamId::feedback_authority: feedback_authority = v; break;
      case ParamId::feedforward: feedforward = v; break;
      case ParamId::velocity_limit: velocity_limit = v; break;
      case ParamId::ramp_hold: ramp_hold_s = v; break;
      case ParamId::ramp_velocity: ramp_velocity = v; break;
      case ParamId::ramp_acceleration: ramp_acceleration = v; break;
      case ParamId::target_late_hold: target_late_hold_s = v; break;
    }
  }
};

// Which blocks the test has: a parameter of a block it does not run is not offered.
inline bool offered(ParamId id, bool feedback_active, bool compensator_active) noexcept {
  if (id == ParamId::feedback_gain_scale || id == ParamId::feedback_authority) return feedback_active;
  if (id == ParamId::feedforward) return compensator_active;
  return true;
}

// The value's own checks: finite, within the bounds, agreeing with the
// other parameters in force. Empty when it may be applied; else the reason,
// naming the value and the bound. Not real-time (it formats).
std::string check_value(const ParamSpec& p, double value, const Tunables& now);

// Why the loop refused a change at its tick.
enum class Refusal : std::uint8_t {
  none,
  over,             // the test has ended
  ramping,          // the actuators are ramping to rest: the ramp's bounds are fixed
  not_at_rest,      // When::at_rest while the actuators move
  raise_not_at_rest,
  below_speed,      // a velocity limit below an actuator's speed now
  not_offered,
};

constexpr const char* describe(Refusal r) noexcept {
  switch (r) {
    case Refusal::none: return "applied";
    case Refusal::over: return "the test is over";
    case Refusal::ramping: return "the actuators are ramping to rest: parameters are fixed until the end";
    case Refusal::not_at_rest: return "may change only at rest (before the start, or held at rest on the path)";
    case Refusal::raise_not_at_rest: return "may be raised only at rest (lowered at any time)";
    case Refusal::below_speed: return "below an actuator's speed now: it would trip the velocity interlock";
    case Refusal::not_offered: return "not offered by this test (its block does not run)";
  }
  return "?";
}

// A value that goes from where it is to a new goal over a fixed number of
// ticks along a smoothstep (continuous, with a continuous first derivative):
// what a change that acts on the command follows. Real-time safe.
class SmoothValue {
 public:
  explicit SmoothValue(double v = 0.0) noexcept : value_(v), from_(v), to_(v) {}
  void change_to(double to, long ticks) noexcept {
    from_ = value_;
    to_ = to;
    steps_ = ticks > 0 ? ticks : 1;
    i_ = 0;
  }
  double next() noexcept {
    if (i_ < steps_) {
      ++i_;
      const double s = static_cast<double>(i_) / static_cast<double>(steps_);
      value_ = i_ == steps_ ? to_ : from_ + (to_ - from_) * s * s * (3.0 - 2.0 * s);
    }
    return value_;
  }
  double value() const noexcept { return value_; }
  double goal() const noexcept { return to_; }
  bool settled() const noexcept { return i_ >= steps_; }

 private:
  double value_, from_, to_;
  long steps_ = 0, i_ = 0;
};

}  // namespace marths::controller
