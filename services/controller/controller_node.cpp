// controller: owns the clock of the loop. Each control tick it reads the
// plant (read), interpolates the target and turns it into strokes (update),
// and commands the plant (write), as ros2_control's read -> update -> write.
//
// Tick i = k N + j (j = 1..N) belongs to the interval from step k to k+1:
//   j = 1: the DAQ scan answering the command of tick k N (which reached
//          x_target(k)) gives x_meas(k), r_meas(k) -> Restoring(k);
//   all j: x_cmd = x_k + (j/N)(x_{k+1} - x_k) -> strokes -> ActuatorCommand(i).
// In lockstep every read blocks until its sample is there, so the result does
// not depend on machine load. In realtime nothing blocks: a missing Target is
// predicted, and once it is late the test's time slows down smoothly so that
// the actuators come to rest on the predicted path before the interval ends
// (LateTargetPacer, late_target_pacer.hpp); it speeds back up when the Target
// comes, and only after controller.target_late_hold at rest does the test
// stop. With controller.slow_down off the interval's end is held at once.
//
// The test's state machine (test_state_machine.hpp) runs here, the one place
// that can bring the actuators to rest. HOLD slows the test's time rate to
// zero (the command goes on along its path, ever slower, and stops on it),
// so the step k pauses inside its interval and numsub waits for Restoring(k);
// RESUME brings the rate back to one from there, with nothing to jump to.
// ABORT does the same slow-down, then ramps the actuators to zero. A fault
// (limit, non-finite or foreign sample, lost peer) freezes the command and
// ramps at once: the path is no longer to be trusted.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/kinematics.hpp"
#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "common/dds/node.hpp"
#include "common/formats/calibration.hpp"
#include "services/controller/compensator.hpp"
#include "services/controller/feedback.hpp"
#include "services/controller/controller_model.hpp"
#include "services/controller/late_target_pacer.hpp"
#include "services/controller/test_state_machine.hpp"

namespace marths::controller {
namespace {

enum class Stop {
  none, done, aborted, peer_lost, late_hold, pose_limit, stroke_limit, non_finite, fk_failed,
  non_finite_input, foreign_sample, velocity_limit
};

static_assert(static_cast<int>(Phase::idle) == marths_PHASE_IDLE && static_cast<int>(Phase::armed) == marths_PHASE_ARMED &&
              static_cast<int>(Phase::running) == marths_PHASE_RUNNING && static_cast<int>(Phase::held) == marths_PHASE_HELD &&
              static_cast<int>(Phase::ramp_down) == marths_PHASE_RAMP_DOWN &&
              static_cast<int>(Phase::done) == marths_PHASE_DONE && static_cast<int>(Phase::aborted) == marths_PHASE_ABORTED,
              "Phase mirrors marths_TestPhase");

const char* describe(Stop s) {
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

// The controller works with the nominal geometry; the plant's as-built
// geometry differs by the pin errors (what calibration will correct).
std::unique_ptr<kinematics::Kinematics> make_kinematics(const TestDefinition& t) {
  if (t.plant.model == "axis") return std::make_unique<kinematics::AxisKinematics>();
  if (!t.controller.calibration.empty()) {
    const formats::Calibration c = formats::load_calibration(t.controller.calibration.string());
    return std::make_unique<lbcb::LbcbKinematics>(c.actuators, c.string_pots);
  }
  const lbcb::Geometry nominal = lbcb::load_pin_file(t.plant.lbcb.pins.string());
  return std::make_unique<lbcb::LbcbKinematics>(
      nominal, lbcb::string_pots_along_axes(nominal, t.plant.lbcb.string_pot_offset));
}

StepTarget to_step_target(const marths_Target& t) {
  StepTarget s;
  s.step = t.step;
  for (int i = 0; i < 6; ++i) {
    s.x[i] = t.x[i];
    s.v[i] = t.v[i];
    s.a[i] = t.a[i];
  }
  return s;
}

class Controller {
 public:
  explicit Controller(Node& node)
      : node_(node),
        t_(node.test()),
        n_(t_.ticks_per_step()),
        kin_(make_kinematics(t_)),
        interp_(n_, 1.0 / t_.sim_rate_hz),
        comp_(make_compensator(t_.controller.compensation, t_.controller.model, 1.0 / t_.sim_rate_hz,
                               t_.controller.derivative_lowpass_hz)),
        fb_(make_feedback(t_.controller.compensation, t_.controller.model, 1.0 / t_.control_rate_hz)),
        command_writer_(node.participant(), node.command_topic, node.loop_qos(t_.control_rate_hz)),
        restoring_writer_(node.participant(), node.restoring_topic, node.loop_qos(t_.step_rate_hz(), 1024)),
        state_writer_(node.participant(), node.state_topic, qos::state(t_.name)),
        target_reader_(node.participant(), node.target_topic, node.loop_qos(t_.step_rate_hz(), 1024)),
        daq_reader_(node.participant(), node.daq_topic, node.loop_qos(t_.control_rate_hz)),
        target_ws_(node.participant()),
        daq_ws_(node.participant()) {
    target_ws_.attach(target_reader_);
    daq_ws_.attach(daq_reader_);
    node.watch(command_writer_, command_stats_);
    node.watch(restoring_writer_, restoring_stats_);
    node.watch(target_reader_, target_stats_);
    node.watch(daq_reader_, daq_stats_);
    timeout_ns_ = static_cast<std::int64_t>(t_.qos.step_timeout_s * 1e9);
    max_held_ticks_ = std::max(1, static_cast<int>(std::lround(t_.controller.target_late_hold_s * t_.control_rate_hz)));
    // With fewer ticks per step a smooth stop needs most of the interval
    // whatever the bounds: the interval's end is held at once, as before.
    if (node.mode() == Mode::realtime && t_.controller.slow_down && n_ >= kMinSlowDownTicks) {
      PacerParams p;
      p.dt = 1.0 / t_.control_rate_hz;
      p.ticks_per_step = n_;
      p.slow_at = t_.controller.slow_down_at;
      p.change_time = t_.controller.slow_down_time_s;
      pacer_.emplace(p);
    }
    if (node.mode() == Mode::realtime && n_ < 2) {
      throw ConfigError(fmt::format(
          "{}: rates.control ({:g} Hz) must be at least twice rates.simulation ({:g} Hz) in realtime "
          "mode: numsub needs one control tick to answer",
          t_.file.string(), t_.control_rate_hz, t_.sim_rate_hz));
    }
    if (t_.controller.ramp_velocity > t_.controller.velocity_limit) {
      throw ConfigError(fmt::format("{}: controller.ramp_velocity ({:g} m/s) is above controller.velocity_limit "
                                    "({:g} m/s): the ramp to rest would trip the limit",
                                    t_.file.string(), t_.controller.ramp_velocity, t_.controller.velocity_limit));
    }
    command_.site = t_.site;
    command_.test_hash = t_.hash;
    restoring_.site = t_.site;
    restoring_.test_hash = t_.hash;
    for (StepTarget& r : ring_) r.step = ~std::uint64_t{0};  // empty slot
  }

  ~Controller() { node_.stop_status(); }

  int run() {
    node_.set_status_hook([this] { on_status(); });
    node_.start_status();
    publish_state(marths_PHASE_IDLE, "waiting for peers");
    if (!node_.wait_for_start({&command_writer_, &restoring_writer_}, {&target_reader_, &daq_reader_})) {
      apply(node_.abort_requested() ? Input::abort : Input::peer_lost);
      publish_state(marths_PHASE_ABORTED, "did not start");
      node_.finish(marths_SERVICE_FAILED, {&state_writer_});
      return 2;
    }
    {
      std::lock_guard lock(state_mutex_);
      apply(Input::peers_ready);  // if the status thread has not seen READY yet
      apply(Input::start);
      publish_state(marths_PHASE_RUNNING, "");
      published_phase_ = Phase::running;
    }

    // Step 0 starts the first interval; wait for it in both modes.
    if (!wait_target(0)) {
      return stop_and_report();
    }
    interp_.begin(ring_[0]);
    if (node_.mode() == Mode::lockstep) {
      const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / t_.control_rate_hz));
      while (tick(true)) {
        if ((tick_ & 255) == 0) poll_commands();
        // Lockstep ramps run faster than the status thread's period: say
        // RAMP_DOWN (and why) before the ramp ends, as in realtime.
        if (halted_.load(std::memory_order_relaxed) && !ramp_state_published_) on_status();
        // Held at rest: keep commanding the same position, at the control
        // rate rather than as fast as the machine goes.
        if (at_rest_on_path()) std::this_thread::sleep_for(period);
      }
    } else {
      for (const std::string& w : rt::configure_current_thread(
               {t_.realtime.priority, t_.realtime.controller_cpu, t_.realtime.lock_memory})) {
        node_.event(marths_SEVERITY_WARNING, "realtime", w);
      }
      if (pacer_ && pacer_->stop_distance(1.0) >= n_ - 3) {
        node_.event(marths_SEVERITY_WARNING, "slow_down",
                    fmt::format("controller.slow_down_time {:g} s: a stop from the nominal rate takes {:.1f} control "
                                "ticks, {} or more of the step's {}: every Target not there by the interval's "
                                "second tick will slow the test",
                                t_.controller.slow_down_time_s, pacer_->stop_distance(1.0), n_ - 3, n_));
      } else if (!pacer_ && t_.controller.slow_down) {
        node_.log(fmt::format("slow-down for late Targets off: {} control ticks per step, fewer than {} (a late "
                              "Target holds the interval's end at once)", n_, kMinSlowDownTicks));
      }
      rt::PeriodicLoop loop(static_cast<std::int64_t>(std::llround(1e9 / t_.control_rate_hz)), 0);
      node_.watch_loop(loop);
      loop.run([this](std::uint64_t cycle) noexcept {
        if ((cycle & 255) == 255) poll_commands();
        if ((cycle & 63) == 63) check_liveliness();
        return tick(false);
      });
      node_.log(fmt::format("realtime loop: {} cycles, {} overruns, wake-up late p99 {:.1f} us max {:.1f} us",
                            loop.cycles(), loop.overruns(),
                            static_cast<double>(loop.wake_late_histogram().quantile(0.99)) / 1e3,
                            static_cast<double>(loop.wake_late_histogram().max()) / 1e3));
      const int code = stop_and_report();
      return code;
    }
    return stop_and_report();
  }

 private:
  // One control tick; returns false when the loop must stop (stop_ says why).
  // Real-time safe when blocking is false.
  bool tick(bool blocking) noexcept {
    // read: the scan that answers the previous command.
    switch (read_daq(tick_ - 1, blocking)) {
      case Daq::ok: break;
      case Daq::none: return true;  // no scan yet: nothing to measure, command nothing
      case Daq::lost: return false;  // no plant: nothing can be moved any more
    }
    if (ramp_started_) return ramp_tick();  // stopping: only the ramp from here on
    if (bad_daq_ != Stop::none) return halt(bad_daq_);
    const Vec6 ext = to_vec(daq_.ext);
    if (!kin_->forward(ext, x_meas_)) return halt(Stop::fk_failed);
    kin_->force(x_meas_, to_vec(daq_.force), r_meas_);

    if (!restoring_sent_) {
      send_restoring(interp_.from());
      restoring_sent_ = true;
      node_.set_progress(k_ + 1, n_steps_ + 1);
      if (k_ >= n_steps_) return halt(Stop::done);  // the record is over: to rest
    }

    // update: the interval's end target, predicted until it arrives.
    drain_targets();
    if (bad_target_ != Stop::none) return halt(bad_target_);
    if (!interp_.has_next()) {
      if (blocking) {
        if (!wait_target(k_ + 1)) return halt(stop_);
      } else if (phase_ > 1.0 && !late_counted_) {
        late_counted_ = true;
        ++late_targets_;
      }
      if (!interp_.has_next() && ring_has(k_ + 1)) interp_.set_next(ring_at(k_ + 1));
    }
    interp_.command(phase_, x_cmd_);
    const Vec6 target = x_cmd_;
    comp_.apply(interp_, phase_, x_cmd_);  // controller.compensation; none leaves x_cmd
    if (fb_.active()) {
      // ff+fb: x_meas answers the previous command, which was for the
      // previous tick's target (the pairing of Eq. 5).
      Vec6 e{}, u{};
      for (int i = 0; i < 6; ++i) e[i] = fb_target_[i] - x_meas_[i];
      fb_.update(e, u);
      for (int i = 0; i < 6; ++i) x_cmd_[i] += u[i];
    }
    fb_target_ = target;
    int index = -1;
    switch (check_strokes(x_cmd_, t_.controller.pose_limit, index)) {
      case LimitCheck::ok: break;
      case LimitCheck::non_finite: return halt(Stop::non_finite, index);
      case LimitCheck::stroke_limit: return halt(Stop::pose_limit, index);
    }
    kin_->inverse(x_cmd_, strokes_);
    switch (check_strokes(strokes_, t_.controller.stroke_limit, index)) {
      case LimitCheck::ok: break;
      case LimitCheck::non_finite: return halt(Stop::non_finite, index);
      case LimitCheck::stroke_limit: return halt(Stop::stroke_limit, index);
    }
    for (int i = 0; i < 6; ++i) {
      const double v = std::abs(strokes_[i] - command_.stroke_cmd[i]) * t_.control_rate_hz;
      if (v > t_.controller.velocity_limit) {
        h_velocity_ = v;
        return halt(Stop::velocity_limit, i);
      }
    }

    // write.
    command_.tick = tick_;
    for (int i = 0; i < 6; ++i) {
      stroke_vel_[i] = (strokes_[i] - command_.stroke_cmd[i]) * t_.control_rate_hz;
      stroke_speed_[i] = std::abs(stroke_vel_[i]);
      command_.stroke_cmd[i] = strokes_[i];
    }
    command_.send_time_ns = wall_ns();
    if (command_writer_.write(command_)) command_stats_.samples.fetch_add(1, std::memory_order_relaxed);
    ++tick_;

    // advance within the interval at the test's time rate (1 while running,
    // down to 0 while held), or hold its end until the target is there.
    double rate = rate_.next();
    if (stopping_ && rate_.settled() && rate == 0.0) return halt(Stop::aborted);
    if (pacer_) {
      // The late-Target slow-down scales the operator's rate: the same path,
      // only slower; at rest on it, waiting, for target_late_hold at most.
      rate *= pacer_->next(interp_.has_next(), phase_);
      publish_pacer_stats();
      if (pacer_->stopped() && !interp_.has_next() && ++held_ticks_ > max_held_ticks_) return halt(Stop::late_hold);
    }
    // At rate 1 the phase goes 1..N and the interval's last command is
    // x_{k+1} itself, which Restoring(k+1) measures. At a rate below one a
    // step boundary falls inside a tick: the phase carries its fraction into
    // the next interval, so the speed along the path stays continuous, and
    // Restoring(k+1) measures the command at most one tick before x_{k+1}.
    const double n = static_cast<double>(n_);
    if (phase_ + rate <= n) {
      phase_ += rate;
    } else if (interp_.has_next()) {
      ++k_;
      interp_.begin(ring_at(k_));
      phase_ = phase_ + rate - n;
      restoring_sent_ = false;
      late_counted_ = false;
      held_ticks_ = 0;
    } else {
      phase_ = n;  // hold the interval's end until its target is there
      if (++held_ticks_ > max_held_ticks_) return halt(Stop::late_hold);
    }
    return true;
  }

  // Stops the test: the actuators stop from the speed of the last command
  // (or, at a limit, hold it), then ramp to rest (RampDown); the loop goes on
  // until they are there. Real-time safe. The first reason is kept.
  bool halt(Stop why, int index = -1) noexcept {
    if (!ramp_started_) {
      if (stop_ == Stop::none || stop_ == why) {
        stop_ = why;
        stop_index_ = index;
      }
      ramp_started_ = true;
      // What the report needs, frozen: the loop goes on changing the rest.
      h_x_cmd_ = x_cmd_;
      h_strokes_ = strokes_;
      h_ext_ = to_vec(daq_.ext);
      h_k_ = k_;
      h_held_ = held_ticks_;
      node_.set_state(marths_SERVICE_HELD);
      const Transition tr = transition(machine_, why == Stop::done ? Input::end_of_record
                                                 : why == Stop::aborted ? Input::abort
                                                 : why == Stop::peer_lost || why == Stop::late_hold ? Input::peer_lost
                                                 : Input::interlock);
      if (tr.accepted) machine_ = tr.next;
      phase_atomic_.store(machine_.phase, std::memory_order_release);
      halted_.store(true, std::memory_order_release);
      Vec6 from{};
      for (int i = 0; i < 6; ++i) from[i] = command_.tick > 0 ? command_.stroke_cmd[i] : 0.0;
      // From motion, a stop along it (never a step in velocity); at a limit,
      // or on a command that could not be computed, a freeze: going on
      // would go on towards the limit.
      const bool freeze = why == Stop::pose_limit || why == Stop::stroke_limit || why == Stop::non_finite ||
                          why == Stop::velocity_limit ||
                          command_.tick == 0;
      ramp_.start(from, t_.controller.ramp_hold_s, t_.controller.ramp_velocity, t_.controller.ramp_acceleration,
                  1.0 / t_.control_rate_hz, freeze ? Vec6{} : stroke_vel_, t_.controller.stroke_limit);
    }
    return true;
  }

  bool ramp_tick() noexcept {
    Vec6 s{};
    if (!ramp_.next(s)) {
      const Transition tr = transition(machine_, Input::at_rest);
      if (tr.accepted) machine_ = tr.next;
      return false;
    }
    command_.tick = tick_;
    for (int i = 0; i < 6; ++i) command_.stroke_cmd[i] = s[i];
    command_.send_time_ns = wall_ns();
    if (command_writer_.write(command_)) command_stats_.samples.fetch_add(1, std::memory_order_relaxed);
    ++tick_;
    ++ramp_ticks_;
    return true;
  }

  // The slow-down's figures for the status thread. Real-time safe.
  void publish_pacer_stats() noexcept {
    const PacerStats& st = pacer_->stats();
    if (st.events > 0 && slow_events_.load(std::memory_order_relaxed) == 0)
      slow_first_step_.store(k_, std::memory_order_relaxed);
    slow_events_.store(st.events, std::memory_order_relaxed);
    slow_clips_.store(st.hard_clips, std::memory_order_relaxed);
    slow_stretch_s_.store(st.stretch_s, std::memory_order_relaxed);
    slow_stopped_s_.store(st.stopped_s, std::memory_order_relaxed);
    slow_min_rate_.store(st.min_rate, std::memory_order_relaxed);
  }

  // How much the test was stretched for late Targets: in ServiceStatus'
  // detail, and as an Event at the first slow-down, then at most every 5 s
  // while there are more, and at the end (`final`). The message ends in a
  // fixed form that marths run's summary reads back. Not real-time.
  void report_slow_down(bool final) {
    if (!pacer_) return;
    const std::uint64_t events = slow_events_.load(std::memory_order_relaxed);
    if (events == slow_reported_ && !(final && events > 0)) return;
    const std::string figures =
        fmt::format("{} slow-downs, stretched {:.3f} s ({:.3f} s at rest), lowest rate {:.3f}", events,
                    slow_stretch_s_.load(std::memory_order_relaxed), slow_stopped_s_.load(std::memory_order_relaxed),
                    slow_min_rate_.load(std::memory_order_relaxed));
    node_.set_detail("late Targets: " + figures);
    const std::int64_t now = monotonic_ns();
    if (!final && slow_reported_ > 0 && now - slow_reported_ns_ < 5'000'000'000) return;
    const std::string tail = fmt::format(
        "[events={} stretch_s={:.3f} stopped_s={:.3f} min_rate={:.3f} clips={}]", events,
        slow_stretch_s_.load(std::memory_order_relaxed), slow_stopped_s_.load(std::memory_order_relaxed),
        slow_min_rate_.load(std::memory_order_relaxed), slow_clips_.load(std::memory_order_relaxed));
    const std::string what =
        final ? fmt::format("late Targets slowed the test (|rate'| <= {:.3g}/s, |rate''| <= {:.3g}/s^2): {}",
                            pacer_->max_rate_change(), pacer_->max_rate_accel(), figures)
              : fmt::format("late Targets since step {}: {}", slow_first_step_.load(std::memory_order_relaxed),
                            figures);
    node_.event(final ? marths_SEVERITY_WARNING : marths_SEVERITY_INFO, "slow_down", what + " " + tail, k_);
    slow_reported_ = events;
    slow_reported_ns_ = now;
  }

  // A state machine input from outside the loop (before the start).
  void apply(Input in) {
    const Transition tr = transition(machine_, in);
    if (tr.accepted) machine_ = tr.next;
    phase_atomic_.store(machine_.phase, std::memory_order_release);
  }

  // How long a hold or a resume takes: long enough that the rate's change
  // adds at most ramp_acceleration to the path's own acceleration at the
  // stroke speed of the moment (|rate'| <= 1.5 / T), at least 0.25 s.
  double hold_duration() const noexcept {
    double v = 0.0;
    for (double x : stroke_speed_) v = std::max(v, x);
    return std::clamp(1.5 * v / t_.controller.ramp_acceleration, 0.25, 2.0);
  }

  // TestControl after the start: hold, resume, abort. Real-time safe (a
  // refusal is flagged and reported by the status thread).
  void poll_commands() noexcept {
    marths_TestControl c;
    while (node_.next_command(c)) {
      if (c.command == marths_CMD_START) continue;  // the START we run on (transient-local)
      const Input in = c.command == marths_CMD_HOLD ? Input::hold
                       : c.command == marths_CMD_RESUME ? Input::resume
                                                        : Input::abort;
      if (ramp_started_) continue;  // already stopping
      const Transition tr = transition(machine_, in);
      if (!tr.accepted) {
        refused_input_.store(static_cast<int>(in), std::memory_order_relaxed);
        refusal_.store(tr.refusal, std::memory_order_release);
        continue;
      }
      machine_ = tr.next;
      const double dt = 1.0 / t_.control_rate_hz;
      switch (tr.action) {
        case Action::slow_to_rest:
          hold_step_ = k_;
          rate_.change_to(0.0, hold_duration(), dt);
          node_.set_state(marths_SERVICE_HELD);
          break;
        case Action::speed_up:
          rate_.change_to(1.0, hold_duration_resume_, dt);
          node_.set_state(marths_SERVICE_RUNNING);
          break;
        case Action::ramp_to_rest:
          // Operator's abort: slow down along the path first (numsub keeps
          // answering until it has stopped), then the ramp to zero.
          stopping_ = true;
          if (rate_.rate() > 0.0) rate_.change_to(0.0, hold_duration(), dt);
          node_.set_state(marths_SERVICE_HELD);
          break;
        default: break;
      }
      if (tr.action == Action::slow_to_rest) hold_duration_resume_ = std::max(0.25, hold_duration());
      // Before the phase (release): a state published with this phase
      // carries this command's seq or a later one.
      command_seq_.store(c.seq, std::memory_order_relaxed);
      phase_atomic_.store(machine_.phase, std::memory_order_release);
    }
  }

  bool at_rest_on_path() const noexcept {
    return machine_.phase == Phase::held && rate_.settled() && rate_.rate() == 0.0;
  }

  // Realtime: a peer whose liveliness lease expired is gone, not late.
  void check_liveliness() noexcept {
    if (ramp_started_) return;
    if (have_target_ && target_reader_.alive_writers() == 0) {
      lost_topic_ = "Target";
      lost_by_lease_ = true;
      halt(Stop::peer_lost);
    }
    if (have_daq_ && daq_reader_.alive_writers() == 0) daq_lost_ = true;
  }

  static bool all_finite(const double (&a)[6]) noexcept {
    for (double x : a)
      if (!std::isfinite(x)) return false;
    return true;
  }

  static Vec6 to_vec(const double (&a)[6]) noexcept {
    Vec6 v;
    for (int i = 0; i < 6; ++i) v[i] = a[i];
    return v;
  }

  enum class Daq { ok, none, lost };

  Daq read_daq(std::uint64_t expected_command, bool blocking) noexcept {
    const std::int64_t start = blocking ? monotonic_ns() : 0;
    for (;;) {
      marths_DaqSample s;
      while (daq_reader_.take(s)) {
        if (s.site != t_.site) continue;
        daq_stats_.samples.fetch_add(1, std::memory_order_relaxed);
        if (s.test_hash != t_.hash) {
          if (bad_daq_ == Stop::none) {
            bad_daq_ = Stop::foreign_sample;
            bad_topic_ = "DaqSample";
            bad_hash_ = s.test_hash;
          }
          continue;  // never measured
        }
        if (!all_finite(s.stroke) || !all_finite(s.force) || !all_finite(s.ext)) {
          if (bad_daq_ == Stop::none) {
            bad_daq_ = Stop::non_finite_input;
            bad_topic_ = "DaqSample";
            bad_step_ = s.tick;
          }
          continue;
        }
        if (s.command_tick > 0 && s.command_tick == command_.tick) {
          daq_stats_.latency.add(wall_ns() - s.command_send_time_ns);
        }
        if (have_daq_ && s.tick > daq_.tick + 1) {
          daq_stats_.index_gaps.fetch_add(static_cast<std::uint32_t>(s.tick - daq_.tick - 1),
                                          std::memory_order_relaxed);
        }
        daq_ = s;
        have_daq_ = true;
      }
      if (have_daq_ && daq_.command_tick >= expected_command) return Daq::ok;
      if (daq_lost_) {
        stop_ = Stop::peer_lost;
        lost_topic_ = "DaqSample";
        lost_by_lease_ = true;
        return Daq::lost;
      }
      if (!blocking) {
        if (have_daq_) {
          ++stale_daq_;
          return Daq::ok;
        }
        if (static_cast<double>(++no_daq_ticks_) * 1e9 / t_.control_rate_hz > static_cast<double>(timeout_ns_)) {
          stop_ = Stop::peer_lost;
          lost_topic_ = "DaqSample";
          return Daq::lost;
        }
        return Daq::none;
      }
      if (bad_daq_ != Stop::none) return Daq::ok;  // the tick halts on it
      if (monotonic_ns() - start > timeout_ns_) {
        stop_ = Stop::peer_lost;
        lost_topic_ = "DaqSample";
        return Daq::lost;
      }
      if (daq_reader_.alive_writers() == 0) {
        stop_ = Stop::peer_lost;
        lost_topic_ = "DaqSample";
        lost_by_lease_ = true;
        return Daq::lost;
      }
      daq_ws_.wait(DDS_MSECS(5));
    }
  }

  void drain_targets() noexcept {
    marths_Target s;
    while (target_reader_.take(s)) {
      if (s.site != t_.site) continue;
      target_stats_.samples.fetch_add(1, std::memory_order_relaxed);
      if (s.test_hash != t_.hash) {
        // Checked first: nothing of a foreign sample is used, not even its
        // last_step.
        if (bad_target_ == Stop::none) {
          bad_target_ = Stop::foreign_sample;
          bad_topic_ = "Target";
          bad_hash_ = s.test_hash;
          bad_step_ = s.step;
        }
        continue;
      }
      bool finite = std::isfinite(s.t);
      for (int i = 0; i < 6; ++i)
        finite = finite && std::isfinite(s.x[i]) && std::isfinite(s.v[i]) && std::isfinite(s.a[i]);
      if (!finite) {
        // A non-finite target is never commanded, nor any of its fields
        // used: numsub is broken (or an intruder writes), so the test stops.
        ++non_finite_targets_;
        if (bad_target_ == Stop::none) {
          bad_target_ = Stop::non_finite_input;
          bad_topic_ = "Target";
          bad_step_ = s.step;
        }
        continue;
      }
      if (have_target_ && s.step > last_target_step_ + 1) {
        target_stats_.index_gaps.fetch_add(static_cast<std::uint32_t>(s.step - last_target_step_ - 1),
                                           std::memory_order_relaxed);
      }
      // Restoring(k) out -> Target(k+1) in: numsub's turnaround, a round trip.
      if (s.step == restoring_.step + 1 && restoring_.send_time_ns != 0) {
        target_stats_.latency.add(wall_ns() - restoring_.send_time_ns);
      }
      last_target_step_ = s.step;
      n_steps_ = s.last_step;
      have_target_ = true;
      ring_[s.step % kRing] = to_step_target(s);
      ring_send_ns_[s.step % kRing] = s.send_time_ns;
    }
    if (!interp_.has_next() && ring_has(k_ + 1)) interp_.set_next(ring_at(k_ + 1));
  }

  bool ring_has(std::uint64_t step) const noexcept { return ring_[step % kRing].step == step; }
  const StepTarget& ring_at(std::uint64_t step) const noexcept { return ring_[step % kRing]; }

  // Blocking wait for Target(step) (step 0 at start, and lockstep).
  bool wait_target(std::uint64_t step) noexcept {
    const std::int64_t start = monotonic_ns();
    for (;;) {
      drain_targets();
      if (ring_has(step) && last_target_step_ >= step) {
        return true;
      }
      if (bad_target_ != Stop::none) {
        stop_ = bad_target_;
        return false;
      }
      if (monotonic_ns() - start > (step == 0 ? 2 * timeout_ns_ : timeout_ns_)) {
        stop_ = Stop::peer_lost;
        lost_topic_ = "Target";
        return false;
      }
      if (step == 0 && node_.abort_requested()) {
        stop_ = Stop::aborted;
        return false;
      }
      if (have_target_ && target_reader_.alive_writers() == 0) {
        stop_ = Stop::peer_lost;
        lost_topic_ = "Target";
        lost_by_lease_ = true;
        return false;
      }
      target_ws_.wait(DDS_MSECS(5));
    }
  }

  void send_restoring(const StepTarget& target) noexcept {
    restoring_.step = target.step;
    for (int i = 0; i < 6; ++i) {
      restoring_.x_meas[i] = x_meas_[i];
      restoring_.r_meas[i] = r_meas_[i];
      restoring_.x_cmd[i] = x_cmd_[i];
    }
    restoring_.target_send_time_ns = ring_send_ns_[target.step % kRing];
    restoring_.send_time_ns = wall_ns();
    if (restoring_writer_.write(restoring_)) restoring_stats_.samples.fetch_add(1, std::memory_order_relaxed);
  }

  void publish_state(marths_TestPhase phase, const std::string& reason) {
    marths_TestState s{};
    copy_bounded(s.test, t_.name);
    s.site = t_.site;
    s.phase = phase;
    s.step = k_;
    s.test_hash = t_.hash;
    s.send_time_ns = wall_ns();
    copy_bounded(s.reason, reason);
    s.command_seq = command_seq_.load(std::memory_order_relaxed);
    (void)state_writer_.write(s);
  }

  int stop_and_report() {
    if (late_targets_ > 0 || stale_daq_ > 0) {
      node_.event(marths_SEVERITY_WARNING, "late_samples",
                  fmt::format("{} intervals began without their Target in time; {} ticks used an older DAQ scan",
                              late_targets_, stale_daq_),
                  k_);
    }
    if (non_finite_targets_ > 0) {
      node_.event(marths_SEVERITY_ERROR, "non_finite",
                  fmt::format("{} Target samples had non-finite values and were not commanded", non_finite_targets_), k_);
    }
    if (fb_.active()) {
      const Vec6& z = fb_.integral();
      node_.log(fmt::format("feedback (LQG, {} states): {} ticks with a DOF at its limit; integral of the error at the "
                            "end [{:.3g} {:.3g} {:.3g} {:.3g} {:.3g} {:.3g}] m s / rad s",
                            fb_.states(), fb_.limited_ticks(), z[0], z[1], z[2], z[3], z[4], z[5]));
      if (fb_.limited_ticks() > 0) {
        node_.event(marths_SEVERITY_WARNING, "feedback_limit",
                    fmt::format("the feedback was at its limit (+-[{:g} {:g} {:g}] m, [{:g} {:g} {:g}] rad) for {} ticks",
                                fb_.limit()[0], fb_.limit()[1], fb_.limit()[2], fb_.limit()[3], fb_.limit()[4],
                                fb_.limit()[5], fb_.limited_ticks()),
                    k_);
      }
    }
    {
      std::lock_guard lock(state_mutex_);  // the status thread reports too
      report_slow_down(true);
    }
    const bool ok = stop_ == Stop::done;
    const std::string reason = report_halt();
    if (ramp_started_) {
      node_.log(fmt::format("actuators {} in {} ticks after holding {:g} s (velocity <= {:g}, acceleration <= {:g})",
                            ramp_.active() ? "NOT brought to rest (plant lost)" : "ramped to rest", ramp_ticks_,
                            t_.controller.ramp_hold_s, t_.controller.ramp_velocity, t_.controller.ramp_acceleration));
    }
    {
      std::lock_guard lock(state_mutex_);
      phase_atomic_.store(ok ? Phase::done : Phase::aborted);
      published_phase_ = ok ? Phase::done : Phase::aborted;
      publish_state(ok ? marths_PHASE_DONE : marths_PHASE_ABORTED, reason);
    }
    node_.finish(ok ? marths_SERVICE_DONE : marths_SERVICE_FAILED,
                 {&command_writer_, &restoring_writer_, &state_writer_});
    command_writer_.unregister(command_);
    restoring_writer_.unregister(restoring_);
    return ok ? 0 : 3;
  }

  // The Event of why the test stops, once: from the status thread as soon as
  // the loop halts (the loop itself must not format or publish), or at the
  // end at the latest. Returns the reason.
  std::string report_halt() {
    std::lock_guard lock(halt_mutex_);
    if (halt_reported_) return halt_reason_;
    halt_reported_ = true;
    const bool ok = stop_ == Stop::done;
    std::string reason = describe(stop_);
    static const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};
    if (stop_ == Stop::pose_limit) {
      reason = fmt::format("{}: {} command {:.6g}, limit {:.6g} (m or rad); holding the last command", reason,
                           kDof[stop_index_], h_x_cmd_[stop_index_], t_.controller.pose_limit[stop_index_]);
      node_.event(marths_SEVERITY_FATAL, "interlock", reason, h_k_);
    } else if (stop_ == Stop::stroke_limit || stop_ == Stop::non_finite) {
      reason = fmt::format("{}: actuator {} command {:.6g} m, limit {:.6g} m; holding the last command",
                           reason, stop_index_, h_strokes_[stop_index_], t_.controller.stroke_limit[stop_index_]);
      node_.event(marths_SEVERITY_FATAL, "interlock", reason, h_k_);
    } else if (stop_ == Stop::velocity_limit) {
      reason = fmt::format("{}: actuator {} would move at {:.6g} m/s, limit {:.6g} m/s; holding the last command",
                           reason, stop_index_, h_velocity_, t_.controller.velocity_limit);
      node_.event(marths_SEVERITY_FATAL, "interlock", reason, h_k_);
    } else if (stop_ == Stop::peer_lost) {
      const std::string who = std::string(lost_topic_) == "Target" ? "numsub" : "the plant";
      reason = lost_by_lease_
                   ? fmt::format("{} gone: its {} writer lost its liveliness (lease {:g} s) at step {}", who,
                                 lost_topic_, t_.qos.lease_s, h_k_)
                   : fmt::format("no {} within {:g} s ({} gone?)", lost_topic_, t_.qos.step_timeout_s, who);
      node_.event(marths_SEVERITY_ERROR, "peer_lost", reason, h_k_);
    } else if (stop_ == Stop::foreign_sample) {
      reason = fmt::format("{}: {} sample of definition {:016x}, this test is {:016x}; refused, holding the last "
                           "command, then ramping to rest",
                           reason, bad_topic_, bad_hash_, t_.hash);
      node_.event(marths_SEVERITY_FATAL, "foreign_sample", reason, h_k_);
    } else if (stop_ == Stop::non_finite_input) {
      reason = fmt::format("{}: {} index {} has a non-finite value; refused, holding the last command, then ramping "
                           "to rest",
                           reason, bad_topic_, bad_step_);
      node_.event(marths_SEVERITY_FATAL, "non_finite", reason, h_k_);
    } else if (stop_ == Stop::aborted) {
      reason = fmt::format("{} at step {}: slowed down along the path, then ramping to rest", reason, h_k_);
      node_.event(marths_SEVERITY_WARNING, "aborted", reason, h_k_);
    } else if (stop_ == Stop::late_hold) {
      reason = fmt::format("{}: no Target({}) after {} held ticks (last Target and Restoring: step {} and {})",
                           reason, h_k_ + 1, h_held_, h_k_, h_k_);
      node_.event(marths_SEVERITY_ERROR, "late_hold", reason, h_k_);
    } else if (stop_ == Stop::fk_failed) {
      reason = fmt::format("{}: no pose from string pots [{:.6g} {:.6g} {:.6g} {:.6g} {:.6g} {:.6g}] m", reason,
                           h_ext_[0], h_ext_[1], h_ext_[2], h_ext_[3], h_ext_[4], h_ext_[5]);
      node_.event(marths_SEVERITY_FATAL, "fk_failed", reason, h_k_);
    } else if (!ok) {
      node_.event(marths_SEVERITY_ERROR, "stopped", reason, h_k_);
    }
    halt_reason_ = reason;
    return reason;
  }

  // Status thread, a few times a second: publishes the phase as it changes
  // (ARMED, HELD, RUNNING again, RAMP_DOWN), refusals, and a halt while the
  // actuators are still ramping, so that others stop waiting and the Event is
  // recorded even if this process is killed before the ramp ends.
  void on_status() {
    std::lock_guard lock(state_mutex_);
    if (published_phase_ == Phase::idle) {
      if (node_.state() == marths_SERVICE_READY && machine_.phase == Phase::idle) {
        apply(Input::peers_ready);
        publish_state(marths_PHASE_ARMED, "every endpoint matched: waiting for START");
        published_phase_ = Phase::armed;
      }
      return;
    }
    if (published_phase_ == Phase::armed) return;  // main publishes RUNNING at the start
    report_slow_down(false);
    if (const char* why = refusal_.exchange(nullptr, std::memory_order_acquire)) {
      node_.event(marths_SEVERITY_WARNING, "refused",
                  fmt::format("TestControl {} refused in phase {}: {}",
                              to_string(static_cast<Input>(refused_input_.load())),
                              to_string(phase_atomic_.load()), why),
                  k_);
    }
    const Phase p = phase_atomic_.load(std::memory_order_acquire);
    const bool halted = halted_.load(std::memory_order_acquire);
    if (p == published_phase_ && !(halted && !ramp_state_published_)) return;
    if (is_final(p)) return;  // main publishes the final phase
    std::string reason;
    if (p == Phase::held) {
      reason = fmt::format("held by TestControl HOLD at step {}: slowing to rest along the path", hold_step_);
      node_.event(marths_SEVERITY_INFO, "held", reason, hold_step_);
    } else if (p == Phase::running) {
      reason = fmt::format("resumed at step {}", k_);
      node_.event(marths_SEVERITY_INFO, "resumed", reason, k_);
    } else if (p == Phase::ramp_down) {
      if (halted) {
        ramp_state_published_ = true;
        if (stop_ == Stop::done) {
          reason = "end of record: ramping to rest";
        } else {
          reason = report_halt();
        }
      } else {
        reason = "aborted by TestControl: slowing down along the path, then ramping to rest";
      }
    }
    publish_state(static_cast<marths_TestPhase>(p), reason);
    published_phase_ = p;
  }

  static constexpr std::size_t kRing = 64;
  static constexpr int kMinSlowDownTicks = 5;

  Node& node_;
  const TestDefinition& t_;
  const int n_;
  std::unique_ptr<kinematics::Kinematics> kin_;  // nominal geometry
  TargetInterpolator interp_;
  Compensator comp_;
  Feedback fb_;
  Vec6 fb_target_{};  // the previous tick's target: what x_meas of this tick answers

  dds::Writer<marths_ActuatorCommand> command_writer_;
  dds::Writer<marths_Restoring> restoring_writer_;
  dds::Writer<marths_TestState> state_writer_;
  dds::Reader<marths_Target> target_reader_;
  dds::Reader<marths_DaqSample> daq_reader_;
  dds::WaitSet target_ws_, daq_ws_;
  EndpointStats command_stats_, restoring_stats_, target_stats_, daq_stats_;

  std::int64_t timeout_ns_ = 0;
  std::uint64_t n_steps_ = 0;  // from Target.last_step
  std::array<StepTarget, kRing> ring_{};
  std::array<std::int64_t, kRing> ring_send_ns_{};
  bool have_target_ = false;
  std::uint64_t last_target_step_ = 0;

  marths_DaqSample daq_{};
  bool have_daq_ = false;
  marths_ActuatorCommand command_{};
  marths_Restoring restoring_{};

  std::uint64_t k_ = 0, tick_ = 1;
  double h_velocity_ = 0.0;
  double phase_ = 1.0;  // position in the interval, ticks (fractional while the rate changes)
  TimeRate rate_;
  MachineState machine_;  // owned by the loop thread once started
  std::atomic<Phase> phase_atomic_{Phase::idle};
  std::atomic<std::uint32_t> command_seq_{0};  // the last TestControl accepted
  std::mutex state_mutex_;  // TestState publication (status thread and main)
  Phase published_phase_ = Phase::idle;
  bool stopping_ = false;   // operator's abort: slowing down, then the ramp
  double hold_duration_resume_ = 0.25;
  std::uint64_t hold_step_ = 0;
  Vec6 stroke_vel_{}, stroke_speed_{};  // d stroke / dt of the last command, and its size
  std::atomic<int> refused_input_{-1};
  std::atomic<const char*> refusal_{nullptr};
  Stop bad_target_ = Stop::none, bad_daq_ = Stop::none;
  const char* bad_topic_ = "";
  std::uint64_t bad_hash_ = 0, bad_step_ = 0;
  bool lost_by_lease_ = false, daq_lost_ = false;
  bool restoring_sent_ = false, late_counted_ = false;
  int held_ticks_ = 0, max_held_ticks_ = 1;
  RampDown ramp_;
  bool ramp_started_ = false;
  // Late-Target slow-down (realtime): the loop's figures, for the status thread.
  std::optional<LateTargetPacer> pacer_;
  std::atomic<std::uint64_t> slow_events_{0}, slow_clips_{0}, slow_first_step_{0};
  std::atomic<double> slow_stretch_s_{0.0}, slow_stopped_s_{0.0}, slow_min_rate_{1.0};
  std::uint64_t slow_reported_ = 0;  // status thread: events in the last Event
  std::int64_t slow_reported_ns_ = 0;
  std::atomic<bool> halted_{false};
  std::mutex halt_mutex_;
  bool halt_reported_ = false, ramp_state_published_ = false;
  std::string halt_reason_;
  Vec6 h_x_cmd_{}, h_strokes_{}, h_ext_{};
  std::uint64_t h_k_ = 0;
  int h_held_ = 0;
  std::uint64_t ramp_ticks_ = 0;
  Vec6 x_meas_{}, r_meas_{}, x_cmd_{}, strokes_{};
  std::atomic<Stop> stop_{Stop::none};  // read by the status thread too
  int stop_index_ = -1;
  const char* lost_topic_ = "";
  std::uint64_t late_targets_ = 0, stale_daq_ = 0, non_finite_targets_ = 0, no_daq_ticks_ = 0;
};

}  // namespace
}  // namespace marths::controller

int main(int argc, char** argv) {
  return marths::service_main(argc, argv, "controller",
                              "marths-controller: the real-time loop, target interpolation and kinematics",
                              [](marths::Node& node) { return marths::controller::Controller(node).run(); });
}
