// Quasi-static calibration of the LBCB geometry (paper 3.3 ii). Pure: no DDS.
//
// The as-built box differs from the nominal pin file by pin errors; the
// controller knows only the nominal geometry. A quasi-static driver moves the
// (emulated) box through a pattern of poses, each commanded through the IK of
// the current geometry estimate, slowly ramped and left to settle, then
// averages a few DAQ scans (LVDT strokes, load cells, string pots) and reads a
// reference instrument (the plant's true pose plus uniform noise). Two
// independent least-squares fits (Ceres, AutoDiff, Levenberg–Marquardt) then
// estimate
//   (a) the string-pot geometry, minimising length_i(reference) − pot_i, and
//   (b) the actuator geometry, minimising IK_i(reference) − LVDT_i (optionally
//       LVDT_i − f_i/k_frame, the true pin-to-pin length),
// each over its 36 pin coordinates. The rest-relative length model leaves
// directions that the data barely see (e.g. sliding both pins of a leg along
// its axis); a Gaussian prior about the nominal pins (the pin-error std)
// fixes them, so every fit is a well-posed MAP estimate. The world frame is
// the reference instrument's, so there is no further gauge freedom.
#pragma once

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "common/formats/calibration.hpp"
#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"
#include "services/plant/lbcb_plant.hpp"

namespace marths::calibrate {

using lbcb::Vec6;

// The file and its struct are common/formats/calibration.hpp (the
// controller loads it without the fit).
using formats::Calibration;
using formats::load_calibration;
using formats::save_calibration;

// Half ranges of the calibration pattern: ±60 % of Table 1 in translation
// (x ±30 mm, y, z ±15 mm) and ±7° in rotation.
std::array<double, 6> default_pattern_range() noexcept;

// `n` poses uniform in the box ±half_range (seeded), keeping only those whose
// strokes (IK of `kin`) stay within `stroke_fraction` of the capacity; the
// rest pose is not included. Throws std::runtime_error if n poses cannot be
// found in 1000·n draws.
std::vector<Vec6> random_pattern(int n, const std::array<double, 6>& half_range,
                                 std::uint64_t seed, const lbcb::LbcbKinematics& kin,
                                 const lbcb::Capacity& capacity, double stroke_fraction = 0.85);

struct DriverOptions {
  double ramp_time = 0.5;    // s, smooth (cosine) ramp of the strokes to the new command
  double settle_time = 1.5;  // s, hold before the scans
  int scans = 8;             // DAQ scans averaged per pose (one per step)
  double reference_translation_noise = 0.02e-3;  // m, uniform ±
  // ±0.02 mm over a 0.15 m lever (the platform's half size): ≈ 0.0076°.
  double reference_rotation_noise = 0.02e-3 / 0.15;  // rad, uniform ±
  std::uint64_t reference_seed = 7;
};

// One settled pose of the pattern.
struct Sample {
  Vec6 target{};     // the pose asked for
  Vec6 command{};    // strokes commanded (IK of the geometry used)
  Vec6 stroke{};     // LVDT, averaged, m
  Vec6 force{};      // load cells, averaged, N
  Vec6 ext{};        // string pots, averaged, m
  Vec6 reference{};  // reference instrument: true pose + noise
  Vec6 true_pose{};  // noise-free, for diagnostics only
  double residual_speed = 0.0;  // max |velocity| component at the scans (settling check)
};

class QuasiStaticDriver {
 public:
  // The plant is the true box; it is not owned and must outlive the driver.
  QuasiStaticDriver(plant::LbcbPlant& plant, const DriverOptions& options);

  // Commands `target` through IK with `actuators`, ramps, settles, scans.
  // Throws std::runtime_error if the plant's interlock trips (naming it).
  Sample go_to(const Vec6& target, const lbcb::Geometry& actuators);
  std::vector<Sample> run(const std::vector<Vec6>& pattern, const lbcb::Geometry& actuators);
  // Back to the rest pose (same ramp and settling).
  void go_home(const lbcb::Geometry& actuators);

  plant::LbcbPlant& plant() noexcept { return plant_; }
  const DriverOptions& options() const noexcept { return opt_; }

 private:
  void move(const Vec6& strokes);
  plant::LbcbPlant& plant_;
  DriverOptions opt_;
  Vec6 last_cmd_{};
  std::mt19937_64 rng_;
};

struct FitOptions {
  double prior_sigma = 0.003;  // m, pin-error std of the prior about nominal
  double data_sigma = 1e-5;    // m, per-residual weight (reference + sensor noise)
  // Fit the actuators to LVDT − f/k_frame (true pin-to-pin lengths) instead
  // of the LVDT. Off by default: the box is commanded on its LVDTs, so
  // fitting to the LVDT absorbs the (specimen-load dependent) frame yield
  // into the geometry and gives the smaller command error (see the report).
  bool subtract_frame_yield = false;
  std::array<double, 6> frame_stiffness{5e7, 5e7, 5e7, 5e7, 5e7, 5e7};  // N/m
  int max_iterations = 100;
};

struct FitSummary {
  double initial_cost = 0.0;
  double final_cost = 0.0;
  int iterations = 0;
  bool usable = false;          // Ceres: solution usable
  double rms_residual = 0.0;    // m, data residuals only, after the fit
  double max_pin_shift = 0.0;   // m, largest |fitted − start| pin move
};

// (a) String-pot geometry from Sample::ext vs Sample::reference.
lbcb::Geometry fit_string_pots(const lbcb::Geometry& start, const std::vector<Sample>& samples,
                               const FitOptions& options, FitSummary* summary = nullptr);
// (b) Actuator geometry from Sample::stroke (− force/k_frame) vs reference.
lbcb::Geometry fit_actuators(const lbcb::Geometry& start, const std::vector<Sample>& samples,
                             const FitOptions& options, FitSummary* summary = nullptr);
// Both; `start` is also the prior mean (the nominal geometry).
Calibration fit_calibration(const Calibration& start, const std::vector<Sample>& samples,
                            const FitOptions& options, FitSummary* pots = nullptr,
                            FitSummary* actuators = nullptr);

// Error statistics over a pattern: translation as |Δt| (m), rotation as
// |Δθ| (rad, the Euclidean norm of the three angle differences).
struct ErrorStats {
  double max_translation = 0.0;
  double rms_translation = 0.0;
  double max_rotation = 0.0;
  double rms_rotation = 0.0;
  int count = 0;
};

struct Evaluation {
  ErrorStats command;      // reference − target, commanded through IK(cal.actuators)
  ErrorStats measurement;  // FK(cal.string_pots, pots) − reference
  int forward_failures = 0;
};

// Drives `pattern` with cal.actuators and evaluates both errors against the
// reference instrument.
Evaluation evaluate(QuasiStaticDriver& driver, const std::vector<Vec6>& pattern,
                    const Calibration& cal);
// The same from samples already taken with cal.actuators.
Evaluation evaluate(const std::vector<Sample>& samples, const Calibration& cal);

}  // namespace marths::calibrate
