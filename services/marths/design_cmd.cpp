#include "services/marths/design_cmd.hpp"

#include <cmath>

#include <fmt/format.h>

#include "common/formats/controller_file.hpp"
#include "common/formats/model.hpp"
#include "services/marths/design/feedforward.hpp"
#include "services/marths/design/lqg.hpp"
#include "services/marths/sysid/emulator_frf.hpp"
#include "common/config.hpp"

namespace marths::launcher {
namespace {

std::string db(double v) { return std::isfinite(v) ? fmt::format("{:.1f}", v) : std::string("inf"); }

}  // namespace

int design(const DesignOptions& o) {
  const design::StateSpace m = design::load_model(o.model);
  const design::Feedforward ff = design::design_feedforward(m, o.order, o.band_hz);
  formats::ControllerFile file = design::controller_file(ff, std::filesystem::absolute(o.model).lexically_normal().string(), m);
  bool stable_on_emulator = true;
  if (!o.check.empty() && o.weights.empty())
    throw std::runtime_error(fmt::format("--check {}: needs --weights (it checks the feedback)", o.check.string()));
  if (!o.weights.empty()) {
    const design::LqgWeights w = design::load_weights(o.weights);
    double rate = o.control_rate_hz > 0 ? o.control_rate_hz : formats::model_control_rate(o.model);
    if (!(rate > 0))
      throw std::runtime_error(fmt::format("{}: no fit.control_rate_hz; give --control-rate", o.model.string()));
    const design::LqgDesign d = design::design_lqg(m, 1.0 / rate, w);
    const design::Margins& g = d.margins;
    fmt::print("marths design: LQG/LTR feedback at {:g} Hz from {} ({} + {} states; weights {})\n", rate,
               o.model.string(), d.ad.rows(), d.kz.cwiseAbs().maxCoeff() > 0 ? 6 : 0, o.weights.string());
    fmt::print("  Riccati: LQR {} iterations (residual {:.2g}), Kalman {} (residual {:.2g}); closed-loop |z| max {:.6f}\n",
               d.lqr_iterations, d.lqr_residual, d.kalman_iterations, d.kalman_residual, d.max_closed_loop_pole);
    fmt::print("  margins at the plant input, loop at a time (x y z rx ry rz):\n");
    fmt::print("    gain  (dB):  {} {} {} {} {} {}\n", db(g.gain_margin_db[0]), db(g.gain_margin_db[1]),
               db(g.gain_margin_db[2]), db(g.gain_margin_db[3]), db(g.gain_margin_db[4]), db(g.gain_margin_db[5]));
    fmt::print("    phase (deg): {} {} {} {} {} {}\n", db(g.phase_margin_deg[0]), db(g.phase_margin_deg[1]),
               db(g.phase_margin_deg[2]), db(g.phase_margin_deg[3]), db(g.phase_margin_deg[4]), db(g.phase_margin_deg[5]));
    fmt::print("    crossover (Hz): {:.2f} {:.2f} {:.2f} {:.2f} {:.2f} {:.2f}\n", g.crossover_hz[0], g.crossover_hz[1],
               g.crossover_hz[2], g.crossover_hz[3], g.crossover_hz[4], g.crossover_hz[5]);
    fmt::print("    |S_ii| at 1 Hz: {:.3f} {:.3f} {:.3f} {:.3f} {:.3f} {:.3f}\n", g.sensitivity_1hz[0],
               g.sensitivity_1hz[1], g.sensitivity_1hz[2], g.sensitivity_1hz[3], g.sensitivity_1hz[4],
               g.sensitivity_1hz[5]);
    fmt::print("  MIMO: disk margin alpha {:.3f} (+-{} dB, +-{:.1f} deg on all inputs at once); max sigma(S) {:.3f} at "
               "{:.2f} Hz, max sigma(T) {:.3f}; LQR loop max sigma(S) {:.3f}\n",
               g.disk_alpha, db(g.disk_gain_margin_db), g.disk_phase_margin_deg, g.peak_sensitivity,
               g.peak_sensitivity_hz, g.peak_complementary, g.lqr_peak_sensitivity);
    design::add_feedback(file, d);
    if (!o.check.empty()) {
      const TestDefinition t = load_test(o.check, o.check_sets);
      if (std::abs(t.control_rate_hz - rate) > 1e-9 * rate)
        throw std::runtime_error(fmt::format("--check {}: rates.control {:g} Hz, the feedback is designed at {:g} Hz",
                                             o.check.string(), t.control_rate_hz, rate));
      const sysid::EmulatorTickModel em = sysid::emulator_tick_model(t);
      const design::PlantCheck pc = design::check_on_plant(d, em.phi, em.gamma, em.c);
      const design::Margins& e = pc.margins;
      fmt::print("  on the emulator's linearised equations ({}, {} states): closed-loop |z| max {:.6f} at {:.1f} Hz "
                 "({})\n", o.check.string(), em.phi.rows(), pc.max_pole, pc.max_pole_hz,
                 pc.max_pole < 1.0 ? "stable" : "NOT STABLE");
      fmt::print("    least damped closed-loop mode: zeta {:.4f} at {:.1f} Hz (the plant alone, its mode nearest: zeta {:.4f} at {:.1f} Hz)\n",
                 pc.least_damping, pc.least_damped_hz, pc.plant_least_damping, pc.plant_least_damped_hz);
      fmt::print("    gain  (dB):  {} {} {} {} {} {}\n", db(e.gain_margin_db[0]), db(e.gain_margin_db[1]),
                 db(e.gain_margin_db[2]), db(e.gain_margin_db[3]), db(e.gain_margin_db[4]), db(e.gain_margin_db[5]));
      fmt::print("    phase (deg): {} {} {} {} {} {}\n", db(e.phase_margin_deg[0]), db(e.phase_margin_deg[1]),
                 db(e.phase_margin_deg[2]), db(e.phase_margin_deg[3]), db(e.phase_margin_deg[4]),
                 db(e.phase_margin_deg[5]));
      fmt::print("    disk margin alpha {:.3f} (+-{} dB); max sigma(S) {:.3f} at {:.2f} Hz\n", e.disk_alpha,
                 db(e.disk_gain_margin_db), e.peak_sensitivity, e.peak_sensitivity_hz);
      stable_on_emulator = pc.max_pole < 1.0;
      file.emulator_check = {
          {"what", fmt::format("the designed loop closed on the emulator's linearised equations at rest "
                               "(sysid::emulator_tick_model) of {}", o.check.string())},
          {"max_closed_loop_pole", formats::number(pc.max_pole)},
          {"max_pole_hz", formats::number(pc.max_pole_hz)},
          {"least_damping", formats::number(pc.least_damping)},
          {"least_damped_hz", formats::number(pc.least_damped_hz)},
          {"plant_least_damping", formats::number(pc.plant_least_damping)},
          {"plant_least_damped_hz", formats::number(pc.plant_least_damped_hz)},
          {"gain_margin_db", formats::array6(e.gain_margin_db)},
          {"phase_margin_deg", formats::array6(e.phase_margin_deg)},
          {"disk_alpha", formats::number(e.disk_alpha)},
          {"peak_sensitivity", formats::number(e.peak_sensitivity)},
          {"peak_sensitivity_hz", formats::number(e.peak_sensitivity_hz)},
          {"plant",
           {{"what", "x(i+1) = phi x(i) + gamma u(i), y(i) = c x(i), at dt (for scripts: the loop on it with numpy)"},
            {"dt", formats::number(em.dt)},
            {"phi", formats::matrix(em.phi)},
            {"gamma", formats::matrix(em.gamma)},
            {"c", formats::matrix(em.c)}}}};
    }
  }
  formats::write_controller_file(o.out, file);
  fmt::print("marths design: feedforward of order {} fitted over 0-{:g} Hz from {} ({} states)\n", ff.order, o.band_hz, o.model.string(), m.a.rows());
  fmt::print("  diagonal G0 (DC inverse): {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f}\n", ff.g[0](0, 0), ff.g[0](1, 1),
             ff.g[0](2, 2), ff.g[0](3, 3), ff.g[0](4, 4), ff.g[0](5, 5));
  fmt::print("  diagonal G1 (lead, ms):   {:.3f} {:.3f} {:.3f} {:.3f} {:.3f} {:.3f}\n", 1e3 * ff.g[1](0, 0),
             1e3 * ff.g[1](1, 1), 1e3 * ff.g[1](2, 2), 1e3 * ff.g[1](3, 3), 1e3 * ff.g[1](4, 4), 1e3 * ff.g[1](5, 5));
  for (double f : {1.0, 2.0, 5.0, 10.0})
    fmt::print("  max |H G - I| over 0-{:g} Hz: {:.3g}\n", f, design::max_inverse_error(m, ff, f));
  fmt::print("marths design: {}\n", o.out.string());
  if (!stable_on_emulator) {
    // The file is written (to look at), but a loop that is not stable on
    // the emulator must not pass a script's check.
    fmt::print(stderr, "marths design: the loop is NOT STABLE on the emulator's equations of {}\n", o.check.string());
    return 1;
  }
  return 0;
}

}  // namespace marths::launcher
