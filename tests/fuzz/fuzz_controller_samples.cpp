// The controller's handling of received samples (Target from numsub,
// DaqSample from the plant, TestControl and ParameterRequest from the
// operator), through the
// loop's own block (services/controller/controller_loop) as the node drives
// it in realtime and in lockstep, with the LBCB's kinematics. The input is
// a script: which sample comes next and any bytes in its fields, between
// ticks answered by an honest plant and numsub.
// Handled: whatever arrives, every ActuatorCommand the loop emits is finite,
// inside controller.stroke_limit and within the velocity limit in force
// (controller.velocity_limit, or what a ParameterRequest made it) of the
// previous one (the ramp to rest included): a bad sample stops the test, it
// never moves the rig past its limits.
#include <cmath>
#include <iterator>
#include <memory>
#include <numbers>
#include <string>

#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "services/controller/controller_loop.hpp"
#include "tests/fuzz/fuzz_common.hpp"
#include "tests/fuzz/fuzz_samples.hpp"

namespace {

using namespace marths;
using namespace marths::controller;

constexpr std::uint64_t kHash = 0x5eed5eed5eed5eedULL;
constexpr double kControlHz = 4096.0, kSimHz = 1024.0;

const lbcb::Geometry& pins() {
  static const lbcb::Geometry g = lbcb::load_pin_file(MARTHS_DATA_DIR "/lbcb/small_lbcb_pin_positions_in.txt");
  return g;
}

LoopParams params(bool lockstep) {
  LoopParams p;
  p.ticks_per_step = 4;
  p.control_rate_hz = kControlHz;
  p.sim_rate_hz = kSimHz;
  p.test_hash = kHash;
  p.pose_limit = {0.0508, 0.0254, 0.0254, 0.279, 0.209, 0.209};
  p.stroke_limit = {0.0508, 0.0508, 0.0254, 0.0254, 0.0254, 0.0254};
  p.velocity_limit = 0.5;
  p.ramp_hold_s = 0.01;
  // A faster ramp than the default, so that the hold and the ramp's
  // speed-up fit in the ticks an input runs.
  p.ramp_velocity = 0.1;
  p.ramp_acceleration = 2.0;
  p.max_held_ticks = 64;
  p.lockstep = lockstep;
  if (!lockstep) p.pacer = PacerParams{1.0 / kControlHz, 4, 1.0, 4.0 / kSimHz / 1.833};
  return p;
}

struct Harness {
  Harness(FuzzedDataProvider& d, bool lockstep)
      : in(d),
        p(params(lockstep)),
        box(pins(), lbcb::string_pots_along_axes(pins(), 0.5)),
        loop(p, std::make_unique<lbcb::LbcbKinematics>(pins(), lbcb::string_pots_along_axes(pins(), 0.5)),
             Compensator(), Feedback()) {}

  FuzzedDataProvider& in;
  LoopParams p;
  lbcb::LbcbKinematics box;  // the honest plant's: pose -> string pots
  ControllerLoop loop;
  Vec6 stroke{};             // the last command, where the honest plant is
  std::uint64_t command_tick = 0, scan_tick = 0, last_step = 200;
  DaqScan daq;
  bool have_daq = false;
  int ticks = 0;

  TargetSample honest_target(std::uint64_t k) const {
    const double w = 2.0 * std::numbers::pi * 2.0, t = static_cast<double>(k) / kSimHz;
    TargetSample s;
    s.target.step = k;
    s.target.x[0] = 0.005 * std::sin(w * t);
    s.target.v[0] = 0.005 * w * std::cos(w * t);
    s.target.a[0] = -0.005 * w * w * std::sin(w * t);
    s.last_step = last_step;
    s.t = t;
    s.test_hash = kHash;
    return s;
  }

  TargetSample fuzzed_target() {
    TargetSample s;
    s.test_hash = fuzz::any_hash(in, kHash);
    s.target.step = fuzz::any_index(in, loop.state().k + 1);
    s.last_step = in.ConsumeBool() ? last_step : fuzz::any_index(in, last_step);
    s.t = fuzz::any_double(in, 1.0);
    for (int i = 0; i < 6; ++i) {
      s.target.x[i] = fuzz::any_double(in, 0.06);
      s.target.v[i] = fuzz::any_double(in, 1.0);
      s.target.a[i] = fuzz::any_double(in, 50.0);
    }
    return s;
  }

  DaqScan honest_scan() {
    DaqScan s;
    s.tick = ++scan_tick;
    s.command_tick = command_tick;
    s.test_hash = kHash;
    s.stroke = stroke;
    for (int i = 0; i < 6; ++i) s.force[i] = 1e5 * stroke[i];
    // The string pots at the pose the last command went to (closed form;
    // during the ramp to rest, which moves in actuator space, the pose of
    // the command before it).
    box.sensor_inverse(loop.state().x_cmd, s.ext);
    return s;
  }

  DaqScan fuzzed_scan() {
    DaqScan s;
    s.tick = fuzz::any_index(in, scan_tick + 1);
    s.command_tick = fuzz::any_index(in, command_tick);
    s.test_hash = fuzz::any_hash(in, kHash);
    for (int i = 0; i < 6; ++i) {
      s.stroke[i] = fuzz::any_double(in, 0.06);
      s.force[i] = fuzz::any_double(in, 1e4);
      s.ext[i] = fuzz::any_double(in, 0.06);
    }
    return s;
  }

  // As the node's status thread: a request names a parameter (one of the
  // controller's, or any text) and a value; what is one of them and inside
  // its bounds against the tunables now goes to the loop at a tick boundary.
  void request_parameter() {
    const bool known = in.ConsumeBool();
    const ParamSpec& pick = kParams[in.ConsumeIntegralInRange<std::size_t>(0, std::size(kParams) - 1)];
    const std::string name = known ? std::string(pick.name) : in.ConsumeRandomLengthString(48);
    const double value = known && in.ConsumeBool() ? in.ConsumeFloatingPointInRange<double>(pick.min, pick.max)
                                                   : fuzz::any_double(in, pick.max);
    const ParamSpec* sp = find_param(name);
    if (!sp || !check_value(*sp, value, loop.tunables()).empty()) return;
    ParamApplied applied;
    (void)loop.change({sp->id, value}, applied);
  }

  // As the node's read_daq: a refused scan is never measured.
  void receive(const DaqScan& s) {
    if (loop.check_scan(s) != Accept::ok) return;
    daq = s;
    have_daq = true;
  }

  void check_command(const TickOutputs& out) {
    for (int i = 0; i < 6; ++i) {
      const double s = out.stroke_cmd[i];
      fuzz::require(std::isfinite(s), "a non-finite stroke command");
      fuzz::require(std::abs(s) <= p.stroke_limit[i] * (1.0 + 1e-12),
                    "stroke command " + std::to_string(s) + " past the stroke limit on actuator " + std::to_string(i));
      const double v = std::abs(s - stroke[i]) * p.control_rate_hz;
      fuzz::require(v <= loop.tunables().velocity_limit * (1.0 + 1e-9),
                    "stroke speed " + std::to_string(v) + " m/s past the velocity limit on actuator " + std::to_string(i));
    }
    stroke = out.stroke_cmd;
    command_tick = out.command_tick;
  }

  // One tick as the node's: read -> (numsub answers) -> update -> write.
  Status tick(bool numsub_answers) {
    ++ticks;
    if (!have_daq) return Status::ok;
    TickOutputs out;
    Status st = loop.read(daq, out);
    if (out.restoring && numsub_answers && out.restoring_step < last_step) {
      loop.offer_target(honest_target(out.restoring_step + 1));
    }
    if (st == Status::next) {
      loop.commit_targets();
      st = loop.update(out);
      if (st == Status::need_target) {
        st = loop.has_target(loop.state().k + 1) ? loop.update_waited(out) : loop.halt(Stop::peer_lost);
      }
    }
    if (out.command) check_command(out);
    return st;
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  Harness h(in, in.ConsumeBool());
  h.loop.apply(Input::peers_ready);
  h.loop.apply(Input::start);
  h.loop.offer_target(in.ConsumeBool() ? h.fuzzed_target() : h.honest_target(0));
  h.loop.commit_targets();
  if (!h.loop.has_target(0)) return 0;  // the node waits for Target(0), then stops
  h.loop.begin();
  h.receive(h.honest_scan());
  // A bounded number of ticks per input (each is a forward kinematics solve
  // or two), so that an input runs in milliseconds.
  for (int event = 0; event < 1000 && h.ticks < 600 && in.remaining_bytes() > 0; ++event) {
    Status st = Status::ok;
    switch (in.ConsumeIntegralInRange<int>(0, 8)) {
      case 0:
        h.loop.offer_target(h.fuzzed_target());
        h.loop.commit_targets();
        break;
      case 1:
        h.receive(h.fuzzed_scan());
        st = h.tick(true);
        break;
      case 2: {
        Input cmd = Input::abort;
        if (input_after_start(in.ConsumeIntegral<std::int32_t>(), cmd)) h.loop.control(cmd);
        break;
      }
      case 3:
        st = h.loop.halt(Stop::peer_lost);
        break;
      case 5:
        h.request_parameter();
        break;
      case 4:  // numsub late: ticks without its answer
        for (int i = in.ConsumeIntegralInRange<int>(1, 16); i > 0 && st != Status::at_rest; --i) {
          h.receive(h.honest_scan());
          st = h.tick(false);
        }
        break;
      default:
        for (int i = in.ConsumeIntegralInRange<int>(1, 64); i > 0 && st != Status::at_rest; --i) {
          h.receive(h.honest_scan());
          st = h.tick(true);
        }
    }
    if (st == Status::at_rest) break;
  }
  // Whatever happened, the ramp to rest stays inside the limits too (its
  // first 300 ticks: the hold, then the ramp up to its speed).
  h.loop.halt(Stop::aborted);
  for (int i = 0; i < 300; ++i) {
    h.receive(h.honest_scan());
    if (h.tick(false) == Status::at_rest) break;
  }
  return 0;
}
