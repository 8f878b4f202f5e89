// The feedforward half of the compensator (paper 3.3 iv): an inverse of the
// identified MIMO model H(s) (x_cmd -> x_meas) applied to the target.
//
// Why a polynomial inverse and not H^-1 itself: H is strictly proper (order
// 4 over order 3 per entry), so H^-1 is improper, and its zeros may lie in
// the right half plane (a delay fitted by a rational function gives
// non-minimum-phase zeros), so a model-matching inverse would need a filter
// and, for RHP zeros, a non-causal or approximate inversion. The targets are
// structural responses with nearly all their energy below a few Hz, where H
// is close to a delay with unity gain. There a real matrix polynomial
//   G(s) = G0 + G1 s + G2 s^2 + G3 s^3,   H(j w) G(j w) ~ I over the band,
// applied to the target is x_cmd = G0 x + G1 v + G2 a + G3 j: proper and
// stable by construction (no dynamics at all), MIMO (G0 undoes the DC
// coupling and gain errors), and it needs only what numsub already sends
// (x, v, a; the jerk j as a difference of a). It is the model-based form of
// the benchmark's third-order inverse feedforward.
//
// Why least squares over a band and not the series inverse at s = 0 (the
// moments, H G = I + O(s^4)): the series converges only within the slowest
// pole or zero of H, and the identified model has such pairs near 0.5 Hz
// (the lowest fitted line; y row of the paper rig's model: poles at -3.1 and
// -8.6 1/s), where the fit extrapolates. There the series inverse misses I
// by 0.06 at 1 Hz and by 7.8 at 5 Hz, the band fit by 0.002 and 0.002 (see
// tests/unit/test_design.cpp). For a model without slow dynamics the two
// agree (the test checks that too).
//
// It is discretised by what the controller does at the control rate: x, v,
// a interpolated linearly within the step, j constant over it; the model
// already contains that interpolation and the command hold (marths sysid
// fits to data taken through them). Pure math, no DDS.
#pragma once

#include <array>
#include <complex>
#include <filesystem>
#include <string>

#include <Eigen/Dense>

#include "common/formats/controller_file.hpp"
#include "common/formats/model.hpp"

namespace marths::design {

using formats::Matrix6;
using formats::Matrix6c;
// The model file (marths sysid's model.json) and the controller file are
// common/formats; the types they carry are the design's.
using formats::StateSpace;
using formats::check_model;
using formats::load_model;
using formats::response;
using formats::Feedforward;

// H_k, k = 0..n: H(s) = sum_k H_k s^k around s = 0 (H_0 = D - C A^-1 B,
// H_k = -C A^-(k+1) B).
std::array<Matrix6, 4> moments(const StateSpace& m);

// The series inverse of H to `order` (0..3): H G = I + O(s^(order+1)).
// Throws if H0 is singular (no DC gain to invert).
Feedforward series_inverse(const StateSpace& m, int order = 3);

// The band inverse: real G0..G_order minimising the sum over `lines` equally
// spaced lines on [0, band_hz] (0 included) of |H(j w) G(j w) - I|^2 (every
// entry, unweighted: rotations and translations alike, both near unity on
// the diagonal). Throws if the band or order is out of range.
Feedforward design_feedforward(const StateSpace& m, int order = 3, double band_hz = 5.0, int lines = 201);

// G(j 2 pi f).
Matrix6c response(const Feedforward& ff, double f_hz);

// max over 0..f_max (n lines) of the largest |entry| of H G - I.
double max_inverse_error(const StateSpace& m, const Feedforward& ff, double f_max_hz, int lines = 101);

// The controller file of `marths design` with its feedforward: the
// matrices, where they came from, and how well they invert the model
// (lqg.hpp's add_feedback adds the feedback).
formats::ControllerFile controller_file(const Feedforward& ff, const std::string& source, const StateSpace& m);
// controller_file(ff, source, m) written to `file`.
void write_controller(const std::filesystem::path& file, const Feedforward& ff, const std::string& source,
                      const StateSpace& m);

// A controller file of marths design, or a model.json of marths sysid (then
// designed here with the default order). Throws naming the file and field.
Feedforward load_feedforward(const std::filesystem::path& file);

}  // namespace marths::design
