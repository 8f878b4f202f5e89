#include "services/controller/parameters.hpp"

#include <fmt/format.h>

namespace marths::controller {

std::string check_value(const ParamSpec& p, double value, const Tunables& now) {
  if (!std::isfinite(value)) return fmt::format("{}: value {} is not a finite number", p.name, value);
  if (p.id == ParamId::feedforward && value != 0.0 && value != 1.0)
    return fmt::format("{}: value {:g} is neither 1 (on) nor 0 (off)", p.name, value);
  const bool low = p.min_exclusive ? !(value > p.min) : !(value >= p.min);
  if (low || value > p.max) {
    return fmt::format("{}: value {:g} {} outside its bounds {}{:g}, {:g}]", p.name, value, p.unit,
                       p.min_exclusive ? "(" : "[", p.min, p.max);
  }
  // The ramp to rest must stay below the interlock it would otherwise trip.
  if (p.id == ParamId::velocity_limit && value < now.ramp_velocity)
    return fmt::format("{}: value {:g} m/s is below controller.ramp_velocity {:g} m/s: the ramp to rest would trip it",
                       p.name, value, now.ramp_velocity);
  if (p.id == ParamId::ramp_velocity && value > now.velocity_limit)
    return fmt::format("{}: value {:g} m/s is above controller.velocity_limit {:g} m/s: the ramp to rest would trip it",
                       p.name, value, now.velocity_limit);
  return {};
}

}  // namespace marths::controller
