#include "services/controller/compensator.hpp"

#include <stdexcept>

#include <fmt/format.h>

#include "common/formats/controller_file.hpp"
#include "services/controller/baseline_compensator.hpp"

namespace marths::controller {

Compensator::Compensator(const formats::Feedforward& ff, double sim_dt)
    : active_(true), order_(ff.order), dt_(sim_dt) {
  if (!(sim_dt > 0.0)) throw std::runtime_error(fmt::format("compensator: step {} s must be positive", sim_dt));
  if (ff.order < 0 || ff.order > 3) throw std::runtime_error(fmt::format("compensator: order {} not in 0..3", ff.order));
  for (std::size_t k = 0; k < 4; ++k)
    for (int i = 0; i < 6; ++i)
      for (int c = 0; c < 6; ++c) g_[k][static_cast<std::size_t>(i * 6 + c)] = ff.g[k](i, c);
}

void Compensator::set_lowpass(double lowpass_hz) {
  if (!std::isfinite(lowpass_hz) || lowpass_hz < 0.0)
    throw std::runtime_error(fmt::format("compensator: low-pass {} Hz must be >= 0 (0: off)", lowpass_hz));
  lowpass_hz_ = lowpass_hz;
  alpha_n_ = 0;
}

Compensator make_compensator(const std::string& mode, const std::filesystem::path& model, double sim_dt,
                             double lowpass_hz) {
  // benchmark_sample forms the command itself (benchmark_sample.hpp).
  if (mode == "none" || mode == "benchmark_sample") return Compensator();
  Compensator c;
  // ff+fb: the feedback is services/controller/feedback.hpp; the +adaptive
  // modes add the actuator-space layer (adaptive_stroke.hpp) beneath it.
  if (mode == "feedforward" || mode == "ff+fb" || mode == "ff+adaptive" || mode == "ff+fb+adaptive") {
    if (model.empty()) throw std::runtime_error(fmt::format("controller.compensation {} needs controller.model", mode));
    const formats::Feedforward ff = formats::read_feedforward(model);
    try {
      c = Compensator(ff, sim_dt);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(fmt::format("{}: {}", model.string(), e.what()));
    }
  } else if (mode == "extrapolation") {  // the classical baseline (baseline_compensator.hpp)
    if (model.empty()) throw std::runtime_error("controller.compensation extrapolation needs controller.model");
    c = Compensator(load_extrapolation(model), sim_dt);
  }
  if (c.active()) {
    c.set_lowpass(lowpass_hz);
    return c;
  }
  throw std::runtime_error(
      fmt::format("controller.compensation '{}' is not one of none, feedforward, ff+fb, ff+adaptive, ff+fb+adaptive, "
                  "extrapolation, benchmark_sample", mode));
}

}  // namespace marths::controller
