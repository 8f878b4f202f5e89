// plant: the emulated loading assembly behind DDS. It answers each
// ActuatorCommand with a DaqSample, as the lab's DAQ bridge will.
//   lockstep: one plant step per command, so the run is deterministic;
//   realtime: its own clock at the control rate, half a period after the
//             controller's; each tick applies the newest command (a late one
//             means the previous is held, as a servo-controller does).
// It stops when the controller publishes TestState DONE or ABORTED, or when
// commands stop arriving (the actuators then hold their last command).
// A command of another test definition or with a non-finite stroke is
// refused (the last good one is held) and reported at once; when the
// controller's liveliness lease expires the plant says so and holds, as a
// servo-controller does, until qos.step_timeout has passed.
#include <atomic>
#include <cmath>
#include <type_traits>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/node.hpp"
#include "common/dds/security.hpp"
#include "common/lbcb_geometry.hpp"
#include "services/plant/lbcb_config.hpp"
#include "services/plant/lbcb_plant.hpp"
#include "services/plant/plant_model.hpp"
#include "services/plant/uncertainty.hpp"

namespace marths::plant {
namespace {

std::array<ActuatorParams, 6> nominal_actuators(const TestDefinition& t) {
  std::array<ActuatorParams, 6> a{};
  for (int i = 0; i < 6; ++i) {
    const ActuatorConfig& c = t.plant.actuator[i];
    a[i] = {c.a1b0, c.a2, c.a3, c.beta1, c.beta2, c.kp, c.gain};
  }
  return a;
}

// The benchmark's sigmas; plant.uncertainty.stiffness_std in N/m on the x
// DOF's specimen (the axis model's interface, as in the benchmark's cases).
UncertaintySigma sigma_of(const TestDefinition& t) {
  UncertaintySigma s;
  s.stiffness_abs = t.plant.uncertainty_stiffness_std;
  s.stiffness_nominal = t.plant.model == "axis" ? t.plant.stiffness[0] : t.plant.column.lateral_stiffness;
  return s;
}

PlantParams params_from(const TestDefinition& t) {
  PlantParams p;
  for (int i = 0; i < 6; ++i) {
    const ActuatorConfig& a = t.plant.actuator[i];
    p.actuator[i] = {a.a1b0, a.a2, a.a3, a.beta1, a.beta2, a.kp, a.gain};
    p.specimen[i] = {t.plant.mass[i], t.plant.damping[i], t.plant.stiffness[i]};
    p.stroke[i] = {t.plant.stroke.range[i], t.plant.stroke.noise_std[i], t.plant.stroke.bits};
    p.force[i] = {t.plant.force.range[i], t.plant.force.noise_std[i], t.plant.force.bits};
    p.ext[i] = {t.plant.ext.range[i], t.plant.ext.noise_std[i], t.plant.ext.bits};
  }
  p.seed = t.plant.seed;
  if (t.plant.uncertainty) {  // as lbcb_params_from does for the box
    const UncertaintyDraw d = draw_uncertainty(t.plant.uncertainty_seed, p.actuator, sigma_of(t));
    apply_uncertainty(d, p.actuator);
    for (SpecimenParams& s : p.specimen) s.stiffness *= d.stiffness_factor;
  }
  return p;
}

AxisPlant make_model(const TestDefinition& t, const AxisPlant*) {
  return AxisPlant(params_from(t), 1.0 / t.control_rate_hz);
}
LbcbPlant make_model(const TestDefinition& t, const LbcbPlant*) {
  return LbcbPlant(lbcb_params_from(t), 1.0 / t.control_rate_hz);
}

// Model: AxisPlant or LbcbPlant, both with real-time safe step and measure.
template <typename Model>
class PlantNode {
  static constexpr bool kHasInterlock = std::is_same_v<Model, LbcbPlant>;

 public:
  explicit PlantNode(Node& node)
      : node_(node),
        t_(node.test()),
        plant_(make_model(t_, static_cast<const Model*>(nullptr))),
        daq_writer_(node.participant(), node.daq_topic, node.loop_qos(t_.control_rate_hz)),
        command_reader_(node.participant(), node.command_topic, node.loop_qos(t_.control_rate_hz)),
        state_reader_(node.participant(), node.state_topic, qos::state(t_.name)),
        ws_(node.participant()),
        intruder_watch_(node, command_reader_) {
    ws_.attach(command_reader_);
    node.watch(daq_writer_, daq_stats_);
    node.watch(command_reader_, command_stats_);
    daq_.site = t_.site;
    daq_.test_hash = t_.hash;
    timeout_ns_ = static_cast<std::int64_t>(t_.qos.step_timeout_s * 1e9);
  }

  ~PlantNode() { node_.stop_status(); }

  int run() {
    node_.set_status_hook([this] { report_refusals(); });
    node_.set_progress_unit("command ticks applied");
    node_.start_status();
    if (!node_.wait_for_start({&daq_writer_}, {&command_reader_})) {
      node_.finish(marths_SERVICE_FAILED, {});
      return 2;
    }
    if (t_.plant.uncertainty) {
      // What this plant drew: an Event (recorded, and logged).
      const std::string drew = describe(draw_uncertainty(t_.plant.uncertainty_seed, nominal_actuators(t_), sigma_of(t_)));
      node_.event(marths_SEVERITY_INFO, "plant_uncertainty", drew);
    }
    publish_scan();  // the rest state, before any command (command_tick 0)
    if (node_.mode() == Mode::lockstep) {
      run_lockstep();
    } else {
      for (const std::string& w : rt::configure_current_thread(
               {t_.realtime.priority, t_.realtime.plant_cpu, t_.realtime.lock_memory})) {
        node_.event(marths_SEVERITY_WARNING, "realtime", w);
      }
      const auto period = static_cast<std::int64_t>(std::llround(1e9 / t_.control_rate_hz));
      rt::PeriodicLoop loop(period, period / 2);
      node_.watch_loop(loop);
      last_command_ns_ = monotonic_ns();
      loop.run([this](std::uint64_t cycle) noexcept { return tick_realtime(cycle); });
    }
    return report();
  }

 private:
  void run_lockstep() {
    std::int64_t last = monotonic_ns();
    for (;;) {
      bool got = false;
      while (command_reader_.take(cmd_)) {
        if (cmd_.site != t_.site) continue;
        got = true;
        apply(cmd_);
      }
      if (got) {
        last = monotonic_ns();
        report_interlock();
        if (ramp_finished()) return;
        continue;
      }
      if (finished()) return;
      check_controller();
      if (monotonic_ns() - last > timeout_ns_) {
        lost_ = true;
        return;
      }
      ws_.wait(DDS_MSECS(20));
    }
  }

  bool tick_realtime(std::uint64_t cycle) noexcept {
    bool fresh = false;
    while (command_reader_.take(cmd_)) {
      if (cmd_.site != t_.site) continue;
      fresh = true;
      note_command(cmd_);
    }
    if (fresh) last_command_ns_ = monotonic_ns();
    else if (applied_tick_ > 0) ++held_ticks_;
    plant_.step(held_strokes_);
    publish_scan();
    if ((cycle & 63) == 63 && (finished() || ramp_finished())) return false;
    if ((cycle & 63) == 31) check_controller();
    if (monotonic_ns() - last_command_ns_ > timeout_ns_) {
      lost_ = true;
      return false;
    }
    return true;
  }

  // Real-time safe: the report is the status thread's.
  void check_controller() noexcept {
    if (applied_tick_ > 0 && command_reader_.alive_writers() == 0) controller_gone_.store(true);
  }

  // Status thread: what the loop refused or noticed, as Events at once.
  void report_refusals() {
    const std::uint64_t foreign = foreign_.load(std::memory_order_acquire);
    if (foreign != reported_foreign_) {
      reported_foreign_ = foreign;
      node_.event(marths_SEVERITY_FATAL, "foreign_sample",
                  fmt::format("{} ActuatorCommand(s) of definition {:016x} refused, this test is {:016x}; holding the "
                              "last good command",
                              foreign, foreign_hash_.load(), t_.hash),
                  applied_tick_);
    }
    const std::uint64_t rejected = rejected_.load(std::memory_order_acquire);
    if (rejected != reported_rejected_) {
      reported_rejected_ = rejected;
      node_.event(marths_SEVERITY_FATAL, "non_finite",
                  fmt::format("{} ActuatorCommand(s) with a non-finite stroke refused (last at tick {}); holding the "
                              "last good command",
                              rejected, rejected_tick_.load()),
                  applied_tick_);
    }
    if (controller_gone_.load() && !reported_gone_) {
      reported_gone_ = true;
      node_.event(marths_SEVERITY_ERROR, "peer_lost",
                  fmt::format("the controller is gone: its ActuatorCommand writer lost its liveliness (lease {:g} s) "
                              "after command {}; holding the last command for {:g} s",
                              t_.qos.lease_s, applied_tick_, t_.qos.step_timeout_s),
                  applied_tick_);
    }
  }

  void note_command(const marths_ActuatorCommand& c) noexcept {
    command_stats_.samples.fetch_add(1, std::memory_order_relaxed);
    if (c.test_hash != t_.hash) {
      foreign_hash_.store(c.test_hash, std::memory_order_relaxed);
      foreign_.fetch_add(1, std::memory_order_release);  // never applied, nor counted as the last command
      return;
    }
    if (applied_tick_ > 0 && c.tick > applied_tick_ + 1) {
      command_stats_.index_gaps.fetch_add(static_cast<std::uint32_t>(c.tick - applied_tick_ - 1),
                                          std::memory_order_relaxed);
    }
    command_stats_.latency.add(wall_ns() - c.send_time_ns);
    bool finite = true;
    for (double s : c.stroke_cmd) finite = finite && std::isfinite(s);
    if (!finite) {
      rejected_tick_.store(c.tick, std::memory_order_relaxed);
      rejected_.fetch_add(1, std::memory_order_release);  // never move on a non-finite command: keep the last one
      return;
    }
    for (int i = 0; i < 6; ++i) held_strokes_[i] = c.stroke_cmd[i];
    applied_tick_ = c.tick;
    applied_send_ns_ = c.send_time_ns;
  }

  void apply(const marths_ActuatorCommand& c) noexcept {
    note_command(c);
    plant_.step(held_strokes_);
    publish_scan();
  }

  // Real-time side: the first trip is copied and flagged; the Event is
  // published outside the loop (report_interlock) since that allocates.
  void note_interlock() noexcept {
    if constexpr (kHasInterlock) {
      if (plant_.interlock().tripped && !trip_flag_.load(std::memory_order_relaxed)) {
        trip_ = plant_.interlock();
        trip_flag_.store(true, std::memory_order_release);
      }
    }
  }

  void report_interlock() {
    if (!trip_flag_.load(std::memory_order_acquire) || trip_reported_) return;
    trip_reported_ = true;
    if constexpr (kHasInterlock) {
      static const char* kLeg[6] = {"X1", "X2", "Y1", "Z1", "Z2", "Z3"};
      static const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};
      const bool per_leg = trip_.reason == InterlockReason::kCommandStroke ||
                           trip_.reason == InterlockReason::kStroke ||
                           trip_.reason == InterlockReason::kCommandNotFinite;
      const char* where = trip_.index < 0 ? "-" : (per_leg ? kLeg[trip_.index] : kDof[trip_.index]);
      node_.event(marths_SEVERITY_FATAL, "interlock",
                  fmt::format("plant interlock at scan {}: {} on {}: {:.6g} past limit {:.6g}; holding, then "
                              "ramping to rest",
                              trip_.step, to_string(trip_.reason), where, trip_.value, trip_.limit),
                  applied_tick_);
    }
  }

  bool ramp_finished() const noexcept {
    if constexpr (kHasInterlock) return plant_.interlock().tripped && plant_.interlock().at_rest;
    return false;
  }

  void publish_scan() noexcept {
    note_interlock();
    plant_.measure(reading_);
    daq_.tick = scan_++;
    daq_.command_tick = applied_tick_;
    daq_.command_send_time_ns = applied_send_ns_;
    for (int i = 0; i < 6; ++i) {
      daq_.stroke[i] = reading_.stroke[i];
      daq_.force[i] = reading_.force[i];
      daq_.ext[i] = reading_.ext[i];
    }
    daq_.send_time_ns = wall_ns();
    if (daq_writer_.write(daq_)) daq_stats_.samples.fetch_add(1, std::memory_order_relaxed);
    node_.set_progress(applied_tick_, 0);
  }

  bool finished() noexcept {
    marths_TestState s;
    while (state_reader_.take(s)) {
      if (s.site != t_.site) continue;  // another interface's controller
      if (s.phase == marths_PHASE_DONE || s.phase == marths_PHASE_ABORTED) done_phase_ = s.phase;
    }
    // Not on TestControl ABORT: the controller may still be ramping the
    // actuators to rest; the plant follows the controller's TestState (or
    // stops when its commands stop).
    return done_phase_ != 0;
  }

  int report() {
    report_interlock();
    node_.stop_status();
    report_refusals();
    if (held_ticks_ > 0) {
      node_.event(marths_SEVERITY_INFO, "held_ticks",
                  fmt::format("{} plant ticks held the previous command (no new command in time)", held_ticks_));
    }
    if (lost_) {
      node_.event(marths_SEVERITY_ERROR, "peer_lost",
                  fmt::format("no ActuatorCommand for {:g} s: holding the last command and stopping",
                              t_.qos.step_timeout_s));
    }
    const bool ok = !lost_ && !trip_flag_.load() && done_phase_ == marths_PHASE_DONE;
    node_.finish(ok ? marths_SERVICE_DONE : marths_SERVICE_FAILED, {&daq_writer_});
    daq_writer_.unregister(daq_);
    return ok ? 0 : 3;
  }

  Node& node_;
  const TestDefinition& t_;
  Model plant_;
  dds::Writer<marths_DaqSample> daq_writer_;
  dds::Reader<marths_ActuatorCommand> command_reader_;
  dds::Reader<marths_TestState> state_reader_;
  dds::WaitSet ws_;
  security::IntruderWatch intruder_watch_;  // Event `intruder`: unsecured participants, a second command writer
  EndpointStats daq_stats_, command_stats_;

  marths_ActuatorCommand cmd_{};
  marths_DaqSample daq_{};
  DaqReading reading_{};
  Vec6 held_strokes_{};
  std::uint64_t scan_ = 0, applied_tick_ = 0, held_ticks_ = 0;
  std::atomic<std::uint64_t> rejected_{0}, rejected_tick_{0}, foreign_{0}, foreign_hash_{0};
  std::atomic<bool> controller_gone_{false};
  std::uint64_t reported_rejected_ = 0, reported_foreign_ = 0;
  bool reported_gone_ = false;
  std::int64_t applied_send_ns_ = 0, last_command_ns_ = 0, timeout_ns_ = 0;
  int done_phase_ = 0;
  bool lost_ = false;
  std::atomic<bool> trip_flag_{false};
  bool trip_reported_ = false;
  InterlockStatus trip_{};
};

}  // namespace
}  // namespace marths::plant

int main(int argc, char** argv) {
  return marths::service_main(argc, argv, "plant", "marths-plant: emulated servo-hydraulic actuators, specimen and DAQ",
                              [](marths::Node& node) {
                                if (node.test().plant.model == "axis")
                                  return marths::plant::PlantNode<marths::plant::AxisPlant>(node).run();
                                return marths::plant::PlantNode<marths::plant::LbcbPlant>(node).run();
                              });
}
