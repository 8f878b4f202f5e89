// controller: owns the clock of the loop. Each control tick it reads the
// plant's scan (read), runs the chain of the tick (ControllerLoop,
// controller_loop.hpp: target -> compensator -> feedback -> limits -> strokes,
// and the scan -> x_meas, r_meas) and writes the command and Restoring
// (write), as ros2_control's read -> update -> write. This node holds the
// DDS endpoints, the clock, the status thread and the Events; the chain knows
// none of them.
//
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
//
// The operator's tunables (parameters.hpp) are published as Parameter
// samples; a ParameterRequest is checked by the status thread (its hash, the
// name, the value's bounds), handed to the loop through a one-slot mailbox
// (three states in one atomic: no allocation, no lock in the loop) and
// applied at the next tick boundary, where the loop checks the test's state;
// the status thread then answers (ParameterReply), publishes the new value
// and an Event with the old and new values (code "parameter": recorded, and
// read back by marths run's summary).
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
#include "common/dds/node.hpp"
#include "services/controller/controller_loop.hpp"
#include "services/controller/controller_setup.hpp"
#include "services/controller/feedback.hpp"

namespace marths::controller {
namespace {

static_assert(static_cast<int>(When::any_time) == marths_PARAM_ANY_TIME &&
                  static_cast<int>(When::at_rest) == marths_PARAM_AT_REST &&
                  static_cast<int>(When::lower_any_time) == marths_PARAM_LOWER_ANY_TIME,
              "When mirrors marths_ParameterWhen");

static_assert(static_cast<int>(Phase::idle) == marths_PHASE_IDLE && static_cast<int>(Phase::armed) == marths_PHASE_ARMED &&
              static_cast<int>(Phase::running) == marths_PHASE_RUNNING && static_cast<int>(Phase::held) == marths_PHASE_HELD &&
              static_cast<int>(Phase::ramp_down) == marths_PHASE_RAMP_DOWN &&
              static_cast<int>(Phase::done) == marths_PHASE_DONE && static_cast<int>(Phase::aborted) == marths_PHASE_ABORTED,
              "Phase mirrors marths_TestPhase");
static_assert(kCommandStart == marths_CMD_START && kCommandHold == marths_CMD_HOLD &&
                  kCommandResume == marths_CMD_RESUME && kCommandAbort == marths_CMD_ABORT,
              "input_after_start reads marths_TestCommand");

Vec6 to_vec(const double (&a)[6]) noexcept {
  Vec6 v;
  for (int i = 0; i < 6; ++i) v[i] = a[i];
  return v;
}

TargetSample to_sample(const marths_Target& t) noexcept {
  TargetSample s;
  s.target.step = t.step;
  s.target.x = to_vec(t.x);
  s.target.v = to_vec(t.v);
  s.target.a = to_vec(t.a);
  s.last_step = t.last_step;
  s.t = t.t;
  s.test_hash = t.test_hash;
  return s;
}

DaqScan to_scan(const marths_DaqSample& d) noexcept {
  DaqScan s;
  s.tick = d.tick;
  s.command_tick = d.command_tick;
  s.test_hash = d.test_hash;
  s.stroke = to_vec(d.stroke);
  s.force = to_vec(d.force);
  s.ext = to_vec(d.ext);
  return s;
}

class Controller {
 public:
  explicit Controller(Node& node)
      : node_(node),
        t_(node.test()),
        n_(t_.ticks_per_step()),
        loop_(make_loop(t_, node.mode())),
        command_writer_(node.participant(), node.command_topic, node.loop_qos(t_.control_rate_hz)),
        restoring_writer_(node.participant(), node.restoring_topic, node.loop_qos(t_.step_rate_hz(), 1024)),
        state_writer_(node.participant(), node.state_topic, qos::state(t_.name)),
        target_reader_(node.participant(), node.target_topic, node.loop_qos(t_.step_rate_hz(), 1024)),
        daq_reader_(node.participant(), node.daq_topic, node.loop_qos(t_.control_rate_hz)),
        param_topic_(node.participant(), topic::kParameter),
        request_topic_(node.participant(), topic::kParameterRequest),
        reply_topic_(node.participant(), topic::kParameterReply),
        param_writer_(node.participant(), param_topic_, qos::state(t_.name)),
        reply_writer_(node.participant(), reply_topic_, qos::request(t_.name)),
        request_reader_(node.participant(), request_topic_, qos::request(t_.name)),
        target_ws_(node.participant()),
        daq_ws_(node.participant()) {
    target_ws_.attach(target_reader_);
    daq_ws_.attach(daq_reader_);
    node.watch(command_writer_, command_stats_);
    node.watch(restoring_writer_, restoring_stats_);
    node.watch(target_reader_, target_stats_);
    node.watch(daq_reader_, daq_stats_);
    timeout_ns_ = static_cast<std::int64_t>(t_.qos.step_timeout_s * 1e9);
    command_.site = t_.site;
    command_.test_hash = t_.hash;
    restoring_.site = t_.site;
    restoring_.test_hash = t_.hash;
  }

  ~Controller() { node_.stop_status(); }

  int run() {
    // Which geometry the kinematics runs on: a calibration changes the
    // result (the paper example: 9.005 % with the small box's calibration,
    // 8.958 % nominal), so the log says which one was loaded.
    if (t_.plant.model == "axis") {
      node_.log("kinematics: one actuator per DOF (plant.model axis)");
    } else if (!t_.controller.calibration.empty()) {
      node_.log(fmt::format("kinematics: the calibrated geometry of {} (controller.calibration)",
                            t_.controller.calibration.string()));
    } else {
      node_.log(fmt::format("kinematics: the nominal geometry of {} (no controller.calibration)",
                            t_.plant.lbcb.pins.string()));
    }
    for (const ParamSpec& sp : kParams) {
      if (offered(sp.id, loop_.feedback().active(), loop_.compensator_active())) publish_param(sp, 0, 0.0, 0, 0, 0);
    }
    if (t_.controller.compensation == "benchmark_sample") {
      const Section1& l = loop_.sample().lead();
      const Section1& c = loop_.sample().pi();
      static const char* const names[6] = {"x", "y", "z", "rx", "ry", "rz"};
      std::string dofs;
      for (std::size_t d = 0; d < 6; ++d)
        if (loop_.sample().driven()[d]) dofs += std::string(dofs.empty() ? "" : " ") + names[d];
      node_.log(fmt::format("compensation: the RTHS benchmark's sample controller, PI(G_T x_t - x_m), Tustin at {:g} Hz: "
                            "lead [{:.9g}, {:.9g}] / [1, {:.9g}], PI [{:.9g}, {:.9g}] / [1, {:.9g}]; on {}",
                            t_.control_rate_hz, l.b0, l.b1, l.a1, c.b0, c.b1, c.a1, dofs));
    }
    node_.set_status_hook([this] { on_status(); });
    node_.start_status();
    publish_state(marths_PHASE_IDLE, "waiting for peers");
    // The breakdown's writer before the start: its discovery is not traffic
    // during the test's first ticks. Published once the loop is watched.
    if (node_.mode() == Mode::realtime) node_.watch_breakdown(breakdown_, {"DaqSample", "Target"});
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
      loop_started_ = true;  // parameters change at the loop's ticks from now on
      publish_state(marths_PHASE_RUNNING, "");
      published_phase_ = Phase::running;
    }

    // Step 0 starts the first interval; wait for it in both modes.
    if (const Stop why = wait_target(0); why != Stop::none) {
      fail(why);
      return stop_and_report();
    }
    loop_.begin();
    const LateTargetPacer* pacer = loop_.state().pacer ? &*loop_.state().pacer : nullptr;
    if (node_.mode() == Mode::lockstep) {
      const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / t_.control_rate_hz));
      while (tick(true)) {
        if ((loop_.state().tick & 255) == 0) poll_commands();
        // Lockstep ramps run faster than the status thread's period: say
        // RAMP_DOWN (and why) before the ramp ends, as in realtime.
        if (halted_.load(std::memory_order_relaxed) && !ramp_state_published_) on_status();
        // Held at rest: keep commanding the same position, at the control
        // rate rather than as fast as the machine goes.
        if (loop_.at_rest_on_path()) std::this_thread::sleep_for(period);
      }
    } else {
      for (const std::string& w : rt::configure_current_thread(
               {t_.realtime.priority, t_.realtime.controller_cpu, t_.realtime.lock_memory})) {
        node_.event(marths_SEVERITY_WARNING, "realtime", w);
      }
      if (pacer && pacer->stop_distance(1.0) >= n_ - 3) {
        node_.event(marths_SEVERITY_WARNING, "slow_down",
                    fmt::format("controller.slow_down_time {:g} s: a stop from the nominal rate takes {:.1f} control "
                                "ticks, {} or more of the step's {}: every Target not there by the interval's "
                                "second tick will slow the test",
                                t_.controller.slow_down_time_s, pacer->stop_distance(1.0), n_ - 3, n_));
      } else if (!pacer && t_.controller.slow_down) {
        node_.log(fmt::format("slow-down for late Targets off: {} control ticks per step, fewer than {} (a late "
                              "Target holds the interval's end at once)", n_, kMinSlowDownTicks));
      }
      // A member, not a local: the node's status thread, and the last
      // status that stop_and_report publishes, read it after the loop ends.
      rt::PeriodicLoop& loop = rt_loop_.emplace(static_cast<std::int64_t>(std::llround(1e9 / t_.control_rate_hz)), 0);
      node_.watch_loop(loop);
      loop.run([this](std::uint64_t cycle) noexcept {
        breakdown_.begin(monotonic_ns());
        if ((cycle & 255) == 255) poll_commands();
        if ((cycle & 63) == 63) check_liveliness();
        const bool go_on = tick(false);
        breakdown_.end();
        return go_on;
      });
      node_.log(fmt::format("realtime loop: {} cycles, {} overruns, wake-up late p99 {:.1f} us max {:.1f} us",
                            loop.cycles(), loop.overruns(),
                            static_cast<double>(loop.wake_late_histogram().quantile(0.99)) / 1e3,
                            static_cast<double>(loop.wake_late_histogram().max()) / 1e3));
    }
    return stop_and_report();
  }

 private:
  // One control tick, read -> update -> write; false when the loop must stop
  // (stop_ says why). Real-time safe when blocking is false.
  // Each part's time goes to the tick's breakdown (read: the DDS takes and
  // the waits for a sample; compute; write: the DDS writes).
  bool tick(bool blocking) noexcept {
    using B = rt::TickBreakdown;
    poll_param();
    breakdown_.lap(B::kCompute, monotonic_ns());
    const Daq daq = read_daq(loop_.state().tick - 1, blocking);
    breakdown_.lap(B::kRead, monotonic_ns());
    switch (daq) {
      case Daq::ok: break;
      case Daq::none: return true;  // no scan yet: nothing to measure, command nothing
      case Daq::lost: return false;  // no plant: nothing can be moved any more
    }
    TickOutputs out;
    Status st = loop_.read(daq_, out);
    breakdown_.lap(B::kCompute, monotonic_ns());
    if (out.restoring) {
      send_restoring(out);
      node_.set_progress(loop_.state().k + 1, loop_.state().n_steps + 1);
      breakdown_.lap(B::kWrite, monotonic_ns());
    }
    if (st == Status::next) {
      drain_targets();
      breakdown_.lap(B::kRead, monotonic_ns());
      st = loop_.update(out);
      breakdown_.lap(B::kCompute, monotonic_ns());
      if (st == Status::need_target) {
        const Stop why = wait_target(loop_.state().k + 1);
        breakdown_.lap(B::kRead, monotonic_ns());
        st = why == Stop::none ? loop_.update_waited(out) : loop_.halt(why);
        breakdown_.lap(B::kCompute, monotonic_ns());
      }
    }
    if (out.command) {
      write_command(out);
      breakdown_.lap(B::kWrite, monotonic_ns());
    }
    after_tick();
    breakdown_.lap(B::kCompute, monotonic_ns());
    return st != Status::at_rest;
  }

  // What the other threads read of the loop: its stop, the halt (once) and
  // the slow-down's figures. Real-time safe.
  void after_tick() noexcept {
    stop_.store(loop_.stop(), std::memory_order_relaxed);
    if (loop_.halted() && !halted_.load(std::memory_order_relaxed)) {
      node_.set_state(marths_SERVICE_HELD);
      phase_atomic_.store(loop_.phase(), std::memory_order_release);
      halted_.store(true, std::memory_order_release);
    }
    if (const AdaptiveStroke& a = loop_.adaptive(); a.active()) {
      // Each change of state, latched at its tick with the step and the
      // coefficients held while frozen, for the status thread's Events: a
      // freeze shorter than the status period (a late Target) is recorded
      // too, and the record shows that the coefficients did not move. At a
      // freeze they are this tick's (kept from now on); at the resumption
      // the previous tick's, still in adapt_c_ (this tick's estimate has
      // already moved them by a rate step). The filters' settling after a
      // freeze is part of the freeze.
      int f = static_cast<int>(a.frozen());
      if (f == static_cast<int>(Freeze::settling) && adapt_last_ >= 0) f = adapt_last_;
      if (a.ticks() > 0 && f != adapt_last_) {  // from its first update: before it, no state
        adapt_last_ = f;
        const std::uint64_t n = adapt_written_.load(std::memory_order_relaxed);
        AdaptChange& c = adapt_ring_[n % kAdaptRing];
        c.why.store(f, std::memory_order_relaxed);
        c.step.store(loop_.state().k, std::memory_order_relaxed);
        for (std::size_t i = 0; i < 6; ++i)
          for (int j = 0; j < 3; ++j) {
            const std::size_t k = i * 3 + static_cast<std::size_t>(j);
            c.c[k].store(f == static_cast<int>(Freeze::none) ? adapt_c_[k].load(std::memory_order_relaxed)
                                                              : a.coefficients()[i][j],
                         std::memory_order_relaxed);
          }
        adapt_written_.store(n + 1, std::memory_order_release);
      }
      adapt_frozen_.store(static_cast<int>(a.frozen()), std::memory_order_relaxed);
      adapt_step_.store(loop_.state().k, std::memory_order_relaxed);
      for (std::size_t i = 0; i < 6; ++i)
        for (int j = 0; j < 3; ++j) adapt_c_[i * 3 + static_cast<std::size_t>(j)].store(a.coefficients()[i][j], std::memory_order_relaxed);
    }
    const LoopState& s = loop_.state();
    if (!s.pacer) return;
    const PacerStats& st = s.pacer->stats();
    slow_first_step_.store(s.slow_first_step, std::memory_order_relaxed);
    slow_events_.store(st.events, std::memory_order_relaxed);
    slow_clips_.store(st.hard_clips, std::memory_order_relaxed);
    slow_stretch_s_.store(st.stretch_s, std::memory_order_relaxed);
    slow_stopped_s_.store(st.stopped_s, std::memory_order_relaxed);
    slow_min_rate_.store(st.min_rate, std::memory_order_relaxed);
  }

  // The actuator-space adaptation's coefficients, per actuator: gain (%),
  // lead (ms), and with lead2 lead^2 (ms^2). An Event's message holds 255
  // characters: the Events carry gain and lead, the log all three.
  static std::string adaptation_coefficients(const std::array<std::atomic<double>, 18>& c, bool lead2) {
    std::string g, l, l2;
    for (std::size_t i = 0; i < 6; ++i) {
      g += fmt::format("{}{:.2f}", i ? " " : "", 100.0 * c[i * 3].load(std::memory_order_relaxed));
      l += fmt::format("{}{:.3f}", i ? " " : "", 1e3 * c[i * 3 + 1].load(std::memory_order_relaxed));
      l2 += fmt::format("{}{:.3f}", i ? " " : "", 1e6 * c[i * 3 + 2].load(std::memory_order_relaxed));
    }
    return lead2 ? fmt::format("gain [{}] %, lead [{}] ms, lead^2 [{}] ms^2", g, l, l2)
                 : fmt::format("gain [{}] %, lead [{}] ms", g, l);
  }

  // Status thread (state_mutex_ held): an Event each time the adaptation
  // freezes (by its reason) or adapts again, with the step and the
  // coefficients of the tick it changed at (after_tick latches them); the
  // filters' settling after a freeze is part of the freeze. final: its
  // state at the end, and the log.
  void report_adaptation(bool final) {
    const AdaptiveStroke& a = loop_.adaptive();
    if (!a.active()) return;
    const std::uint64_t written = adapt_written_.load(std::memory_order_acquire);
    if (written - adapt_read_ > kAdaptRing) {
      node_.event(marths_SEVERITY_WARNING, "adaptation",
                  fmt::format("{} changes of the adaptation's state not reported (more than {} between two reports)",
                              written - kAdaptRing - adapt_read_, kAdaptRing),
                  adapt_step_.load(std::memory_order_relaxed));
      adapt_read_ = written - kAdaptRing;
    }
    for (; adapt_read_ < written; ++adapt_read_) {
      const AdaptChange& c = adapt_ring_[adapt_read_ % kAdaptRing];
      const int f = c.why.load(std::memory_order_relaxed);
      const std::uint64_t step = c.step.load(std::memory_order_relaxed);
      const std::string coeffs = adaptation_coefficients(c.c, false);
      // Lapped while it was read: not what that tick latched.
      if (adapt_written_.load(std::memory_order_acquire) - adapt_read_ >= kAdaptRing) continue;
      node_.event(marths_SEVERITY_INFO, "adaptation",
                  fmt::format("{} at step {}; {}", describe(static_cast<Freeze>(f)), step, coeffs), step);
    }
    if (!final) return;
    const std::uint64_t step = adapt_step_.load(std::memory_order_relaxed);
    const std::string counts = fmt::format(
        "{}; {} of {} ticks estimated, {} frozen; first frozen at tick: interlock {}, hold {}, late Target {}, "
        "feedforward {}, stopped {}",
        describe(a.frozen()), a.updates(), a.ticks(), a.frozen_ticks(), a.first_frozen(Freeze::interlock),
        a.first_frozen(Freeze::hold), a.first_frozen(Freeze::late_target), a.first_frozen(Freeze::feedforward),
        a.first_frozen(Freeze::stopped));
    node_.log(fmt::format("actuator-space adaptation at the end: {}; {}", adaptation_coefficients(adapt_c_, true), counts));
    node_.event(marths_SEVERITY_INFO, "adaptation_end", counts, step);
  }

  // A change the status thread posted: applied (or refused) here, between
  // two ticks. Real-time safe.
  void poll_param() noexcept {
    if (mailbox_.load(std::memory_order_acquire) != kPosted) return;
    param_refusal_ = loop_.change(param_change_, param_applied_);
    param_time_ns_ = wall_ns();
    mailbox_.store(kAnswered, std::memory_order_release);
  }

  // Status thread (state_mutex_ held): the answer of the change the loop
  // took, then the next request. Before the start the loop does not tick
  // and the change is applied here; after its end it is refused.
  void handle_params() {
    if (mailbox_.load(std::memory_order_acquire) == kAnswered) {
      answer_param();
      mailbox_.store(kEmpty, std::memory_order_release);
    }
    if (mailbox_.load(std::memory_order_acquire) != kEmpty) return;  // one at a time
    marths_ParameterRequest r;
    while (request_reader_.take(r)) {
      param_request_ = r;
      param_applied_ = ParamApplied{};
      if (r.test_hash != t_.hash) {
        reply_param(false, fmt::format("the request is for definition {:016x}, this test is {:016x}", r.test_hash,
                                       t_.hash));
        continue;
      }
      const ParamSpec* sp = find_param(r.name);
      if (!sp || !offered(sp->id, loop_.feedback().active(), loop_.compensator_active())) {
        std::string names;
        for (const ParamSpec& o : kParams)
          if (offered(o.id, loop_.feedback().active(), loop_.compensator_active())) names += std::string(" ") + o.name;
        reply_param(false, fmt::format("{}: no such parameter in this test (it has:{})", r.name, names));
        continue;
      }
      if (std::string why = check_value(*sp, r.value, loop_.tunables()); !why.empty()) {
        reply_param(false, why);
        continue;
      }
      param_change_ = {sp->id, r.value};
      if (!loop_started_ || loop_done_) {
        param_refusal_ = loop_done_ ? Refusal::over : loop_.change(param_change_, param_applied_);
        param_time_ns_ = wall_ns();
        answer_param();
        continue;
      }
      mailbox_.store(kPosted, std::memory_order_release);  // the loop answers at its next tick
      return;
    }
  }

  void answer_param() {
    const ParamSpec& sp = spec(param_change_.id);
    const ParamApplied& a = param_applied_;
    if (param_refusal_ != Refusal::none) {
      std::string why = fmt::format("{} = {:g} {} refused: {}", sp.name, param_change_.value, sp.unit,
                                    describe(param_refusal_));
      if (param_refusal_ == Refusal::below_speed)
        why += fmt::format(" (actuator {} moves at {:.6g} m/s)", a.index, a.speed);
      else if (param_refusal_ == Refusal::not_at_rest || param_refusal_ == Refusal::raise_not_at_rest)
        why += fmt::format("; the test is {}", to_string(loop_.phase()));
      reply_param(false, why);
      return;
    }
    publish_param(sp, param_request_.seq, a.old_value, a.step, a.tick, param_time_ns_);
    // The Event ends in a fixed form that marths run's summary reads back
    // (within the Event's 255 characters for any name and value).
    const std::string what =
        fmt::format("{} {:g} -> {:g} {} at step {}{}, request {}", sp.name, a.old_value, a.new_value, sp.unit, a.step,
                    sp.ramped ? fmt::format(", ramped over {:g} s", kParamRampS) : std::string(), param_request_.seq);
    node_.event(marths_SEVERITY_INFO, "parameter",
                fmt::format("{} [name={} old={:.12g} new={:.12g} step={} tick={}]", what, sp.name, a.old_value,
                            a.new_value, a.step, a.tick),
                a.step);
    reply_param(true, what);
  }

  void reply_param(bool accepted, const std::string& reason) {
    marths_ParameterReply rep{};
    copy_bounded(rep.test, t_.name);
    copy_bounded(rep.service, node_.service());
    rep.site = t_.site;
    rep.seq = param_request_.seq;
    rep.test_hash = t_.hash;
    rep.accepted = accepted;
    copy_bounded(rep.name, std::string(param_request_.name));
    rep.old_value = param_applied_.old_value;
    rep.new_value = accepted ? param_applied_.new_value : param_request_.value;
    rep.step = accepted ? param_applied_.step : loop_.state().k;
    copy_bounded(rep.reason, reason);
    rep.send_time_ns = wall_ns();
    (void)reply_writer_.write(rep);
    if (!accepted) node_.event(marths_SEVERITY_WARNING, "parameter_refused", reason, rep.step);
  }

  void publish_param(const ParamSpec& sp, std::uint32_t seq, double previous, std::uint64_t step, std::uint64_t tick,
                     std::int64_t when_ns) {
    marths_Parameter p{};
    copy_bounded(p.service, node_.service());
    p.site = t_.site;
    copy_bounded(p.name, std::string(sp.name));
    p.test_hash = t_.hash;
    p.value = loop_.tunables().get(sp.id);
    copy_bounded(p.unit, std::string(sp.unit));
    p.min = sp.min;
    p.max = sp.max;
    p.min_exclusive = sp.min_exclusive;
    p.when = static_cast<marths_ParameterWhen>(sp.when);
    p.ramp_s = sp.ramped ? kParamRampS : 0.0;
    p.change_seq = seq;
    p.previous = seq == 0 ? p.value : previous;
    p.step = step;
    p.tick = tick;
    p.change_time_ns = when_ns;
    p.send_time_ns = wall_ns();
    (void)param_writer_.write(p);
  }

  // The test stops without a ramp (nothing moved, or the plant is gone).
  void fail(Stop why) noexcept {
    loop_.fail(why);
    stop_.store(why, std::memory_order_relaxed);
  }

  void write_command(const TickOutputs& out) noexcept {
    command_.tick = out.command_tick;
    for (int i = 0; i < 6; ++i) command_.stroke_cmd[i] = out.stroke_cmd[i];
    command_.send_time_ns = wall_ns();
    if (command_writer_.write(command_)) command_stats_.samples.fetch_add(1, std::memory_order_relaxed);
  }

  void send_restoring(const TickOutputs& out) noexcept {
    restoring_.step = out.restoring_step;
    for (int i = 0; i < 6; ++i) {
      restoring_.x_meas[i] = out.x_meas[i];
      restoring_.r_meas[i] = out.r_meas[i];
      restoring_.x_cmd[i] = out.x_cmd[i];
    }
    restoring_.target_send_time_ns = ring_send_ns_[out.restoring_step % LoopState::kRing];
    restoring_.send_time_ns = wall_ns();
    if (restoring_writer_.write(restoring_)) restoring_stats_.samples.fetch_add(1, std::memory_order_relaxed);
  }

  // A state machine input from outside the loop (before the start).
  void apply(Input in) {
    loop_.apply(in);
    phase_atomic_.store(loop_.phase(), std::memory_order_release);
  }

  // TestControl after the start: hold, resume, abort. Real-time safe (a
  // refusal is flagged and reported by the status thread).
  void poll_commands() noexcept {
    marths_TestControl c;
    while (node_.next_command(c)) {
      Input in = Input::abort;
      if (!input_after_start(c.command, in)) continue;  // the START we run on (transient-local)
      const Transition tr = loop_.control(in);
      if (!tr.accepted) {
        if (tr.refusal) {  // none: already stopping
          refused_input_.store(static_cast<int>(in), std::memory_order_relaxed);
          refusal_.store(tr.refusal, std::memory_order_release);
        }
        continue;
      }
      if (tr.action == Action::slow_to_rest || tr.action == Action::ramp_to_rest) node_.set_state(marths_SERVICE_HELD);
      if (tr.action == Action::speed_up) node_.set_state(marths_SERVICE_RUNNING);
      // Before the phase (release): a state published with this phase
      // carries this command's seq or a later one.
      command_seq_.store(c.seq, std::memory_order_relaxed);
      phase_atomic_.store(loop_.phase(), std::memory_order_release);
    }
  }

  // Realtime: a peer whose liveliness lease expired is gone, not late.
  void check_liveliness() noexcept {
    if (loop_.halted()) return;
    if (loop_.state().have_target && target_reader_.alive_writers() == 0) {
      lost_topic_ = "Target";
      lost_by_lease_ = true;
      loop_.halt(Stop::peer_lost);
      after_tick();
    }
    if (have_daq_ && daq_reader_.alive_writers() == 0) daq_lost_ = true;
  }

  enum class Daq { ok, none, lost };

  Daq lost(const char* topic, bool by_lease) noexcept {
    fail(Stop::peer_lost);
    lost_topic_ = topic;
    if (by_lease) lost_by_lease_ = true;
    return Daq::lost;
  }

  Daq read_daq(std::uint64_t expected_command, bool blocking) noexcept {
    const std::int64_t start = blocking ? monotonic_ns() : 0;
    for (;;) {
      marths_DaqSample s;
      dds_sample_info_t info;
      while (daq_reader_.take(s, &info)) {
        breakdown_.delivered(0, info.source_timestamp, wall_ns());
        if (s.site != t_.site) continue;
        daq_stats_.samples.fetch_add(1, std::memory_order_relaxed);
        const DaqScan scan = to_scan(s);
        if (loop_.check_scan(scan) != Accept::ok) continue;  // never measured
        if (s.command_tick > 0 && s.command_tick == command_.tick) {
          daq_stats_.latency.add(wall_ns() - s.command_send_time_ns);
        }
        if (have_daq_ && s.tick > daq_.tick + 1) {
          daq_stats_.index_gaps.fetch_add(static_cast<std::uint32_t>(s.tick - daq_.tick - 1),
                                          std::memory_order_relaxed);
        }
        daq_ = scan;
        have_daq_ = true;
      }
      if (have_daq_ && daq_.command_tick >= expected_command) return Daq::ok;
      if (daq_lost_) return lost("DaqSample", true);
      if (!blocking) {
        if (have_daq_) {
          ++stale_daq_;
          return Daq::ok;
        }
        if (static_cast<double>(++no_daq_ticks_) * 1e9 / t_.control_rate_hz > static_cast<double>(timeout_ns_)) {
          return lost("DaqSample", false);
        }
        return Daq::none;
      }
      if (loop_.state().bad_daq != Stop::none) return Daq::ok;  // the tick halts on it
      if (monotonic_ns() - start > timeout_ns_) return lost("DaqSample", false);
      if (daq_reader_.alive_writers() == 0) return lost("DaqSample", true);
      daq_ws_.wait(DDS_MSECS(5));
    }
  }

  void drain_targets() noexcept {
    marths_Target s;
    dds_sample_info_t info;
    while (target_reader_.take(s, &info)) {
      breakdown_.delivered(1, info.source_timestamp, wall_ns());
      if (s.site != t_.site) continue;
      target_stats_.samples.fetch_add(1, std::memory_order_relaxed);
      const bool had_target = loop_.state().have_target;
      const std::uint64_t last_step = loop_.state().last_target_step;
      if (loop_.offer_target(to_sample(s)) != Accept::ok) continue;
      if (had_target && s.step > last_step + 1) {
        target_stats_.index_gaps.fetch_add(static_cast<std::uint32_t>(s.step - last_step - 1),
                                           std::memory_order_relaxed);
      }
      // Restoring(k) out -> Target(k+1) in: numsub's turnaround, a round trip.
      if (s.step == restoring_.step + 1 && restoring_.send_time_ns != 0) {
        target_stats_.latency.add(wall_ns() - restoring_.send_time_ns);
      }
      ring_send_ns_[s.step % LoopState::kRing] = s.send_time_ns;
    }
    loop_.commit_targets();
  }

  // Blocking wait for Target(step) (step 0 at start, and lockstep); returns
  // why it failed, or Stop::none.
  Stop wait_target(std::uint64_t step) noexcept {
    const std::int64_t start = monotonic_ns();
    for (;;) {
      drain_targets();
      if (loop_.has_target(step)) return Stop::none;
      if (loop_.state().bad_target != Stop::none) return loop_.state().bad_target;
      if (monotonic_ns() - start > (step == 0 ? 2 * timeout_ns_ : timeout_ns_)) {
        lost_topic_ = "Target";
        return Stop::peer_lost;
      }
      if (step == 0 && node_.abort_requested()) return Stop::aborted;
      if (loop_.state().have_target && target_reader_.alive_writers() == 0) {
        lost_topic_ = "Target";
        lost_by_lease_ = true;
        return Stop::peer_lost;
      }
      target_ws_.wait(DDS_MSECS(5));
    }
  }

  void publish_state(marths_TestPhase phase, const std::string& reason) {
    marths_TestState s{};
    copy_bounded(s.test, t_.name);
    s.site = t_.site;
    s.phase = phase;
    s.step = loop_.state().k;
    s.test_hash = t_.hash;
    s.send_time_ns = wall_ns();
    copy_bounded(s.reason, reason);
    s.command_seq = command_seq_.load(std::memory_order_relaxed);
    (void)state_writer_.write(s);
  }

  // How much the test was stretched for late Targets: in ServiceStatus'
  // detail, and as an Event at the first slow-down, then at most every 5 s
  // while there are more, and at the end (`final`). The message ends in a
  // fixed form that marths run's summary reads back. Not real-time.
  void report_slow_down(bool final) {
    if (!loop_.state().pacer) return;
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
                            loop_.state().pacer->max_rate_change(), loop_.state().pacer->max_rate_accel(), figures)
              : fmt::format("late Targets since step {}: {}", slow_first_step_.load(std::memory_order_relaxed),
                            figures);
    node_.event(final ? marths_SEVERITY_WARNING : marths_SEVERITY_INFO, "slow_down", what + " " + tail,
                loop_.state().k);
    slow_reported_ = events;
    slow_reported_ns_ = now;
  }

  int stop_and_report() {
    stop_.store(loop_.stop(), std::memory_order_relaxed);
    {
      // The loop ticks no more: a change it has not taken is refused.
      std::lock_guard lock(state_mutex_);
      loop_done_ = true;
      if (mailbox_.load(std::memory_order_acquire) == kPosted) {
        param_refusal_ = Refusal::over;
        mailbox_.store(kAnswered, std::memory_order_release);
      }
      handle_params();
    }
    if (loop_.state().late_targets > 0 || stale_daq_ > 0) {
      node_.event(marths_SEVERITY_WARNING, "late_samples",
                  fmt::format("{} intervals began without their Target in time; {} ticks used an older DAQ scan",
                              loop_.state().late_targets, stale_daq_),
                  loop_.state().k);
    }
    if (loop_.state().non_finite_targets > 0) {
      node_.event(marths_SEVERITY_ERROR, "non_finite",
                  fmt::format("{} Target samples had non-finite values and were not commanded",
                              loop_.state().non_finite_targets),
                  loop_.state().k);
    }
    if (const Feedback& fb = loop_.feedback(); fb.active()) {
      const Vec6& z = fb.integral();
      node_.log(fmt::format("feedback (LQG, {} states): {} ticks with a DOF at its limit; integral of the error at the "
                            "end [{:.3g} {:.3g} {:.3g} {:.3g} {:.3g} {:.3g}] m s / rad s",
                            fb.states(), fb.limited_ticks(), z[0], z[1], z[2], z[3], z[4], z[5]));
      if (fb.limited_ticks() > 0) {
        node_.event(marths_SEVERITY_WARNING, "feedback_limit",
                    fmt::format("the feedback was at its limit (+-[{:g} {:g} {:g}] m, [{:g} {:g} {:g}] rad) for {} ticks",
                                fb.limit()[0], fb.limit()[1], fb.limit()[2], fb.limit()[3], fb.limit()[4],
                                fb.limit()[5], fb.limited_ticks()),
                    loop_.state().k);
      }
    }
    {
      std::lock_guard lock(state_mutex_);  // the status thread reports too
      report_slow_down(true);
      report_adaptation(true);
    }
    const bool ok = stop_ == Stop::done;
    const std::string reason = report_halt();
    if (loop_.halted()) {
      node_.log(fmt::format("actuators {} in {} ticks after holding {:g} s (velocity <= {:g}, acceleration <= {:g})",
                            loop_.state().ramp.active() ? "NOT brought to rest (plant lost)" : "ramped to rest",
                            loop_.state().ramp_ticks,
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
    const HaltSnapshot& h = loop_.state().halt;
    if (const std::optional<std::string> why = interlock_reason(t_, stop_, h)) {
      reason = *why;
      node_.event(marths_SEVERITY_FATAL, "interlock", reason, h.k);
    } else if (stop_ == Stop::peer_lost) {
      const std::string who = std::string(lost_topic_) == "Target" ? "numsub" : "the plant";
      reason = lost_by_lease_
                   ? fmt::format("{} gone: its {} writer lost its liveliness (lease {:g} s) at step {}", who,
                                 lost_topic_, t_.qos.lease_s, h.k)
                   : fmt::format("no {} within {:g} s ({} gone?)", lost_topic_, t_.qos.step_timeout_s, who);
      node_.event(marths_SEVERITY_ERROR, "peer_lost", reason, h.k);
    } else if (stop_ == Stop::foreign_sample) {
      reason = fmt::format("{}: {} sample of definition {:016x}, this test is {:016x}; refused, holding the last "
                           "command, then ramping to rest",
                           reason, loop_.state().refused.topic, loop_.state().refused.hash, t_.hash);
      node_.event(marths_SEVERITY_FATAL, "foreign_sample", reason, h.k);
    } else if (stop_ == Stop::non_finite_input) {
      reason = fmt::format("{}: {} index {} has a non-finite value; refused, holding the last command, then ramping "
                           "to rest",
                           reason, loop_.state().refused.topic, loop_.state().refused.step);
      node_.event(marths_SEVERITY_FATAL, "non_finite", reason, h.k);
    } else if (stop_ == Stop::aborted) {
      reason = fmt::format("{} at step {}: slowed down along the path, then ramping to rest", reason, h.k);
      node_.event(marths_SEVERITY_WARNING, "aborted", reason, h.k);
    } else if (stop_ == Stop::late_hold) {
      reason = fmt::format("{}: no Target({}) after {} held ticks (last Target and Restoring: step {} and {})",
                           reason, h.k + 1, h.held_ticks, h.k, h.k);
      node_.event(marths_SEVERITY_ERROR, "late_hold", reason, h.k);
    } else if (stop_ == Stop::fk_failed) {
      reason = fmt::format("{}: no pose from string pots [{:.6g} {:.6g} {:.6g} {:.6g} {:.6g} {:.6g}] m", reason,
                           h.ext[0], h.ext[1], h.ext[2], h.ext[3], h.ext[4], h.ext[5]);
      node_.event(marths_SEVERITY_FATAL, "fk_failed", reason, h.k);
    } else if (!ok) {
      node_.event(marths_SEVERITY_ERROR, "stopped", reason, h.k);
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
    handle_params();
    if (published_phase_ == Phase::idle) {
      if (node_.state() == marths_SERVICE_READY && loop_.phase() == Phase::idle) {
        apply(Input::peers_ready);
        publish_state(marths_PHASE_ARMED, "every endpoint matched: waiting for START");
        published_phase_ = Phase::armed;
      }
      return;
    }
    if (published_phase_ == Phase::armed) return;  // main publishes RUNNING at the start
    report_slow_down(false);
    report_adaptation(false);
    if (const char* why = refusal_.exchange(nullptr, std::memory_order_acquire)) {
      node_.event(marths_SEVERITY_WARNING, "refused",
                  fmt::format("TestControl {} refused in phase {}: {}",
                              to_string(static_cast<Input>(refused_input_.load())),
                              to_string(phase_atomic_.load()), why),
                  loop_.state().k);
    }
    const Phase p = phase_atomic_.load(std::memory_order_acquire);
    const bool halted = halted_.load(std::memory_order_acquire);
    if (p == published_phase_ && !(halted && !ramp_state_published_)) return;
    if (is_final(p)) return;  // main publishes the final phase
    std::string reason;
    if (p == Phase::held) {
      reason = fmt::format("held by TestControl HOLD at step {}: slowing to rest along the path",
                           loop_.state().hold_step);
      node_.event(marths_SEVERITY_INFO, "held", reason, loop_.state().hold_step);
    } else if (p == Phase::running) {
      reason = fmt::format("resumed at step {}", loop_.state().k);
      node_.event(marths_SEVERITY_INFO, "resumed", reason, loop_.state().k);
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

  Node& node_;
  std::optional<rt::PeriodicLoop> rt_loop_;  // realtime mode, from the loop's start
  const TestDefinition& t_;
  const int n_;
  ControllerLoop loop_;  // the chain of a tick; the loop thread's once started

  dds::Writer<marths_ActuatorCommand> command_writer_;
  dds::Writer<marths_Restoring> restoring_writer_;
  dds::Writer<marths_TestState> state_writer_;
  dds::Reader<marths_Target> target_reader_;
  dds::Reader<marths_DaqSample> daq_reader_;
  dds::Topic<marths_Parameter> param_topic_;
  dds::Topic<marths_ParameterRequest> request_topic_;
  dds::Topic<marths_ParameterReply> reply_topic_;
  dds::Writer<marths_Parameter> param_writer_;
  dds::Writer<marths_ParameterReply> reply_writer_;
  dds::Reader<marths_ParameterRequest> request_reader_;
  dds::WaitSet target_ws_, daq_ws_;
  EndpointStats command_stats_, restoring_stats_, target_stats_, daq_stats_;
  rt::TickBreakdown breakdown_;  // the loop's thread writes, the status thread reads

  std::int64_t timeout_ns_ = 0;
  std::array<std::int64_t, LoopState::kRing> ring_send_ns_{};  // Target.send_time_ns per step
  DaqScan daq_{};  // the last scan accepted
  bool have_daq_ = false;
  marths_ActuatorCommand command_{};
  marths_Restoring restoring_{};

  // What the status thread reads of the loop.
  std::atomic<Phase> phase_atomic_{Phase::idle};
  std::atomic<std::uint32_t> command_seq_{0};  // the last TestControl accepted
  std::atomic<Stop> stop_{Stop::none};
  std::atomic<bool> halted_{false};
  std::atomic<int> refused_input_{-1};
  std::atomic<const char*> refusal_{nullptr};
  std::atomic<std::uint64_t> slow_events_{0}, slow_clips_{0}, slow_first_step_{0};
  std::atomic<double> slow_stretch_s_{0.0}, slow_stopped_s_{0.0}, slow_min_rate_{1.0};
  // The adaptation's state for the status thread (after_tick), and what it reported.
  std::atomic<int> adapt_frozen_{0};
  std::atomic<std::uint64_t> adapt_step_{0};
  std::array<std::atomic<double>, 18> adapt_c_{};
  // Its changes of state, latched by the loop's thread (after_tick) in a
  // ring that the status thread reads behind it (report_adaptation).
  struct AdaptChange {
    std::atomic<int> why{0};
    std::atomic<std::uint64_t> step{0};
    std::array<std::atomic<double>, 18> c{};
  };
  static constexpr std::uint64_t kAdaptRing = 16;
  std::array<AdaptChange, kAdaptRing> adapt_ring_{};
  std::atomic<std::uint64_t> adapt_written_{0};
  int adapt_last_ = -1;            // loop thread: none yet, the first tick's state is a change
  std::uint64_t adapt_read_ = 0;   // status thread

  // The parameter mailbox: the status thread fills the change and posts
  // it; the loop applies it and answers; the status thread publishes.
  static constexpr int kEmpty = 0, kPosted = 1, kAnswered = 2;
  std::atomic<int> mailbox_{kEmpty};
  ParamChange param_change_{};
  ParamApplied param_applied_{};
  Refusal param_refusal_ = Refusal::none;
  std::int64_t param_time_ns_ = 0;
  marths_ParameterRequest param_request_{};  // status thread only
  bool loop_started_ = false, loop_done_ = false;  // under state_mutex_

  std::mutex state_mutex_;  // TestState publication (status thread and main)
  Phase published_phase_ = Phase::idle;
  std::uint64_t slow_reported_ = 0;  // status thread: events in the last Event
  std::int64_t slow_reported_ns_ = 0;
  std::mutex halt_mutex_;
  bool halt_reported_ = false, ramp_state_published_ = false;
  std::string halt_reason_;

  const char* lost_topic_ = "";
  bool lost_by_lease_ = false, daq_lost_ = false;
  std::uint64_t stale_daq_ = 0, no_daq_ticks_ = 0;
};

}  // namespace
}  // namespace marths::controller

int main(int argc, char** argv) {
  return marths::service_main(argc, argv, "controller",
                              "marths-controller: the real-time loop, target interpolation and kinematics",
                              [](marths::Node& node) { return marths::controller::Controller(node).run(); });
}
