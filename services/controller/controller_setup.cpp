#include "services/controller/controller_setup.hpp"

#include <fmt/format.h>

#include "common/formats/calibration.hpp"
#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "services/controller/compensator.hpp"
#include "services/controller/feedback.hpp"

namespace marths::controller {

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

// The +adaptive modes' actuator-space layer (adaptive_stroke.hpp), from
// controller.adaptive; inactive for the other modes.
AdaptiveStroke make_adaptive(const TestDefinition& t) {
  const std::string& m = t.controller.compensation;
  if (m != "ff+adaptive" && m != "ff+fb+adaptive") return AdaptiveStroke();
  const auto& c = t.controller.adaptive;
  AdaptiveParams p;
  p.control_dt = 1.0 / t.control_rate_hz;
  p.forgetting_s = c.forgetting_s;
  p.filter_hz = c.filter_hz;
  p.settle_s = c.settle_s;
  p.limit = {c.gain_limit, c.lead_limit_s, c.lead2_limit_s2};
  p.rate = {c.gain_rate, c.lead_rate, c.lead2_rate};
  p.min_excitation = c.min_excitation;
  p.use_second = c.second_order;
  try {
    return AdaptiveStroke(p);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(fmt::format("{}: controller.adaptive: {}", t.file.string(), e.what()));
  }
}

// Configure: the blocks of the loop from the test definition. Throws naming
// the file and the offending values.
ControllerLoop make_loop(const TestDefinition& t, Mode mode) {
  std::unique_ptr<kinematics::Kinematics> kin = make_kinematics(t);
  Compensator comp = make_compensator(t.controller.compensation, t.controller.model, 1.0 / t.sim_rate_hz,
                                      t.controller.derivative_lowpass_hz);
  Feedback fb = make_feedback(t.controller.compensation, t.controller.model, 1.0 / t.control_rate_hz);
  // The DOFs the test drives at this site: the interface's (a non-zero row
  // of its T); the sdof example: the ground motion's direction.
  std::array<bool, 6> driven{};
  if (const auto* itf = t.structure.interface_of_site(t.site); itf && t.structure.type != "sdof") {
    const std::size_t nb = itf->dofs.size();
    for (std::size_t d = 0; d < 6; ++d)
      for (std::size_t b = 0; b < nb; ++b) driven[d] = driven[d] || itf->T[d * nb + b] != 0.0;
  } else {
    driven[static_cast<std::size_t>(t.ground_motion.direction)] = true;
  }
  BenchmarkSample sample = make_benchmark_sample(t.controller.compensation, 1.0 / t.control_rate_hz, driven);
  return ControllerLoop(loop_params(t, mode == Mode::lockstep), std::move(kin), std::move(comp), std::move(fb),
                        sample, make_adaptive(t));
}

std::optional<std::string> interlock_reason(const TestDefinition& t, Stop why, const HaltSnapshot& h) {
  static const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};
  const char* reason = describe(why);
  const auto i = static_cast<std::size_t>(h.index < 0 ? 0 : h.index);
  if (why == Stop::pose_limit) {
    return fmt::format("{}: {} command {:.6g}, limit {:.6g} (m or rad); holding the last command", reason, kDof[i],
                       h.x_cmd[i], t.controller.pose_limit[i]);
  }
  if (why == Stop::stroke_limit || why == Stop::non_finite) {
    return fmt::format("{}: actuator {} command {:.6g} m, limit {:.6g} m; holding the last command", reason, h.index,
                       h.strokes[i], t.controller.stroke_limit[i]);
  }
  if (why == Stop::velocity_limit) {
    return fmt::format("{}: actuator {} would move at {:.6g} m/s, limit {:.6g} m/s; holding the last command", reason,
                       h.index, h.velocity, t.controller.velocity_limit);
  }
  return std::nullopt;
}

}  // namespace marths::controller
