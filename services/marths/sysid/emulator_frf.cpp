#include "services/marths/sysid/emulator_frf.hpp"

#include <cmath>
#include <complex>
#include <numbers>

#include <fmt/format.h>

#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "services/marths/calibrate/calibration.hpp"
#include "services/plant/lbcb_config.hpp"
#include "services/plant/lbcb_plant.hpp"

namespace marths::sysid {

EmulatorTickModel emulator_tick_model(const TestDefinition& t) {
  if (t.plant.model != "lbcb") {
    throw ConfigError(fmt::format("{}: plant.model '{}': the emulator's linearised response is derived for the lbcb "
                                  "model only", t.file.string(), t.plant.model));
  }
  const double dt = 1.0 / t.control_rate_hz;
  const plant::LbcbPlant plant(plant::lbcb_params_from(t), dt);
  const plant::LbcbPlant::Linearization lin = plant.linearize();
  const Eigen::Index ns = lin.a.rows();
  const Eigen::VectorXd& d = lin.balance;
  const Eigen::MatrixXd a = d.cwiseInverse().asDiagonal() * lin.a * d.asDiagonal();
  const Eigen::MatrixXd b = d.cwiseInverse().asDiagonal() * lin.b;

  // The plant's RK4 substeps on the linear system: x+ = R(hA) x + h S(hA) B u.
  const int m = plant.substeps();
  const double h = dt / m;
  const Eigen::MatrixXd id = Eigen::MatrixXd::Identity(ns, ns);
  const Eigen::MatrixXd z1 = h * a;
  const Eigen::MatrixXd z2 = z1 * z1;
  const Eigen::MatrixXd z3 = z2 * z1;
  const Eigen::MatrixXd z4 = z3 * z1;
  const Eigen::MatrixXd phi_h = id + z1 + z2 / 2.0 + z3 / 6.0 + z4 / 24.0;
  const Eigen::MatrixXd gam_h = h * (id + z1 / 2.0 + z2 / 6.0 + z3 / 24.0) * b;
  Eigen::MatrixXd phi = id;
  Eigen::MatrixXd gam = Eigen::MatrixXd::Zero(ns, b.cols());
  for (int k = 0; k < m; ++k) {
    gam = phi_h * gam + gam_h;
    phi = phi_h * phi;
  }

  // The controller's kinematics at rest: nominal or calibrated geometry.
  lbcb::Geometry act, pots;
  if (!t.controller.calibration.empty()) {
    const calibrate::Calibration c = calibrate::load_calibration(t.controller.calibration.string());
    act = c.actuators;
    pots = c.string_pots;
  } else {
    act = lbcb::load_pin_file(t.plant.lbcb.pins.string());
    pots = lbcb::string_pots_along_axes(act, t.plant.lbcb.string_pot_offset);
  }
  const lbcb::LbcbKinematics ctrl(act, pots);
  const lbcb::Vec6 rest{};
  lbcb::Mat6 jik, jsp, jspt;
  ctrl.jacobian(rest, jik);
  ctrl.sensor_jacobian(rest, jsp);
  plant.true_kinematics().sensor_jacobian(rest, jspt);
  // Output: pose states (the first six), unbalanced, through the sensors
  // and the controller's linearised forward kinematics.
  Eigen::MatrixXd c_out = Eigen::MatrixXd::Zero(6, ns);
  for (int i = 0; i < 6; ++i) c_out(i, i) = d(i);
  c_out = jsp.inverse() * jspt * c_out;

  EmulatorTickModel out;
  out.dt = dt;
  out.phi = phi;
  out.gamma = gam * jik;
  out.c = c_out;
  return out;
}

std::vector<Eigen::MatrixXcd> emulator_frf(const TestDefinition& t, const std::vector<double>& f_hz) {
  const EmulatorTickModel tm = emulator_tick_model(t);
  const Eigen::MatrixXd& phi = tm.phi;
  const Eigen::MatrixXd& c_out = tm.c;
  const Eigen::Index ns = phi.rows();
  const Eigen::MatrixXd id = Eigen::MatrixXd::Identity(ns, ns);

  // Over one simulation step of N ticks.
  const int n = t.ticks_per_step();
  Eigen::MatrixXd g0 = Eigen::MatrixXd::Zero(ns, 6), g1 = Eigen::MatrixXd::Zero(ns, 6);
  const Eigen::MatrixXd& gam_c = tm.gamma;
  Eigen::MatrixXd phi_n = id;  // Φ^(N−j), from j = N down
  for (int j = n; j >= 1; --j) {
    g0 += phi_n * gam_c;
    g1 += (static_cast<double>(j) / n) * phi_n * gam_c;
    phi_n = phi * phi_n;
  }
  // phi_n is now Φ^N.
  const double t_step = n * tm.dt;  // the simulation step in physical time
  std::vector<Eigen::MatrixXcd> out;
  out.reserve(f_hz.size());
  for (double f : f_hz) {
    const std::complex<double> z = std::exp(std::complex<double>(0.0, 2.0 * std::numbers::pi * f * t_step));
    const Eigen::MatrixXcd lhs = z * id.cast<std::complex<double>>() - phi_n.cast<std::complex<double>>();
    const Eigen::MatrixXcd rhs = g0.cast<std::complex<double>>() + (z - 1.0) * g1.cast<std::complex<double>>();
    const Eigen::MatrixXcd x = lhs.partialPivLu().solve(rhs);
    out.push_back(c_out.cast<std::complex<double>>() * x);
  }
  return out;
}

}  // namespace marths::sysid
