// The controller's per-tick chain as one block, without DDS or a clock
// (tests/unit/test_controller_loop.cpp). The node (controller_node.cpp) reads
// the samples, calls the two halves of a tick and writes what they produce,
// as ros2_control's read -> update -> write.
//
// Tick i = k N + j (j = 1..N) belongs to the interval from step k to k+1:
//   read:   the DAQ scan answering the previous command -> x_meas (forward
//           kinematics of the string pots), r_meas = J^T f; at the interval's
//           first tick these measure x_target(k): Restoring(k) is due.
//   update: x_cmd = interpolated target (predicted while Target(k+1) is
//           missing) -> compensator (feedforward) -> + feedback(target of the
//           previous tick - x_meas) [or, benchmark_sample: PI(G_T target -
//           x_meas) in place of both] -> pose limit -> inverse kinematics
//           [-> + each actuator's adaptive correction, the +adaptive modes,
//           adaptive_stroke.hpp] -> stroke and velocity limits -> the
//           command; then the test's time
//           advances at the operator's rate (hold, resume) times the
//           late-Target slow-down's (LateTargetPacer).
// A halt (interlock, end of record, abort, late targets, lost peer) starts
// the ramp to rest (RampDown); from then on read() gives only the ramp.
//
// Ports
//   inputs:  targets (offer_target, then commit_targets once per drain), DAQ
//            scans (check_scan; read), TestControl (apply before the start,
//            control after it), a lost peer (halt, fail).
//   outputs: Restoring and ActuatorCommand of the tick (TickOutputs), the
//            test's phase, why the test stopped and what the halt saw
//            (HaltSnapshot), and the counters the node reports.
// Parameters (LoopParams, the kinematics, the compensator and the feedback)
// are set at construction; everything the ticks change is in LoopState,
// the operator's tunables too (parameters.hpp): change() applies one,
// checked by the caller against its bounds, at a tick boundary, and says
// why when the test's state does not allow it.
// The compensator and the feedback are blocks of their own and keep their
// filter states inside them.
//
// The constructor throws std::invalid_argument naming the offending value.
// Every other method is real-time safe: noexcept, no allocation, and the
// tick says what happened in its Status instead of throwing.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>

#include "common/config.hpp"
#include "common/kinematics.hpp"
#include "services/controller/adaptive_stroke.hpp"
#include "services/controller/benchmark_sample.hpp"
#include "services/controller/compensator.hpp"
#include "services/controller/controller_model.hpp"
#include "services/controller/feedback.hpp"
#include "services/controller/late_target_pacer.hpp"
#include "services/controller/parameters.hpp"
#include "services/controller/test_state_machine.hpp"

namespace marths::controller {

// Why the test stopped (none while it runs).
enum class Stop {
  none, done, aborted, peer_lost, late_hold, pose_limit, stroke_limit, non_finite, fk_failed,
  non_finite_input, foreign_sample, velocity_limit
};

// One line for the operator: the start of the halt's Event.
const char* describe(Stop s) noexcept;

// Fewer ticks per step than this and a smooth stop for a late Target needs
// most of the interval whatever the bounds: the interval's end is held at
// once instead.
inline constexpr int kMinSlowDownTicks = 5;

struct LoopParams {
  int ticks_per_step = 0;         // N, control ticks per simulation step
  double control_rate_hz = 0.0;   // the tick's rate
  double sim_rate_hz = 0.0;       // the step's rate
  std::uint64_t test_hash = 0;    // samples of another test definition are refused
  Vec6 pose_limit{};              // |x_cmd| past it trips the interlock (m or rad)
  Vec6 stroke_limit{};            // |stroke| past it trips it (m)
  double velocity_limit = 0.0;    // |d stroke / dt| past it trips it (m/s)
  double ramp_hold_s = 0.0;       // the halt's stop (or hold) before the ramp
  double ramp_velocity = 0.0;     // the ramp's bounds, farthest actuator
  double ramp_acceleration = 0.0;
  int max_held_ticks = 1;         // at rest waiting for a Target this long: late_hold
  // The operator's tunables at the start (then in LoopState::tun).
  bool feedforward = true;          // the compensator's output, or the target itself
  double feedback_gain_scale = 1.0; // the feedback's output scale, 0..1
  double feedback_authority = 1.0;  // its limit, a fraction of the design's, 0..1
  // Lockstep: update() asks for a missing Target (Status::need_target)
  // instead of predicting it.
  bool lockstep = false;
  // Realtime: the late-Target slow-down; none holds the interval's end at once.
  std::optional<PacerParams> pacer;
};

// The parameters from the test definition (rates, the controller section);
// realtime (not lockstep) with controller.slow_down adds the late-Target
// slow-down. Throws ConfigError naming the file and the offending values.
LoopParams loop_params(const TestDefinition& t, bool lockstep);

// A Target sample as the node took it (its site already matched).
struct TargetSample {
  StepTarget target;
  std::uint64_t last_step = 0;  // the record's last step
  double t = 0.0;               // the step's time, s
  std::uint64_t test_hash = 0;
};

// A DAQ scan as the node took it (its site already matched).
struct DaqScan {
  std::uint64_t tick = 0;          // the plant's scan index
  std::uint64_t command_tick = 0;  // the command it answers
  std::uint64_t test_hash = 0;
  Vec6 stroke{}, force{}, ext{};   // LVDTs, load cells, string pots
};

enum class Accept { ok, foreign, non_finite };

// What a tick produced for the node to write.
struct TickOutputs {
  bool restoring = false;  // Restoring(step) is due
  std::uint64_t restoring_step = 0;
  Vec6 x_meas{}, r_meas{}, x_cmd{};  // Restoring's fields; x_cmd: the last command's pose
  bool command = false;    // an ActuatorCommand is due
  std::uint64_t command_tick = 0;
  Vec6 stroke_cmd{};
};

enum class Status {
  next,         // read(): go on to update() (after taking the Targets)
  ok,           // the tick is done, the loop goes on
  need_target,  // lockstep: wait for Target(k + 1), then update_waited()
  halted,       // stopping: the ramp to rest runs from the next tick on
  at_rest,      // the ramp has ended: the loop stops
};

// Frozen by the halt, for its Event (the ticks after it go on changing the state).
struct HaltSnapshot {
  Vec6 x_cmd{}, strokes{}, ext{};
  std::uint64_t k = 0;
  int held_ticks = 0;
  double velocity = 0.0;  // the stroke speed that tripped velocity_limit, m/s
  int index = -1;         // the DOF or actuator past its limit
};

// The fields of the first refused sample (foreign or non-finite).
struct RefusedSample {
  const char* topic = "";  // "Target" or "DaqSample"
  std::uint64_t hash = 0;
  std::uint64_t step = 0;  // Target.step or DaqSample.tick
};

struct LoopState {
  explicit LoopState(const LoopParams& p);

  // The interval and the test's time within it.
  std::uint64_t k = 0;     // the interval begins at step k
  std::uint64_t tick = 1;  // the next command's tick
  double phase = 1.0;      // position in the interval, ticks (fractional while the rate changes)
  TargetInterpolator interp;
  TimeRate rate;           // the operator's: hold and resume
  std::optional<LateTargetPacer> pacer;
  bool slowed = false;                // it has slowed the test at least once
  std::uint64_t slow_first_step = 0;  // the step of the first late-Target slow-down
  int held_ticks = 0;
  bool restoring_sent = false, late_counted = false;

  // The Targets that arrived.
  static constexpr std::size_t kRing = 64;
  std::array<StepTarget, kRing> ring{};
  bool have_target = false;
  std::uint64_t last_target_step = 0;
  std::uint64_t n_steps = 0;  // from Target.last_step

  // Measurement and command.
  Vec6 ext{};  // the string pots of the last scan read
  Vec6 x_meas{}, r_meas{}, x_cmd{}, strokes{};
  Vec6 fb_target{};  // the previous tick's target: what x_meas of this tick answers
  // The +adaptive modes: the previous tick's target strokes (what this
  // tick's measured strokes answer), and the last tick's time-rate factors
  // (the operator's and the late-Target slow-down's): not one, it freezes.
  Vec6 adapt_target_strokes{};
  bool adapt_have_prev = false;
  double op_rate = 1.0, pacer_rate = 1.0;
  Vec6 adapt_delta{};  // the correction in this tick's command, per actuator (m)
  std::uint64_t command_tick = 0;  // of the last command (0: none yet)
  Vec6 stroke_cmd{};               // the last command
  Vec6 stroke_vel{}, stroke_speed{};  // its d stroke / dt, and the size of it

  // The test's state machine and the halt.
  MachineState machine;
  bool stopping = false;  // the operator's abort: slowing down, then the ramp
  double hold_duration_resume = 0.25;
  std::uint64_t hold_step = 0;
  Stop bad_target = Stop::none, bad_daq = Stop::none;
  RefusedSample refused;
  Stop stop = Stop::none;
  bool ramp_started = false;
  RampDown ramp;
  HaltSnapshot halt;

  // The operator's tunables (their goals) and the ramps of those that act
  // on the command.
  Tunables tun;
  int max_held_ticks = 1;
  SmoothValue fb_gain, fb_authority, ff_weight;

  // Counters.
  std::uint64_t late_targets = 0, non_finite_targets = 0, ramp_ticks = 0;
};

// A change of one tunable, its value checked by check_value().
struct ParamChange {
  ParamId id = ParamId::feedback_gain_scale;
  double value = 0.0;
};

// What change() did: the values, and where in the test.
struct ParamApplied {
  double old_value = 0.0, new_value = 0.0;
  std::uint64_t step = 0, tick = 0;
  double speed = 0.0;  // Refusal::below_speed: the actuator's speed, m/s
  int index = -1;      // and which one
};

class ControllerLoop {
 public:
  // Throws std::invalid_argument naming the offending value (rates, limits,
  // ramp bounds), as the pacer's and the feedback's constructors do.
  // sample: the benchmark's sample controller (controller.compensation
  // benchmark_sample), which then forms the command in place of comp and fb.
  // adaptive: the actuator-space adaptation (the +adaptive modes), which
  // needs the compensator's feedforward active.
  ControllerLoop(const LoopParams& p, std::unique_ptr<kinematics::Kinematics> kin, Compensator comp,
                 Feedback fb, BenchmarkSample sample = {}, AdaptiveStroke adaptive = {});

  const LoopParams& params() const noexcept { return p_; }
  const LoopState& state() const noexcept { return s_; }
  const Feedback& feedback() const noexcept { return fb_; }
  const BenchmarkSample& sample() const noexcept { return sample_; }
  const AdaptiveStroke& adaptive() const noexcept { return adaptive_; }
  const kinematics::Kinematics& kinematics() const noexcept { return *kin_; }

  // ---- inputs ----
  // A Target sample: refused if foreign or non-finite (the first refusal is
  // kept and halts the next update), else stored for its step.
  Accept offer_target(const TargetSample& s) noexcept;
  // After the samples of one drain: the interval's end, if it came.
  void commit_targets() noexcept;
  bool has_target(std::uint64_t step) const noexcept {
    return s_.ring[step % LoopState::kRing].step == step && s_.last_target_step >= step;
  }
  // A DAQ scan: refused if foreign or non-finite (the first refusal halts
  // the next read); an accepted one is the node's to pass to read().
  Accept check_scan(const DaqScan& s) noexcept;
  // The first interval begins at Target(0) (has_target(0) must hold).
  void begin() noexcept;

  // A state machine input before the start (peers_ready, start, abort, peer_lost).
  Transition apply(Input in) noexcept;
  // TestControl after the start (hold, resume, abort); once halted,
  // ignored (not accepted, no refusal).
  Transition control(Input in) noexcept;

  // ---- the tick ----
  // read: the scan that answers the previous command. Status::next, or
  // halted (a refused scan, no pose, the end of the record), or during the
  // ramp its command (ok) and at its end at_rest.
  Status read(const DaqScan& scan, TickOutputs& out) noexcept;
  // update: this tick's command from the Targets there.
  Status update(TickOutputs& out) noexcept;
  // Lockstep, after Target(k + 1) came (update() asked for it).
  Status update_waited(TickOutputs& out) noexcept { return command(out); }

  // A tunable's change, between two ticks: Refusal::none and the values
  // in `out`, or why the state does not allow it (the value's own bounds
  // are the caller's, check_value()). Real-time safe.
  Refusal change(const ParamChange& c, ParamApplied& out) noexcept;
  const Tunables& tunables() const noexcept { return s_.tun; }
  bool compensator_active() const noexcept { return comp_.active(); }
  // Nothing moves: before the start, or held at rest on the path.
  bool at_rest() const noexcept {
    return s_.machine.phase == Phase::idle || s_.machine.phase == Phase::armed || at_rest_on_path();
  }

  // Stops the test (a lost peer or a failed wait, from the node): the
  // actuators stop from the speed of the last command, or hold it at a
  // limit, then ramp to rest. The first reason is kept.
  Status halt(Stop why, int index = -1) noexcept;
  // Stops the test without a ramp: the plant is gone, or nothing moved yet.
  // The step is kept for the Event, as a halt keeps it.
  void fail(Stop why) noexcept {
    s_.stop = why;
    s_.halt.k = s_.k;
  }

  // ---- outputs ----
  bool halted() const noexcept { return s_.ramp_started; }
  Stop stop() const noexcept { return s_.stop; }
  Phase phase() const noexcept { return s_.machine.phase; }
  // Held at rest on the path by the operator.
  bool at_rest_on_path() const noexcept {
    return s_.machine.phase == Phase::held && s_.rate.settled() && s_.rate.rate() == 0.0;
  }
  // How long a hold or a resume takes: long enough that the rate's change
  // adds at most ramp_acceleration to the path's own acceleration at the
  // stroke speed of the moment (|rate'| <= 1.5 / T), at least 0.25 s.
  double hold_duration() const noexcept;

 private:
  Status command(TickOutputs& out) noexcept;
  Status ramp_tick(TickOutputs& out) noexcept;
  void adapt(const Vec6& target, double ff_weight) noexcept;
  bool ring_has(std::uint64_t step) const noexcept { return s_.ring[step % LoopState::kRing].step == step; }
  const StepTarget& ring_at(std::uint64_t step) const noexcept { return s_.ring[step % LoopState::kRing]; }

  const LoopParams p_;
  const double dt_;  // control period, s
  const std::unique_ptr<kinematics::Kinematics> kin_;
  Compensator comp_;
  Feedback fb_;
  BenchmarkSample sample_;
  AdaptiveStroke adaptive_;
  LoopState s_;
};

}  // namespace marths::controller
