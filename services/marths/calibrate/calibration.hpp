// Quasi-static calibration of the LBCB geometry (paper 3.3 ii). Pure: no DDS.
//
// The as-built box differs from the nominal pin file by pin errors; the
// controller knows only the nominal geometry. `marths calibrate` runs the
// loop through a quasi-static pattern of poses (common/calibration_pattern.hpp),
// each commanded through the IK of the current geometry, ramped and left to
// settle; from the record it averages a few DAQ scans at the end of each hold
// (LVDT strokes, load cells, string pots) and takes the reference
// instrument's pose (ReferencePose: the emulator's true pose within the
// instrument's accuracy, or a real instrument's log). Two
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
#include "common/calibration_pattern.hpp"

namespace marths::calibrate {

using lbcb::Vec6;

// The file and its struct are common/formats/calibration.hpp (the
// controller loads it without the fit).
using formats::Calibration;
using formats::load_calibration;
using formats::save_calibration;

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

// The record of a calibration pass, as the fit reads it: the DAQ scans and
// the reference instrument's samples, each on the test's clock (s since the
// start: a scan's tick / rates.control, the instrument's own timestamp).
struct DaqRecord {
  std::vector<double> time;
  std::vector<Vec6> stroke, force, ext;
};
struct ReferenceRecord {
  std::vector<double> time;
  std::vector<Vec6> pose;
};

// One Sample per pose window: the DAQ scans in its scan window (start, end] averaged,
// and the reference sample nearest to the window's middle within the second
// half of the hold. A pose without scans or without a reference sample
// there is left out and named in `problems` (with its index and times).
std::vector<Sample> samples_at(const std::vector<PoseWindow>& windows, const DaqRecord& daq,
                               const ReferenceRecord& reference, double settle_s,
                               std::vector<std::string>* problems = nullptr);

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

// Both errors of samples taken with cal.actuators, against the reference
// instrument.
Evaluation evaluate(const std::vector<Sample>& samples, const Calibration& cal);

}  // namespace marths::calibrate
