// plant: the physical end of the loop behind DDS. It answers each
// ActuatorCommand with a DaqSample through its hardware interface
// (hardware_interface.hpp): the emulator (plant.model lbcb or axis,
// emulator_hardware.hpp) or a real-time target over UDP (plant.model udp,
// udp_hardware.hpp); the node drives only the interface and cannot tell
// them apart.
//   lockstep: one write and one read per command, so the run is deterministic;
//   realtime: its own clock at the control rate, half a period after the
//             controller's; each tick applies the newest command (a late one
//             means the previous is held, as a servo-controller does).
// It stops when the controller publishes TestState DONE or ABORTED, or when
// commands stop arriving (the actuators then hold their last command).
// A command of another test definition or with a non-finite stroke is
// refused (the last good one is held) and reported at once; when the
// controller's liveliness lease expires the plant says so and holds, as a
// servo-controller does, until qos.step_timeout has passed. When the
// hardware faults and has no scan any more (a lost or interlocked target) the
// plant publishes nothing more, goes on writing at the control rate while
// the interface holds and ramps to rest, and stops: the controller sees its
// plant gone.
// With plant.reference on (a calibration pass), the emulated LBCB's
// reference instrument publishes the platform's true pose within its
// accuracy on ReferencePose every 1/plant.reference.rate of the test's time
// (scan ticks, so that lockstep and realtime give the same record).
#include <atomic>
#include <cmath>
#include <memory>
#include <mutex>
#include <optional>
#include <random>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/node.hpp"
#include "common/dds/security.hpp"
#include "common/lbcb_geometry.hpp"
#include "services/plant/command_check.hpp"
#include "services/plant/emulated_instrument.hpp"
#include "services/plant/emulator_hardware.hpp"
#include "services/plant/hardware_interface.hpp"
#include "services/plant/udp_hardware.hpp"
#include "services/plant/uncertainty.hpp"

namespace marths::plant {
namespace {

// The component behind the plant, constructed (its description checked) and
// configured: what may fail fails here, before anything is matched.
std::unique_ptr<HardwareInterface> make_hardware(const TestDefinition& t, Mode mode) {
  std::unique_ptr<HardwareInterface> hw;
  if (t.plant.backend == "udp") hw = std::make_unique<UdpHardware>(t, mode == Mode::lockstep);
  else hw = make_emulator(t);
  hw->configure();
  return hw;
}

class PlantNode {
 public:
  explicit PlantNode(Node& node)
      : node_(node),
        t_(node.test()),
        hw_(make_hardware(t_, node.mode())),
        daq_writer_(node.participant(), node.daq_topic, node.loop_qos(t_.control_rate_hz)),
        command_reader_(node.participant(), node.command_topic, node.loop_qos(t_.control_rate_hz)),
        state_reader_(node.participant(), node.state_topic, qos::state(t_.name)),
        ws_(node.participant()),
        intruder_watch_(node, command_reader_),
        reference_topic_(node.participant(), topic::kReferencePose) {
    const auto& ref = t_.plant.reference;
    Vec6 probe{};
    if (ref.enabled && hw_->true_pose(probe)) {
      qos::LoopTopic q;
      q.period_s = 1.0 / ref.rate_hz;
      q.deadline_factor = 0.0;  // an observer's topic: nothing waits on it
      q.depth = std::max(64, static_cast<int>(std::ceil(ref.rate_hz)));
      q.lease_s = t_.qos.lease_s;
      q.partition = t_.name;
      reference_writer_.emplace(node.participant(), reference_topic_, qos::loop_topic(q));
      node.watch(*reference_writer_, reference_stats_);
      reference_.site = t_.site;
      copy_bounded(reference_.instrument, ref.instrument);
      reference_.test_hash = t_.hash;
      reference_.accuracy_translation = ref.translation_accuracy;
      reference_.accuracy_rotation = ref.rotation_accuracy;
      reference_every_ = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(t_.control_rate_hz / ref.rate_hz)));
      reference_rng_.seed(ref.seed);
    }
    ws_.attach(command_reader_);
    node.watch(daq_writer_, daq_stats_);
    node.watch(command_reader_, command_stats_);
    daq_.site = t_.site;
    daq_.test_hash = t_.hash;
    timeout_ns_ = static_cast<std::int64_t>(t_.qos.step_timeout_s * 1e9);
  }

  ~PlantNode() {
    node_.stop_status();
    hw_->deactivate();
  }

  int run() {
    node_.log(hw_->describe());
    node_.set_status_hook([this] {
      report_refusals();
      report_hardware();
    });
    node_.set_progress_unit("command ticks applied");
    node_.start_status();
    // The first scan (the start position) before anything is matched: a
    // target that is not there, or not at rest, stops the test before it starts.
    try {
      hw_->activate();
    } catch (const std::exception& e) {
      node_.event(marths_SEVERITY_FATAL, "hardware", e.what());
      node_.finish(marths_SERVICE_FAILED, {});
      return 2;
    }
    // The breakdown's writer before the start: its discovery is not traffic
    // during the test's first ticks. Published once the loop is watched.
    if (node_.mode() == Mode::realtime) node_.watch_breakdown(breakdown_, {"ActuatorCommand", ""});
    if (!node_.wait_for_start({&daq_writer_}, {&command_reader_})) {
      node_.finish(marths_SERVICE_FAILED, {});
      return 2;
    }
    if (t_.plant.uncertainty && t_.plant.backend == "emulator") {
      // What this plant drew: an Event (recorded, and logged).
      const std::string drew = describe(draw_uncertainty(t_.plant.uncertainty_seed, nominal_actuators(t_), uncertainty_sigma_of(t_)));
      node_.event(marths_SEVERITY_INFO, "plant_uncertainty", drew);
    }
    publish_scan();  // the rest state, before any command (command_tick 0)
    const auto period = static_cast<std::int64_t>(std::llround(1e9 / t_.control_rate_hz));
    if (node_.mode() == Mode::lockstep) {
      if (!no_scan_) run_lockstep();
    } else {
      for (const std::string& w : rt::configure_current_thread(
               {t_.realtime.priority, t_.realtime.plant_cpu, t_.realtime.lock_memory})) {
        node_.event(marths_SEVERITY_WARNING, "realtime", w);
      }
      // A member: the status thread reads the loop's figures until report().
      loop_.emplace(period, period / 2);
      node_.watch_loop(*loop_);
      last_command_ns_ = monotonic_ns();
      if (!no_scan_) loop_->run([this](std::uint64_t cycle) noexcept { return tick_realtime(cycle); });
    }
    if (no_scan_) drive_to_rest(period);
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
        if (no_scan_) return;
      }
      if (got) {
        last = monotonic_ns();
        report_hardware();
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

  // The tick's breakdown: read (taking the commands), compute (the
  // hardware's write and scan: the emulator's physics), write (DaqSample).
  bool tick_realtime(std::uint64_t cycle) noexcept {
    using B = rt::TickBreakdown;
    breakdown_.begin(monotonic_ns());
    bool fresh = false;
    dds_sample_info_t info;
    while (command_reader_.take(cmd_, &info)) {
      breakdown_.delivered(0, info.source_timestamp, wall_ns());
      if (cmd_.site != t_.site) continue;
      fresh = true;
      note_command(cmd_);
    }
    const std::int64_t read_ns = monotonic_ns();
    breakdown_.lap(B::kRead, read_ns);
    if (fresh) last_command_ns_ = read_ns;
    else if (applied_tick_ > 0) ++held_ticks_;
    write_held();
    publish_scan(&breakdown_);
    breakdown_.end();
    if (no_scan_) return false;
    if ((cycle & 63) == 63 && (finished() || ramp_finished())) return false;
    if ((cycle & 63) == 31) check_controller();
    if (monotonic_ns() - last_command_ns_ > timeout_ns_) {
      lost_ = true;
      return false;
    }
    return true;
  }

  // The hardware has no scan any more: nothing more is published, and the
  // interface holds and ramps to rest by itself at the control rate. Bounded:
  // a ramp that would not end (it always does) stops after 10 minutes.
  void drive_to_rest(std::int64_t period) {
    node_.set_state(marths_SERVICE_HELD);
    report_hardware();
    rt::PeriodicLoop loop(period, period / 2);
    const auto limit = static_cast<std::uint64_t>(600.0 * t_.control_rate_hz);
    loop.run([this, limit](std::uint64_t cycle) noexcept {
      write_held();
      return !hw_->at_rest() && cycle < limit;
    });
    report_hardware();
  }

  void write_held() noexcept {
    HardwareCommand c;
    c.tick = applied_tick_;
    c.stroke_cmd = held_strokes_;
    (void)hw_->write(c);
  }

  // Real-time safe: the report is the status thread's.
  void check_controller() noexcept {
    if (applied_tick_ > 0 && command_reader_.alive_writers() == 0) controller_gone_.store(true);
  }

  // Status thread (and the loop's thread in lockstep, between commands): the
  // hardware's own Events, published by one thread at a time.
  void report_hardware(bool final = false) {
    std::lock_guard lock(hw_report_mutex_);
    const EventSink sink = [this](int severity, const std::string& code, const std::string& message) {
      node_.event(static_cast<marths_EventSeverity>(severity), code, message, applied_tick_);
    };
    if (final) hw_->report_final(sink);
    else hw_->report(sink);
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
    const CommandCheck check = check_command(c.test_hash, c.tick, c.stroke_cmd, t_.hash, applied_tick_);
    if (check.verdict == CommandVerdict::foreign) {
      foreign_hash_.store(c.test_hash, std::memory_order_relaxed);
      foreign_.fetch_add(1, std::memory_order_release);  // never applied, nor counted as the last command
      return;
    }
    if (check.gap > 0) command_stats_.index_gaps.fetch_add(static_cast<std::uint32_t>(check.gap), std::memory_order_relaxed);
    command_stats_.latency.add(wall_ns() - c.send_time_ns);
    if (check.verdict == CommandVerdict::non_finite) {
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
    write_held();
    publish_scan();
  }

  bool ramp_finished() const noexcept { return hw_->faulted() && hw_->at_rest(); }

  // With a breakdown: the hardware's part is compute, the DDS write write.
  void publish_scan(rt::TickBreakdown* breakdown = nullptr) noexcept {
    const HardwareResult scanned = hw_->read(scan_);
    if (breakdown) breakdown->lap(rt::TickBreakdown::kCompute, monotonic_ns());
    if (scanned != HardwareResult::ok) {
      no_scan_ = true;  // nothing measured: nothing published
      return;
    }
    daq_.tick = scan_count_++;
    daq_.command_tick = scan_.command_tick;
    daq_.command_send_time_ns = applied_send_ns_;
    for (int i = 0; i < 6; ++i) {
      daq_.stroke[i] = scan_.stroke[i];
      daq_.force[i] = scan_.force[i];
      daq_.ext[i] = scan_.ext[i];
    }
    daq_.send_time_ns = wall_ns();
    if (daq_writer_.write(daq_)) daq_stats_.samples.fetch_add(1, std::memory_order_relaxed);
    if (reference_writer_ && daq_.tick % reference_every_ == 0) publish_reference(daq_.tick);
    node_.set_progress(applied_tick_, 0);
    if (breakdown) breakdown->lap(rt::TickBreakdown::kWrite, monotonic_ns());
  }

  // Real-time safe: the emulated instrument's reading of the pose after this
  // scan's tick, the true pose plus a uniform error within its accuracy.
  void publish_reference(std::uint64_t tick) noexcept {
    Vec6 q{};
    if (!hw_->true_pose(q)) return;
    const Vec6 r = instrument_reading(q, reference_.accuracy_translation, reference_.accuracy_rotation, reference_rng_);
    for (int j = 0; j < 6; ++j) reference_.pose[j] = r[j];
    reference_.seq = reference_seq_++;
    reference_.tick = tick;
    reference_.time = static_cast<double>(tick) / t_.control_rate_hz;
    reference_.send_time_ns = wall_ns();
    if (reference_writer_->write(reference_)) reference_stats_.samples.fetch_add(1, std::memory_order_relaxed);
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
    report_hardware();
    node_.stop_status();
    report_refusals();
    report_hardware(true);
    if (held_ticks_ > 0) {
      node_.event(marths_SEVERITY_INFO, "held_ticks",
                  fmt::format("{} plant ticks held the previous command (no new command in time)", held_ticks_));
    }
    if (lost_) {
      node_.event(marths_SEVERITY_ERROR, "peer_lost",
                  fmt::format("no ActuatorCommand for {:g} s: holding the last command and stopping",
                              t_.qos.step_timeout_s));
    }
    const bool ok = !lost_ && !hw_->faulted() && done_phase_ == marths_PHASE_DONE;
    if (reference_writer_) {
      node_.finish(ok ? marths_SERVICE_DONE : marths_SERVICE_FAILED, {&daq_writer_, &*reference_writer_});
      reference_writer_->unregister(reference_);
    } else {
      node_.finish(ok ? marths_SERVICE_DONE : marths_SERVICE_FAILED, {&daq_writer_});
    }
    daq_writer_.unregister(daq_);
    return ok ? 0 : 3;
  }

  Node& node_;
  const TestDefinition& t_;
  std::unique_ptr<HardwareInterface> hw_;
  dds::Writer<marths_DaqSample> daq_writer_;
  dds::Reader<marths_ActuatorCommand> command_reader_;
  dds::Reader<marths_TestState> state_reader_;
  dds::WaitSet ws_;
  security::IntruderWatch intruder_watch_;  // Event `intruder`: unsecured participants, a second command writer
  EndpointStats daq_stats_, command_stats_, reference_stats_;
  dds::Topic<marths_ReferencePose> reference_topic_;
  std::optional<dds::Writer<marths_ReferencePose>> reference_writer_;
  marths_ReferencePose reference_{};
  std::uint64_t reference_every_ = 1, reference_seq_ = 0;
  std::mt19937_64 reference_rng_;

  marths_ActuatorCommand cmd_{};
  marths_DaqSample daq_{};
  HardwareScan scan_{};
  Vec6 held_strokes_{};
  std::uint64_t scan_count_ = 0, applied_tick_ = 0, held_ticks_ = 0;
  std::atomic<std::uint64_t> rejected_{0}, rejected_tick_{0}, foreign_{0}, foreign_hash_{0};
  std::atomic<bool> controller_gone_{false};
  std::uint64_t reported_rejected_ = 0, reported_foreign_ = 0;
  bool reported_gone_ = false;
  std::int64_t applied_send_ns_ = 0, last_command_ns_ = 0, timeout_ns_ = 0;
  int done_phase_ = 0;
  bool lost_ = false, no_scan_ = false;
  std::mutex hw_report_mutex_;
  std::optional<rt::PeriodicLoop> loop_;
  rt::TickBreakdown breakdown_;  // the loop's thread writes, the status thread reads
};

}  // namespace
}  // namespace marths::plant

int main(int argc, char** argv) {
  return marths::service_main(argc, argv, "plant",
                              "marths-plant: the physical end (emulated servo-hydraulic actuators, specimen and DAQ, "
                              "or a real-time target over UDP)",
                              [](marths::Node& node) { return marths::plant::PlantNode(node).run(); });
}
