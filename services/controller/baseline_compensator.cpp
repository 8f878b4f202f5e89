#include "services/controller/baseline_compensator.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace marths::controller {

std::array<double, 6> equivalent_delays(const formats::StateSpace& m, double f_ref_hz) {
  if (!(f_ref_hz > 0.0) || !std::isfinite(f_ref_hz))
    throw std::invalid_argument(fmt::format("extrapolation: reference frequency {} Hz must be positive", f_ref_hz));
  const formats::Matrix6c h = formats::response(m, f_ref_hz);
  static const char* const dof[6] = {"x", "y", "z", "rx", "ry", "rz"};
  std::array<double, 6> tau{};
  for (int d = 0; d < 6; ++d) {
    const std::complex<double> hd = h(d, d);
    if (std::abs(hd) == 0.0)
      throw std::invalid_argument(fmt::format("extrapolation: H_{0}{0} is zero at {1} Hz", dof[d], f_ref_hz));
    const double t = -std::arg(hd) / (2.0 * std::numbers::pi * f_ref_hz);
    if (!(t > 0.0 && t < 0.5))
      throw std::invalid_argument(fmt::format("extrapolation: H_{0}{0} lags {1:.4g} s at {2} Hz, not within (0, 0.5) s",
                                              dof[d], t, f_ref_hz));
    tau[static_cast<std::size_t>(d)] = t;
  }
  return tau;
}

formats::Feedforward extrapolation_polynomial(const std::array<double, 6>& delay_s, int order) {
  if (order < 0 || order > 3) throw std::invalid_argument(fmt::format("extrapolation: order {} not in 0..3", order));
  formats::Feedforward ff;
  ff.order = order;
  ff.band_hz = 0.0;
  for (auto& g : ff.g) g.setZero();
  for (int d = 0; d < 6; ++d) {
    const double t = delay_s[static_cast<std::size_t>(d)];
    if (!std::isfinite(t) || t < 0.0)
      throw std::invalid_argument(fmt::format("extrapolation: delay {} s of DOF {} must be finite and >= 0", t, d));
    double tk = 1.0, fact = 1.0;
    for (int k = 0; k <= order; ++k) {
      ff.g[static_cast<std::size_t>(k)](d, d) = tk / fact;
      tk *= t;
      fact *= k + 1;
    }
  }
  return ff;
}

formats::Feedforward load_extrapolation(const std::filesystem::path& file, double f_ref_hz) {
  const formats::Json j = formats::read_json(file);
  std::filesystem::path model = file;
  if (!j.is_object() || !j.contains("A")) {
    const formats::Json& source = formats::member(j, "source_model");
    if (!source.is_string())
      throw std::runtime_error(fmt::format("{}: controller.compensation extrapolation needs marths sysid's model.json "
                                           "(or a marths design file naming it in 'source_model')", file.string()));
    model = source.get<std::string>();
    if (!std::filesystem::exists(model))
      throw std::runtime_error(fmt::format("{}: its source_model '{}' does not exist", file.string(), model.string()));
  }
  try {
    return extrapolation_polynomial(equivalent_delays(formats::load_model(model), f_ref_hz));
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(fmt::format("{}: {}", model.string(), e.what()));
  }
}

}  // namespace marths::controller
