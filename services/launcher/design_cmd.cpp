#include "services/launcher/design_cmd.hpp"

#include <cmath>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "services/design/feedforward.hpp"
#include "services/design/lqg.hpp"

namespace marths::launcher {
namespace {

// The control rate the model was identified at (marths sysid writes it in
// fit.control_rate_hz), else 0.
double model_control_rate(const std::filesystem::path& model) {
  try {
    const YAML::Node j = YAML::LoadFile(model.string());
    if (j["fit"] && j["fit"]["control_rate_hz"]) return j["fit"]["control_rate_hz"].as<double>();
  } catch (const YAML::Exception&) {
  }
  return 0.0;
}

std::string db(double v) { return std::isfinite(v) ? fmt::format("{:.1f}", v) : std::string("inf"); }

}  // namespace

int design(const DesignOptions& o) {
  const design::StateSpace m = design::load_model(o.model);
  const design::Feedforward ff = design::design_feedforward(m, o.order, o.band_hz);
  std::string extra;
  if (!o.weights.empty()) {
    const design::LqgWeights w = design::load_weights(o.weights);
    double rate = o.control_rate_hz > 0 ? o.control_rate_hz : model_control_rate(o.model);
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
    extra = design::feedback_json(d);
  }
  design::write_controller(o.out, ff, std::filesystem::absolute(o.model).lexically_normal().string(), m, extra);
  fmt::print("marths design: feedforward of order {} fitted over 0-{:g} Hz from {} ({} states)\n", ff.order, o.band_hz, o.model.string(), m.a.rows());
  fmt::print("  diagonal G0 (DC inverse): {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f}\n", ff.g[0](0, 0), ff.g[0](1, 1),
             ff.g[0](2, 2), ff.g[0](3, 3), ff.g[0](4, 4), ff.g[0](5, 5));
  fmt::print("  diagonal G1 (lead, ms):   {:.3f} {:.3f} {:.3f} {:.3f} {:.3f} {:.3f}\n", 1e3 * ff.g[1](0, 0),
             1e3 * ff.g[1](1, 1), 1e3 * ff.g[1](2, 2), 1e3 * ff.g[1](3, 3), 1e3 * ff.g[1](4, 4), 1e3 * ff.g[1](5, 5));
  for (double f : {1.0, 2.0, 5.0, 10.0})
    fmt::print("  max |H G - I| over 0-{:g} Hz: {:.3g}\n", f, design::max_inverse_error(m, ff, f));
  fmt::print("marths design: {}\n", o.out.string());
  return 0;
}

}  // namespace marths::launcher
