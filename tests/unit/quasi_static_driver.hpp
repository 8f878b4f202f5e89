// The unit tests' in-process driver of the emulated LBCB for the calibration
// fit: it commands each pose through IK, ramps, settles, averages a few DAQ
// scans and reads the box's true pose plus uniform noise as the reference
// instrument, by function calls. `marths calibrate` does the same through
// the loop over DDS; this harness tests the fit alone, without processes.
#pragma once

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "services/marths/calibrate/calibration.hpp"
#include "services/plant/lbcb_plant.hpp"

namespace marths::calibrate {

struct DriverOptions {
  double ramp_time = 0.5;    // s, smooth (cosine) ramp of the strokes to the new command
  double settle_time = 1.5;  // s, hold before the scans
  int scans = 8;             // DAQ scans averaged per pose (one per step)
  double reference_translation_noise = 0.02e-3;      // m, uniform ±
  double reference_rotation_noise = 0.02e-3 / 0.15;  // rad, uniform ±
  std::uint64_t reference_seed = 7;
};

class QuasiStaticDriver {
 public:
  QuasiStaticDriver(plant::LbcbPlant& plant, const DriverOptions& options)
      : plant_(plant), opt_(options), last_cmd_(plant.applied_command()), rng_(options.reference_seed) {}

  Sample go_to(const Vec6& target, const lbcb::Geometry& actuators) {
    const lbcb::LbcbKinematics kin(actuators, actuators);
    Sample s;
    s.target = target;
    kin.inverse(target, s.command);
    move(s.command);
    plant::DaqReading d;
    for (int k = 0; k < opt_.scans; ++k) {
      if (k > 0) plant_.step(s.command);
      plant_.measure(d);
      for (int i = 0; i < 6; ++i) {
        s.stroke[i] += d.stroke[i] / opt_.scans;
        s.force[i] += d.force[i] / opt_.scans;
        s.ext[i] += d.ext[i] / opt_.scans;
      }
      for (double v : plant_.velocity()) s.residual_speed = std::max(s.residual_speed, std::abs(v));
    }
    s.true_pose = plant_.pose();
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int j = 0; j < 3; ++j) s.reference[j] = s.true_pose[j] + opt_.reference_translation_noise * u(rng_);
    for (int j = 3; j < 6; ++j) s.reference[j] = s.true_pose[j] + opt_.reference_rotation_noise * u(rng_);
    return s;
  }
  std::vector<Sample> run(const std::vector<Vec6>& pattern, const lbcb::Geometry& actuators) {
    std::vector<Sample> out;
    for (const Vec6& q : pattern) out.push_back(go_to(q, actuators));
    return out;
  }
  plant::LbcbPlant& plant() noexcept { return plant_; }

 private:
  void move(const Vec6& strokes) {
    const double dt = plant_.dt();
    const int n_ramp = static_cast<int>(std::ceil(opt_.ramp_time / dt));
    const int n_hold = static_cast<int>(std::ceil(opt_.settle_time / dt));
    const Vec6 from = last_cmd_;
    Vec6 cmd{};
    for (int k = 1; k <= n_ramp + n_hold; ++k) {
      const double a = k >= n_ramp ? 1.0 : 0.5 - 0.5 * std::cos(std::numbers::pi * k / n_ramp);
      for (int i = 0; i < 6; ++i) cmd[i] = from[i] + a * (strokes[i] - from[i]);
      plant_.step(cmd);
      if (plant_.interlock().tripped) {
        throw std::runtime_error(std::string("quasi-static driver: interlock tripped (") +
                                 plant::to_string(plant_.interlock().reason) + ")");
      }
    }
    last_cmd_ = strokes;
  }
  plant::LbcbPlant& plant_;
  DriverOptions opt_;
  Vec6 last_cmd_{};
  std::mt19937_64 rng_;
};

inline Evaluation evaluate(QuasiStaticDriver& driver, const std::vector<Vec6>& pattern, const Calibration& cal) {
  return evaluate(driver.run(pattern, cal.actuators), cal);
}

}  // namespace marths::calibrate
