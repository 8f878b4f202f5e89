#include "services/plant/uncertainty.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include <fmt/format.h>

namespace marths::plant {
namespace {

class Normal {
 public:
  explicit Normal(std::uint64_t seed) : rng_(seed) {}
  // A standard normal, |z| <= limit.
  double next(double limit) {
    for (;;) {
      const double z = raw();
      if (std::abs(z) <= limit) return z;
    }
  }

 private:
  double uniform() {  // (0, 1]
    return (static_cast<double>(rng_() >> 11) + 1.0) * 0x1.0p-53;
  }
  double raw() {
    if (have_) {
      have_ = false;
      return spare_;
    }
    const double r = std::sqrt(-2.0 * std::log(uniform()));
    const double t = 2.0 * std::numbers::pi * uniform();
    spare_ = r * std::sin(t);
    have_ = true;
    return r * std::cos(t);
  }
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool have_ = false;
};

std::string list(const Vec6& v, const char* f) {
  std::string s = "[";
  for (int i = 0; i < 6; ++i) s += (i ? ", " : "") + fmt::format(fmt::runtime(f), v[static_cast<std::size_t>(i)]);
  return s + "]";
}

}  // namespace

UncertaintyDraw draw_uncertainty(std::uint64_t seed, const std::array<ActuatorParams, 6>& nominal,
                                 const UncertaintySigma& sigma) {
  Normal n(seed);
  UncertaintyDraw d;
  d.seed = seed;
  // Actuator by actuator, beta1, beta2, a3; then the specimen: adding a
  // parameter later appends to the sequence rather than reshuffling it.
  for (std::size_t i = 0; i < 6; ++i) {
    d.beta1[i] = nominal[i].beta1 + sigma.beta1 * n.next(sigma.truncate);
    d.beta2[i] = nominal[i].beta2 + sigma.beta2 * n.next(sigma.truncate);
    d.a3[i] = std::max(sigma.a3_min, nominal[i].a3 + sigma.a3 * n.next(sigma.truncate));
  }
  const double rel = sigma.stiffness_abs > 0.0 && sigma.stiffness_nominal > 0.0
                         ? sigma.stiffness_abs / sigma.stiffness_nominal
                         : sigma.stiffness;
  d.stiffness_factor = 1.0 + rel * n.next(sigma.truncate);
  return d;
}

void apply_uncertainty(const UncertaintyDraw& d, std::array<ActuatorParams, 6>& actuators) noexcept {
  for (std::size_t i = 0; i < 6; ++i) {
    actuators[i].beta1 = d.beta1[i];
    actuators[i].beta2 = d.beta2[i];
    actuators[i].a3 = d.a3[i];
  }
}

std::string describe(const UncertaintyDraw& d) {
  return fmt::format("plant.uncertainty.seed {}: beta1 {}, beta2 {}, a3 {} (per actuator), specimen stiffness x {:.4f}",
                     d.seed, list(d.beta1, "{:.2f}"), list(d.beta2, "{:.5g}"), list(d.a3, "{:.3f}"),
                     d.stiffness_factor);
}

}  // namespace marths::plant
