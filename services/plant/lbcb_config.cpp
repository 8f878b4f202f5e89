#include "services/plant/lbcb_config.hpp"

#include "common/lbcb_geometry.hpp"
#include "services/plant/uncertainty.hpp"

namespace marths::plant {

LbcbPlantParams lbcb_params_from(const TestDefinition& t) {
  const auto& l = t.plant.lbcb;
  const lbcb::Geometry nominal = lbcb::load_pin_file(l.pins.string());
  LbcbPlantParams p;
  // The emulated box is built with pin errors; the controller only knows
  // the nominal geometry.
  p.actuators = nominal.with_pin_errors(l.pin_error, l.pin_seed);
  p.string_pots = lbcb::string_pots_along_axes(nominal, l.string_pot_offset).with_pin_errors(l.pin_error, l.pin_seed + 1);
  for (int i = 0; i < 6; ++i) {
    const ActuatorConfig& a = t.plant.actuator[i];
    p.actuator[i] = {a.a1b0, a.a2, a.a3, a.beta1, a.beta2, a.kp, a.gain};
    p.frame_stiffness[i] = l.frame_stiffness[i];
    p.stroke[i] = {t.plant.stroke.range[i], t.plant.stroke.noise_std[i], t.plant.stroke.bits};
    p.force[i] = {t.plant.force.range[i], t.plant.force.noise_std[i], t.plant.force.bits};
    p.ext[i] = {t.plant.ext.range[i], t.plant.ext.noise_std[i], t.plant.ext.bits};
  }
  p.platform.mass = l.platform_mass;
  p.platform.inertia = Eigen::Vector3d(l.platform_inertia[0], l.platform_inertia[1], l.platform_inertia[2]);
  const auto& c = t.plant.column;
  p.column.lateral_stiffness = c.lateral_stiffness;
  p.column.length = c.length;
  p.column.diameter = c.diameter;
  p.column.poisson = c.poisson;
  p.column.beta = c.lateral_damping / c.lateral_stiffness;
  p.seed = t.plant.seed;
  if (t.plant.uncertainty) {
    UncertaintySigma sigma;
    sigma.stiffness_abs = t.plant.uncertainty_stiffness_std;
    sigma.stiffness_nominal = t.plant.column.lateral_stiffness;
    const UncertaintyDraw d = draw_uncertainty(t.plant.uncertainty_seed, p.actuator, sigma);
    apply_uncertainty(d, p.actuator);
    p.column.lateral_stiffness *= d.stiffness_factor;
  }
  return p;
}

}  // namespace marths::plant
