// Parameter checks shared by the plant models: each throws
// std::invalid_argument naming the field and the offending value.
#pragma once

#include <charconv>
#include <cmath>
#include <stdexcept>
#include <string>
#include <string_view>

#include "services/plant/plant_model.hpp"

namespace marths::plant::checks {

inline std::string number(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  if (res.ec != std::errc{}) return "?";
  return std::string(buf, res.ptr);
}

[[noreturn]] inline void fail(const std::string& what, double v, std::string_view rule) {
  throw std::invalid_argument(what + " = " + number(v) + ": " + std::string(rule));
}

inline void require_finite(const std::string& what, double v) {
  if (!std::isfinite(v)) fail(what, v, "must be finite");
}

inline void require_positive(const std::string& what, double v) {
  require_finite(what, v);
  if (!(v > 0.0)) fail(what, v, "must be > 0");
}

inline void require_non_negative(const std::string& what, double v) {
  require_finite(what, v);
  if (!(v >= 0.0)) fail(what, v, "must be >= 0");
}

// A sensor channel; `base` names it, e.g. "plant.stroke[2]".
inline void validate_sensor(const std::string& base, const SensorParams& s) {
  require_positive(base + ".range", s.range);
  require_non_negative(base + ".noise_std", s.noise_std);
  if (s.bits < 2 || s.bits > 24) {
    throw std::invalid_argument(base + ".bits = " + std::to_string(s.bits) + ": must be in [2, 24]");
  }
}

}  // namespace marths::plant::checks
