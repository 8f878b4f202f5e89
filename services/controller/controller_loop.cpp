#include "services/controller/controller_loop.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

namespace marths::controller {
namespace {

bool all_finite(const Vec6& a) noexcept {
  for (double x : a)
    if (!std::isfinite(x)) return false;
  return true;
}

void check_positive(const char* name, double v, const char* unit) {
  if (!(v > 0.0) || !std::isfinite(v))
    throw std::invalid_argument(fmt::format("ControllerLoop: {} {:g} {} must be positive", name, v, unit));
}

void check_limits(const char* name, const Vec6& v) {
  for (int i = 0; i < 6; ++i) {
    if (!(v[i] > 0.0) || std::isnan(v[i]))
      throw std::invalid_argument(fmt::format("ControllerLoop: {}[{}] {:g} must be positive", name, i, v[i]));
  }
}

// The parameters, checked before anything is built from them.
const LoopParams& checked(const LoopParams& p) {
  check_positive("control_rate_hz", p.control_rate_hz, "Hz");
  check_positive("sim_rate_hz", p.sim_rate_hz, "Hz");
  if (p.ticks_per_step < 1)
    throw std::invalid_argument(fmt::format("ControllerLoop: ticks_per_step {} must be at least 1", p.ticks_per_step));
  check_limits("pose_limit", p.pose_limit);
  check_limits("stroke_limit", p.stroke_limit);
  check_positive("velocity_limit", p.velocity_limit, "m/s");
  check_positive("ramp_velocity", p.ramp_velocity, "m/s");
  check_positive("ramp_acceleration", p.ramp_acceleration, "m/s^2");
  if (!(p.ramp_hold_s >= 0.0) || !std::isfinite(p.ramp_hold_s))
    throw std::invalid_argument(fmt::format("ControllerLoop: ramp_hold_s {:g} s must be >= 0", p.ramp_hold_s));
  if (p.ramp_velocity > p.velocity_limit)
    throw std::invalid_argument(fmt::format("ControllerLoop: ramp_velocity {:g} m/s is above velocity_limit {:g} m/s: "
                                            "the ramp to rest would trip the limit",
                                            p.ramp_velocity, p.velocity_limit));
  for (const auto& [name, v] : {std::pair{"feedback_gain_scale", p.feedback_gain_scale},
                                std::pair{"feedback_authority", p.feedback_authority}}) {
    if (!(v >= 0.0 && v <= 1.0))
      throw std::invalid_argument(fmt::format("ControllerLoop: {} {:g} is outside [0, 1]", name, v));
  }
  if (p.max_held_ticks < 1)
    throw std::invalid_argument(fmt::format("ControllerLoop: max_held_ticks {} must be at least 1", p.max_held_ticks));
  return p;
}

}  // namespace

const char* describe(Stop s) noexcept {
  switch (s) {
    case Stop::none: return "running";
    case Stop::done: return "done";
    case Stop::aborted: return "aborted by TestControl";
    case Stop::peer_lost: return "a peer stopped answering";
    case Stop::late_hold: return "targets late beyond the bound: holding";
    case Stop::pose_limit: return "Cartesian command past its limit: interlock";
    case Stop::stroke_limit: return "stroke command past its limit: interlock";
    case Stop::non_finite: return "non-finite command: interlock";
    case Stop::fk_failed: return "forward kinematics failed";
    case Stop::non_finite_input: return "non-finite value in an input sample: interlock";
    case Stop::foreign_sample: return "sample of another test definition: interlock";
    case Stop::velocity_limit: return "stroke command faster than its limit: interlock";
  }
  return "?";
}

LoopParams loop_params(const TestDefinition& t, bool lockstep) {
  LoopParams p;
  p.ticks_per_step = t.ticks_per_step();
  p.control_rate_hz = t.control_rate_hz;
  p.sim_rate_hz = t.sim_rate_hz;
  p.test_hash = t.hash;
  p.pose_limit = t.controller.pose_limit;
  p.stroke_limit = t.controller.stroke_limit;
  p.velocity_limit = t.controller.velocity_limit;
  p.ramp_hold_s = t.controller.ramp_hold_s;
  p.ramp_velocity = t.controller.ramp_velocity;
  p.ramp_acceleration = t.controller.ramp_acceleration;
  p.max_held_ticks = std::max(1, static_cast<int>(std::lround(t.controller.target_late_hold_s * t.control_rate_hz)));
  p.feedforward = t.controller.feedforward;
  p.feedback_gain_scale = t.controller.feedback_gain_scale;
  p.feedback_authority = t.controller.feedback_authority;
  p.lockstep = lockstep;
  if (!lockstep && t.controller.slow_down && p.ticks_per_step >= kMinSlowDownTicks) {
    PacerParams pp;
    pp.dt = 1.0 / t.control_rate_hz;
    pp.ticks_per_step = p.ticks_per_step;
    pp.slow_at = t.controller.slow_down_at;
    pp.change_time = t.controller.slow_down_time_s;
    p.pacer = pp;
  }
  if (!lockstep && p.ticks_per_step < 2) {
    throw ConfigError(fmt::format(
        "{}: rates.control ({:g} Hz) must be at least twice rates.simulation ({:g} Hz) in realtime "
        "mode: numsub needs one control tick to answer",
        t.file.string(), t.control_rate_hz, t.sim_rate_hz));
  }
  if (t.controller.ramp_velocity > t.controller.velocity_limit) {
    throw ConfigError(fmt::format("{}: controller.ramp_velocity ({:g} m/s) is above controller.velocity_limit "
                                  "({:g} m/s): the ramp to rest would trip the limit",
                                  t.file.string(), t.controller.ramp_velocity, t.controller.velocity_limit));
  }
  return p;
}

LoopState::LoopState(const LoopParams& p)
    : interp(p.ticks_per_step, 1.0 / p.sim_rate_hz),
      max_held_ticks(p.max_held_ticks),
      fb_gain(p.feedback_gain_scale),
      fb_authority(p.feedback_authority),
      ff_weight(p.feedforward ? 1.0 : 0.0) {
  if (p.pacer) pacer.emplace(*p.pacer);
  tun.feedback_gain_scale = p.feedback_gain_scale;
  tun.feedback_authority = p.feedback_authority;
  tun.feedforward = p.feedforward ? 1.0 : 0.0;
  tun.velocity_limit = p.velocity_limit;
  tun.ramp_hold_s = p.ramp_hold_s;
  tun.ramp_velocity = p.ramp_velocity;
  tun.ramp_acceleration = p.ramp_acceleration;
  tun.target_late_hold_s = static_cast<double>(p.max_held_ticks) / p.control_rate_hz;
  for (StepTarget& r : ring) r.step = ~std::uint64_t{0};  // empty slot
}

ControllerLoop::ControllerLoop(const LoopParams& p, std::unique_ptr<kinematics::Kinematics> kin,
                               Compensator comp, Feedback fb, BenchmarkSample sample, AdaptiveStroke adaptive)
    : p_(checked(p)),
      dt_(1.0 / p.control_rate_hz),
      kin_(std::move(kin)),
      comp_(std::move(comp)),
      fb_(std::move(fb)),
      sample_(sample),
      adaptive_(adaptive),
      s_(p) {
  if (!kin_) throw std::invalid_argument("ControllerLoop: no kinematics");
  if (adaptive_.active() && !comp_.active())
    throw std::invalid_argument("ControllerLoop: the actuator-space adaptation needs the feedforward (its target's "
                                "velocity and acceleration)");
  if (adaptive_.active() && std::abs(adaptive_.params().control_dt - dt_) > 1e-9 * dt_)
    throw std::invalid_argument(fmt::format("ControllerLoop: the adaptation's tick {:g} s is not the loop's {:g} s",
                                            adaptive_.params().control_dt, dt_));
}

Accept ControllerLoop::offer_target(const TargetSample& s) noexcept {
  const StepTarget& t = s.target;
  if (s.test_hash != p_.test_hash) {
    // Checked first: nothing of a foreign sample is used, not even its last_step.
    if (s_.bad_target == Stop::none) {
      s_.bad_target = Stop::foreign_sample;
      s_.refused = {"Target", s.test_hash, t.step};
    }
    return Accept::foreign;
  }
  bool finite = std::isfinite(s.t);
  for (int i = 0; i < 6; ++i)
    finite = finite && std::isfinite(t.x[i]) && std::isfinite(t.v[i]) && std::isfinite(t.a[i]);
  if (!finite) {
    // A non-finite target is never commanded, nor any of its fields used:
    // numsub is broken (or an intruder writes), so the test stops.
    ++s_.non_finite_targets;
    if (s_.bad_target == Stop::none) {
      s_.bad_target = Stop::non_finite_input;
      s_.refused = {"Target", s_.refused.hash, t.step};
    }
    return Accept::non_finite;
  }
  s_.last_target_step = t.step;
  s_.n_steps = s.last_step;
  s_.have_target = true;
  s_.ring[t.step % LoopState::kRing] = t;
  return Accept::ok;
}

void ControllerLoop::commit_targets() noexcept {
  if (!s_.interp.has_next() && ring_has(s_.k + 1)) s_.interp.set_next(ring_at(s_.k + 1));
}

Accept ControllerLoop::check_scan(const DaqScan& s) noexcept {
  if (s.test_hash != p_.test_hash) {
    if (s_.bad_daq == Stop::none) {
      s_.bad_daq = Stop::foreign_sample;
      s_.refused = {"DaqSample", s.test_hash, s_.refused.step};
    }
    return Accept::foreign;  // never measured
  }
  if (!all_finite(s.stroke) || !all_finite(s.force) || !all_finite(s.ext)) {
    if (s_.bad_daq == Stop::none) {
      s_.bad_daq = Stop::non_finite_input;
      s_.refused = {"DaqSample", s_.refused.hash, s.tick};
    }
    return Accept::non_finite;
  }
  return Accept::ok;
}

void ControllerLoop::begin() noexcept { s_.interp.begin(ring_at(0)); }

Transition ControllerLoop::apply(Input in) noexcept {
  const Transition tr = transition(s_.machine, in);
  if (tr.accepted) s_.machine = tr.next;
  return tr;
}

Transition ControllerLoop::control(Input in) noexcept {
  if (s_.ramp_started) return Transition{s_.machine, Action::none, false, nullptr};  // already stopping
  const Transition tr = transition(s_.machine, in);
  if (!tr.accepted) return tr;
  s_.machine = tr.next;
  switch (tr.action) {
    case Action::slow_to_rest:
      s_.hold_step = s_.k;
      s_.rate.change_to(0.0, hold_duration(), dt_);
      break;
    case Action::speed_up:
      s_.rate.change_to(1.0, s_.hold_duration_resume, dt_);
      break;
    case Action::ramp_to_rest:
      // The operator's abort: slow down along the path first (numsub keeps
      // answering until it has stopped), then the ramp to zero.
      s_.stopping = true;
      if (s_.rate.rate() > 0.0) s_.rate.change_to(0.0, hold_duration(), dt_);
      break;
    default: break;
  }
  if (tr.action == Action::slow_to_rest) s_.hold_duration_resume = std::max(0.25, hold_duration());
  return tr;
}

double ControllerLoop::hold_duration() const noexcept {
  double v = 0.0;
  for (double x : s_.stroke_speed) v = std::max(v, x);
  return std::clamp(1.5 * v / s_.tun.ramp_acceleration, 0.25, 2.0);
}

Status ControllerLoop::read(const DaqScan& scan, TickOutputs& out) noexcept {
  out.restoring = false;
  out.command = false;
  s_.ext = scan.ext;
  if (s_.ramp_started) return ramp_tick(out);  // stopping: only the ramp from here on
  if (s_.bad_daq != Stop::none) return halt(s_.bad_daq);
  if (!kin_->forward(scan.ext, s_.x_meas)) return halt(Stop::fk_failed);
  kin_->force(s_.x_meas, scan.force, s_.r_meas);
  if (!s_.restoring_sent) {
    // The first scan of the interval answers the command that reached x_target(k).
    out.restoring = true;
    out.restoring_step = s_.interp.from().step;
    out.x_meas = s_.x_meas;
    out.r_meas = s_.r_meas;
    out.x_cmd = s_.x_cmd;
    s_.restoring_sent = true;
    if (s_.k >= s_.n_steps) return halt(Stop::done);  // the record is over: to rest
  }
  return Status::next;
}

Status ControllerLoop::update(TickOutputs& out) noexcept {
  out.command = false;
  if (s_.bad_target != Stop::none) return halt(s_.bad_target);
  if (!s_.interp.has_next()) {
    if (p_.lockstep) return Status::need_target;
    if (s_.phase > 1.0 && !s_.late_counted) {
      s_.late_counted = true;
      ++s_.late_targets;
    }
    if (ring_has(s_.k + 1)) s_.interp.set_next(ring_at(s_.k + 1));
  }
  return command(out);
}

Status ControllerLoop::command(TickOutputs& out) noexcept {
  out.command = false;
  s_.interp.command(s_.phase, s_.x_cmd);
  const Vec6 target = s_.x_cmd;
  comp_.apply(s_.interp, s_.phase, s_.x_cmd);  // controller.compensation; none leaves x_cmd
  // controller.feedforward off: the target itself (the compensator's
  // filters go on running, so that it comes back without a jump in them).
  if (const double w = s_.ff_weight.next(); w < 1.0 && comp_.active()) {
    for (int i = 0; i < 6; ++i) s_.x_cmd[i] = target[i] + w * (s_.x_cmd[i] - target[i]);
  }
  const double gain = s_.fb_gain.next(), authority = s_.fb_authority.next();
  // benchmark_sample: x_meas of this tick against the target of this tick,
  // as the benchmark's model wires its controller.
  if (sample_.active()) sample_.update(target, s_.x_meas, s_.x_cmd);
  if (fb_.active()) {
    // ff+fb: x_meas answers the previous command, which was for the
    // previous tick's target (the pairing of Eq. 5).
    Vec6 e{}, u{};
    for (int i = 0; i < 6; ++i) e[i] = s_.fb_target[i] - s_.x_meas[i];
    fb_.update(e, u, gain, authority);
    for (int i = 0; i < 6; ++i) s_.x_cmd[i] += u[i];
  }
  s_.fb_target = target;
  int index = -1;
  switch (check_strokes(s_.x_cmd, p_.pose_limit, index)) {
    case LimitCheck::ok: break;
    case LimitCheck::non_finite: return halt(Stop::non_finite, index);
    case LimitCheck::stroke_limit: return halt(Stop::pose_limit, index);
  }
  kin_->inverse(s_.x_cmd, s_.strokes);
  if (adaptive_.active()) {
    adapt(target, s_.ff_weight.value());
    for (int i = 0; i < 6; ++i) s_.strokes[i] += s_.adapt_delta[i];
  }
  switch (check_strokes(s_.strokes, p_.stroke_limit, index)) {
    case LimitCheck::ok: break;
    case LimitCheck::non_finite: return halt(Stop::non_finite, index);
    case LimitCheck::stroke_limit: return halt(Stop::stroke_limit, index);
  }
  for (int i = 0; i < 6; ++i) {
    const double v = std::abs(s_.strokes[i] - s_.stroke_cmd[i]) * p_.control_rate_hz;
    if (v > s_.tun.velocity_limit) {
      s_.halt.velocity = v;
      return halt(Stop::velocity_limit, i);
    }
  }

  // The command.
  for (int i = 0; i < 6; ++i) {
    s_.stroke_vel[i] = (s_.strokes[i] - s_.stroke_cmd[i]) * p_.control_rate_hz;
    s_.stroke_speed[i] = std::abs(s_.stroke_vel[i]);
    s_.stroke_cmd[i] = s_.strokes[i];
  }
  s_.command_tick = s_.tick;
  out.command = true;
  out.command_tick = s_.tick;
  out.stroke_cmd = s_.stroke_cmd;
  ++s_.tick;

  // Advance within the interval at the test's time rate (1 while running,
  // down to 0 while held), or hold its end until the target is there.
  double rate = s_.rate.next();
  s_.op_rate = rate;
  if (s_.stopping && s_.rate.settled() && rate == 0.0) return halt(Stop::aborted);
  if (s_.pacer) {
    // The late-Target slow-down scales the operator's rate: the same path,
    // only slower; at rest on it, waiting, for max_held_ticks at most.
    s_.pacer_rate = s_.pacer->next(s_.interp.has_next(), s_.phase);
    rate *= s_.pacer_rate;
    if (!s_.slowed && s_.pacer->stats().events > 0) {
      s_.slowed = true;
      s_.slow_first_step = s_.k;
    }
    if (s_.pacer->stopped() && !s_.interp.has_next() && ++s_.held_ticks > s_.max_held_ticks)
      return halt(Stop::late_hold);
  }
  // At rate 1 the phase goes 1..N and the interval's last command is
  // x_{k+1} itself, which Restoring(k+1) measures. At a rate below one a
  // step boundary falls inside a tick: the phase carries its fraction into
  // the next interval, so the speed along the path stays continuous, and
  // Restoring(k+1) measures the command at most one tick before x_{k+1}.
  const double n = static_cast<double>(p_.ticks_per_step);
  if (s_.phase + rate <= n) {
    s_.phase += rate;
  } else if (s_.interp.has_next()) {
    ++s_.k;
    s_.interp.begin(ring_at(s_.k));
    s_.phase = s_.phase + rate - n;
    s_.restoring_sent = false;
    s_.late_counted = false;
    s_.held_ticks = 0;
  } else {
    s_.phase = n;  // hold the interval's end until its target is there
    if (++s_.held_ticks > s_.max_held_ticks) return halt(Stop::late_hold);
  }
  return Status::ok;
}

Status ControllerLoop::halt(Stop why, int index) noexcept {
  if (s_.ramp_started) return Status::halted;
  if (s_.stop == Stop::none || s_.stop == why) {
    s_.stop = why;
    s_.halt.index = index;
  }
  s_.ramp_started = true;
  adaptive_.freeze_for_good(why == Stop::done || why == Stop::aborted || why == Stop::peer_lost ||
                                    why == Stop::late_hold
                                ? Freeze::stopped
                                : Freeze::interlock);
  // What the report needs, frozen: the ticks after this go on changing the rest.
  s_.halt.x_cmd = s_.x_cmd;
  s_.halt.strokes = s_.strokes;
  s_.halt.ext = s_.ext;
  s_.halt.k = s_.k;
  s_.halt.held_ticks = s_.held_ticks;
  apply(why == Stop::done                                     ? Input::end_of_record
        : why == Stop::aborted                                ? Input::abort
        : why == Stop::peer_lost || why == Stop::late_hold    ? Input::peer_lost
                                                              : Input::interlock);
  const bool commanded = s_.command_tick > 0;
  Vec6 from{};
  for (int i = 0; i < 6; ++i) from[i] = commanded ? s_.stroke_cmd[i] : 0.0;
  // From motion, a stop along it (never a step in velocity); at a limit, or
  // on a command that could not be computed, a freeze: going on would go on
  // towards the limit.
  const bool freeze = why == Stop::pose_limit || why == Stop::stroke_limit || why == Stop::non_finite ||
                      why == Stop::velocity_limit || !commanded;
  s_.ramp.start(from, s_.tun.ramp_hold_s, s_.tun.ramp_velocity, s_.tun.ramp_acceleration, dt_, freeze ? Vec6{} : s_.stroke_vel,
                p_.stroke_limit);
  return Status::halted;
}

void ControllerLoop::adapt(const Vec6& target, double ff_weight) noexcept {
  // phi per actuator: the target's stroke, and J v, J a by a central
  // difference of the inverse kinematics along the target's own v and a
  // (analytic signals: nothing measured is differenced).
  constexpr double h = 1e-3;
  std::array<AdaptiveStroke::Vec3, 6> phi;
  Vec6 s0{}, sp{}, sm{};
  kin_->inverse(target, s0);
  const Vec6* d[2] = {&comp_.target_velocity(), &comp_.target_acceleration()};
  for (int k = 0; k < 2; ++k) {
    Vec6 xp = target, xm = target;
    for (int i = 0; i < 6; ++i) {
      xp[i] += h * (*d[k])[i];
      xm[i] -= h * (*d[k])[i];
    }
    kin_->inverse(xp, sp);
    kin_->inverse(xm, sm);
    for (int i = 0; i < 6; ++i) phi[static_cast<std::size_t>(i)][k + 1] = (sp[i] - sm[i]) / (2.0 * h);
  }
  for (int i = 0; i < 6; ++i) phi[static_cast<std::size_t>(i)][0] = s0[i];
  // The measured strokes (the pose Eq. 5 measures, through the same
  // kinematics) against the previous tick's target strokes.
  Vec6 y{}, e{};
  kin_->inverse(s_.x_meas, y);
  if (s_.adapt_have_prev)
    for (int i = 0; i < 6; ++i) e[i] = s_.adapt_target_strokes[i] - y[i];
  Freeze why = Freeze::none;
  if (s_.machine.phase != Phase::running || s_.stopping || s_.op_rate != 1.0 || !s_.rate.settled())
    why = Freeze::hold;
  // Late as the loop treats a Target: the slow-down acting, or the
  // interval's end held. Not a prediction alone: in realtime Target(k+1)
  // answers Restoring(k), sent at the interval's first tick, so the first
  // tick or two of every interval are predicted by design, and the
  // compensator's v and a follow that prediction, so phi matches the path
  // commanded.
  else if (s_.pacer_rate != 1.0 || s_.held_ticks > 0)
    why = Freeze::late_target;
  else if (ff_weight != 1.0)
    why = Freeze::feedforward;
  adaptive_.update(phi, e, why, s_.adapt_delta);
  for (int i = 0; i < 6; ++i) s_.adapt_delta[i] *= ff_weight;  // the feedforward switched off: the layer too
  s_.adapt_target_strokes = s0;
  s_.adapt_have_prev = true;
}

Refusal ControllerLoop::change(const ParamChange& c, ParamApplied& out) noexcept {
  if (is_final(s_.machine.phase)) return Refusal::over;
  if (s_.ramp_started) return Refusal::ramping;
  if (!offered(c.id, fb_.active(), comp_.active())) return Refusal::not_offered;
  const ParamSpec& sp = spec(c.id);
  const double old = s_.tun.get(c.id);
  const bool rest = at_rest();
  if (sp.when == When::at_rest && !rest && c.value != old) return Refusal::not_at_rest;
  if (sp.when == When::lower_any_time && c.value > old && !rest) return Refusal::raise_not_at_rest;
  if (c.id == ParamId::velocity_limit) {
    for (int i = 0; i < 6; ++i) {
      if (s_.stroke_speed[i] >= c.value) {
        out.speed = s_.stroke_speed[i];
        out.index = i;
        return Refusal::below_speed;
      }
    }
  }
  s_.tun.set(c.id, c.value);
  const long ticks = std::lround(kParamRampS * p_.control_rate_hz);
  switch (c.id) {
    case ParamId::feedback_gain_scale: s_.fb_gain.change_to(c.value, ticks); break;
    case ParamId::feedback_authority: s_.fb_authority.change_to(c.value, ticks); break;
    case ParamId::feedforward: s_.ff_weight.change_to(c.value, ticks); break;
    case ParamId::target_late_hold:
      s_.max_held_ticks = std::max(1, static_cast<int>(std::lround(c.value * p_.control_rate_hz)));
      break;
    default: break;  // read where they are used: the limit each tick, the ramp's at the halt
  }
  out.old_value = old;
  out.new_value = c.value;
  out.step = s_.k;
  out.tick = s_.tick;
  return Refusal::none;
}

Status ControllerLoop::ramp_tick(TickOutputs& out) noexcept {
  Vec6 s{};
  if (!s_.ramp.next(s)) {
    apply(Input::at_rest);
    return Status::at_rest;
  }
  s_.stroke_cmd = s;
  s_.command_tick = s_.tick;
  out.command = true;
  out.command_tick = s_.tick;
  out.stroke_cmd = s;
  ++s_.tick;
  ++s_.ramp_ticks;
  return Status::ok;
}

}  // namespace marths::controller
