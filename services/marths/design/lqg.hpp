// The feedback half of the compensator (paper 3.3 iv): LQG/LTR on
// the Cartesian tracking error, designed on marths sysid's identified model
// H(s) (x_cmd -> x_meas) and discretised at the control rate.
//
// Error space. With the feedforward x_ff making the model's response follow
// the target r, the deviation dx = x_ref - x of the plant from the state it
// would have under x_ff alone obeys
//   dx[k+1] = Ad dx[k] - Bd u[k] + w,   e[k] = r - x_meas = C dx[k] + v,
// u the feedback's share of x_cmd = x_ff + u. What drives dx is everything
// the model does not know (its error, the plant's drift from it, offsets of
// the kinematics), not the target. The LQG compensator of that system, with
// an integral of e for zero steady-state error, is a dynamic map e -> u:
//   xh  = xi + M (e - C xi)              Kalman, current-estimate form
//   u   = sat(Kx xh + Kz z)              LQR on [dx; z], limited per DOF
//   xi' = Ad xh - Bd u                   the limited u (anti-windup 1)
//   z'  = z + dt e, frozen while u is at its limit (anti-windup 2)
// Kx, Kz: DARE(Aa, Ba, Q, R) with Aa = [[Ad, 0], [dt C, I]], Ba = [Bd; 0],
// Q = blkdiag(C' Qe C, Qz) (the DARE depends on the sign of B only through
// K, so u = +K x for the -Bd of the error dynamics).
// M = P C' (C P C' + V)^-1, P: DARE(Ad', C', W, V), with W = q^2 Bd S Bd':
// noise S at the plant input, scaled by the LTR parameter q. Raising q
// recovers the LQR loop at the plant input (Doyle-Stein, input side) where
// the model allows it: the model is not minimum phase (the fitted delay),
// so the recovery is partial and the margins are those computed here, not
// the LQR's guaranteed ones.
//
// Why the current-estimate form: the DAQ scan of tick i arrives before the
// command of tick i is computed, so the estimate can use it (one tick less
// lag in the loop than the predictor form).
//
// Roll-off (weight rolloff_hz, per DOF, 0: none). The identified model is a
// fit over 0.5-25 Hz; above it the box has lightly damped modes that are
// not in it (the platform's y-rx sway at 58.7 Hz, zeta 0.024, then 95-223
// Hz; README, ff+fb section), so an LQG/LTR
// loop whose gain is still near one there is stable on the model and not
// on the box. A second-order Butterworth low-pass F per DOF (ZOH at dt) in
// series with the compensator's output, u = F v, makes the loop fall off
// by 40 dB a decade above rolloff_hz. It is part of the design model,
// P = G F (states [dx; xf], input v), so the LQR, the Kalman filter (noise
// at v) and the margins (loop broken at v) all see its phase lag: the
// design trades it off instead of discovering it on the rig. The limit
// acts on v (F's DC gain is 1, its step overshoot 4.3 %).
//
// The model's companion form (entries 1 to 1e9) is balanced by a diagonal
// similarity before anything else. Pure math, no DDS.
#pragma once

#include <array>
#include <filesystem>
#include <string>

#include <Eigen/Dense>

#include "services/marths/design/feedforward.hpp"

namespace marths::design {

using Array6d = std::array<double, 6>;

// The design's input (YAML, `marths design --weights FILE`, section lqg).
// Per Cartesian DOF (x y z rx ry rz), SI: m and rad.
struct LqgWeights {
  Array6d error{1, 1, 1, 1, 1, 1};                      // Qe on e (1/m^2, 1/rad^2 relative)
  Array6d integral{0, 0, 0, 0, 0, 0};                   // Qz on the integral of e (per s^2)
  Array6d command{1, 1, 1, 1, 1, 1};                    // R on u
  Array6d sensor_noise{5e-6, 5e-6, 5e-6, 1e-4, 1e-4, 1e-4};  // V = diag(std^2), m / rad
  Array6d input_noise{1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3};  // S = diag(std^2), m / rad
  double ltr_q = 1.0;                                   // W = q^2 Bd S Bd'
  Array6d limit{2e-3, 2e-3, 2e-3, 0.01, 0.01, 0.01};   // |v| <= limit (v = u without a roll-off), m / rad
  Array6d rolloff_hz{0, 0, 0, 0, 0, 0};                 // output low-pass corner, Hz; 0: none
  // Throws naming the field and value (negative, non-finite, zero command weight).
  void validate(const std::string& what) const;
};

// Reads the `lqg` section of a YAML file; absent keys keep their defaults,
// unknown keys are errors naming them.
LqgWeights load_weights(const std::filesystem::path& file);

// Balances a state space by a diagonal similarity of A (A' = D^-1 A D,
// B' = D^-1 B, C' = C D): the same transfer function.
StateSpace balanced(const StateSpace& m);

// Margins of the loop broken at the plant input, from a frequency sweep of
// L(e^(j w dt)) = K(z) G(z) (0.01 Hz .. Nyquist, log spaced).
struct Margins {
  // Loop at a time at input i, the others closed: l_i = 1/S_ii - 1; the
  // smallest margins over all crossings, and the first gain crossover.
  Array6d gain_margin_db{}, phase_margin_deg{}, crossover_hz{};
  // MIMO: balanced disk margin alpha = 2 / max sigma(S - T) at the input,
  // and the gain and phase variations it guarantees on all inputs at once.
  double disk_alpha = 0, disk_gain_margin_db = 0, disk_phase_margin_deg = 0;
  double peak_sensitivity = 0, peak_complementary = 0;  // max sigma(S), max sigma(T)
  double peak_sensitivity_hz = 0;
  // max sigma(S) of the LQR loop Ka (zI - Aa)^-1 Ba: the loop LTR tries to recover.
  double lqr_peak_sensitivity = 0;
  // |S_ii| at 1 Hz (the paper example's frequency): how much of the
  // feedforward's error the feedback takes off there.
  Array6d sensitivity_1hz{};
};

// The roll-off F of the weights at dt: xf' = af xf + bf v, u = cf xf + df v
// (two states per DOF with rolloff_hz > 0; a DOF without passes v through).
using formats::OutputFilter;
OutputFilter output_filter(const Array6d& rolloff_hz, double dt);

// The plant (ad, bd, c) in series after the filter: states [x; xf], input v.
void series_with_filter(const Eigen::MatrixXd& ad, const Eigen::MatrixXd& bd, const Eigen::MatrixXd& c,
                        const OutputFilter& f, Eigen::MatrixXd& pa, Eigen::MatrixXd& pb, Eigen::MatrixXd& pc);

struct LqgDesign {
  double dt = 0;                  // control period, s
  LqgWeights weights;
  StateSpace model;               // balanced continuous model it was designed on
  OutputFilter filter;            // the roll-off (no states without one)
  // The design plant at dt: the model's ZOH, in series after the filter
  // (states [dx; xf], input v); without a roll-off the model's ZOH alone.
  Eigen::MatrixXd ad, bd, c;
  Eigen::MatrixXd kx, kz;         // 6 x n, 6 x 6
  Eigen::MatrixXd m;              // n x 6: current-estimate Kalman gain
  int lqr_iterations = 0, kalman_iterations = 0;
  double lqr_residual = 0, kalman_residual = 0;
  double max_closed_loop_pole = 0;  // |lambda| max of plant + compensator
  Margins margins;
};

// Throws on a model with a direct feedthrough (D != 0), bad weights, a
// non-positive dt, a Riccati equation without a stabilising solution, or a
// closed loop with a pole on or outside the unit circle (naming it).
LqgDesign design_lqg(const StateSpace& model, double dt, const LqgWeights& w);

// The compensator e -> u as a discrete state space on [xi; z] (no limit):
//   s' = Ak s + Bk e,  u = Ck s + Dk e.
void compensator_state_space(const LqgDesign& d, Eigen::MatrixXd& ak, Eigen::MatrixXd& bk, Eigen::MatrixXd& ck,
                             Eigen::MatrixXd& dk);

// Closed loop of the design model with the compensator (e = -y): its A.
Eigen::MatrixXd closed_loop(const LqgDesign& d);

Margins compute_margins(const LqgDesign& d, int lines = 2000);

// The design's compensator (with its roll-off) on another plant at the same
// dt, x' = phi x + gamma u, y = c x (e.g. sysid::emulator_tick_model, the
// emulator's own equations, which cover the band the model does not): the
// loop's largest closed-loop |z|, the frequency of that pole, and the
// margins of that loop (broken at v, as compute_margins).
struct PlantCheck {
  double max_pole = 0, max_pole_hz = 0;
  // The least damped oscillatory closed-loop pole (above 1 Hz): a lightly
  // damped mode of the plant that the loop takes damping from shows here
  // long before max_pole reaches 1; and the plant's own mode nearest it.
  double least_damping = 1, least_damped_hz = 0;
  double plant_least_damping = 1, plant_least_damped_hz = 0;
  Margins margins;
};
PlantCheck check_on_plant(const LqgDesign& d, const Eigen::MatrixXd& phi, const Eigen::MatrixXd& gamma,
                          const Eigen::MatrixXd& c, int lines = 2000);

// What the controller runs of the design (its gains at dt, the roll-off,
// the limit).
using FeedbackMatrices = formats::FeedbackGains;
FeedbackMatrices feedback_gains(const LqgDesign& d);

// The design's feedback and margins into a controller file (controller_file
// of feedforward.hpp).
void add_feedback(formats::ControllerFile& file, const LqgDesign& d);

// The feedback of a controller file of marths design. Throws naming the file
// and field, or if the file has no feedback section.
using formats::read_feedback;

}  // namespace marths::design
