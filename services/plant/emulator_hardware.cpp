#include "services/plant/emulator_hardware.hpp"

#include <atomic>
#include <type_traits>

#include <fmt/format.h>

#include "services/plant/lbcb_config.hpp"
#include "services/plant/lbcb_plant.hpp"
#include "services/plant/uncertainty.hpp"

namespace marths::plant {

UncertaintySigma uncertainty_sigma_of(const TestDefinition& t) {
  UncertaintySigma s;
  s.stiffness_abs = t.plant.uncertainty_stiffness_std;
  s.stiffness_nominal = t.plant.model == "axis" ? t.plant.stiffness[0] : t.plant.column.lateral_stiffness;
  return s;
}

std::array<ActuatorParams, 6> nominal_actuators(const TestDefinition& t) {
  std::array<ActuatorParams, 6> a{};
  for (int i = 0; i < 6; ++i) {
    const ActuatorConfig& c = t.plant.actuator[i];
    a[i] = {c.a1b0, c.a2, c.a3, c.beta1, c.beta2, c.kp, c.gain};
  }
  return a;
}

PlantParams axis_params_from(const TestDefinition& t) {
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
    const UncertaintyDraw d = draw_uncertainty(t.plant.uncertainty_seed, p.actuator, uncertainty_sigma_of(t));
    apply_uncertainty(d, p.actuator);
    for (SpecimenParams& s : p.specimen) s.stiffness *= d.stiffness_factor;
  }
  return p;
}

namespace {

AxisPlant make_model(const TestDefinition& t, const AxisPlant*) {
  return AxisPlant(axis_params_from(t), 1.0 / t.control_rate_hz);
}
LbcbPlant make_model(const TestDefinition& t, const LbcbPlant*) {
  return LbcbPlant(lbcb_params_from(t), 1.0 / t.control_rate_hz);
}

// Model: AxisPlant or LbcbPlant, both with real-time safe step and measure.
template <typename Model>
class EmulatorHardware final : public HardwareInterface {
  static constexpr bool kHasInterlock = std::is_same_v<Model, LbcbPlant>;

 public:
  explicit EmulatorHardware(const TestDefinition& t)
      : plant_(make_model(t, static_cast<const Model*>(nullptr))), lbcb_(kHasInterlock) {}

  std::string describe() const override {
    return lbcb_ ? "emulator: the six-actuator LBCB (plant.model lbcb)"
                 : "emulator: one actuator per Cartesian DOF (plant.model axis)";
  }
  void configure() override {}
  void activate() override {}
  void deactivate() noexcept override {}

  HardwareResult write(const HardwareCommand& c) noexcept override {
    plant_.step(c.stroke_cmd);
    applied_tick_ = c.tick;
    return HardwareResult::ok;
  }

  HardwareResult read(HardwareScan& out) noexcept override {
    note_interlock();
    plant_.measure(reading_);
    out.command_tick = applied_tick_;
    out.stroke = reading_.stroke;
    out.force = reading_.force;
    out.ext = reading_.ext;
    return HardwareResult::ok;
  }

  bool faulted() const noexcept override {
    if constexpr (kHasInterlock) return plant_.interlock().tripped;
    return false;
  }
  bool at_rest() const noexcept override {
    if constexpr (kHasInterlock) return plant_.interlock().tripped && plant_.interlock().at_rest;
    return false;
  }
  bool scans_after_fault() const noexcept override { return true; }
  bool true_pose(Vec6& out) const noexcept override {
    if constexpr (kHasInterlock) {
      out = plant_.pose();
      return true;
    }
    (void)out;
    return false;
  }

  void report(const EventSink& sink) override {
    if (!trip_flag_.load(std::memory_order_acquire) || trip_reported_) return;
    trip_reported_ = true;
    if constexpr (kHasInterlock) {
      static const char* kLeg[6] = {"X1", "X2", "Y1", "Z1", "Z2", "Z3"};
      static const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};
      const bool per_leg = trip_.reason == InterlockReason::kCommandStroke ||
                           trip_.reason == InterlockReason::kStroke ||
                           trip_.reason == InterlockReason::kCommandNotFinite;
      const char* where = trip_.index < 0 ? "-" : (per_leg ? kLeg[trip_.index] : kDof[trip_.index]);
      sink(3, "interlock",
           fmt::format("plant interlock at scan {}: {} on {}: {:.6g} past limit {:.6g}; holding, then "
                       "ramping to rest",
                       trip_.step, to_string(trip_.reason), where, trip_.value, trip_.limit));
    }
  }

 private:
  // Real-time side: the first trip is copied and flagged; the Event is
  // published outside the loop (report) since that allocates.
  void note_interlock() noexcept {
    if constexpr (kHasInterlock) {
      if (plant_.interlock().tripped && !trip_flag_.load(std::memory_order_relaxed)) {
        trip_ = plant_.interlock();
        trip_flag_.store(true, std::memory_order_release);
      }
    }
  }

  Model plant_;
  bool lbcb_;
  DaqReading reading_{};
  std::uint64_t applied_tick_ = 0;
  std::atomic<bool> trip_flag_{false};
  bool trip_reported_ = false;
  InterlockStatus trip_{};
};

}  // namespace

std::unique_ptr<HardwareInterface> make_emulator(const TestDefinition& t) {
  if (t.plant.model == "axis") return std::make_unique<EmulatorHardware<AxisPlant>>(t);
  return std::make_unique<EmulatorHardware<LbcbPlant>>(t);
}

}  // namespace marths::plant
