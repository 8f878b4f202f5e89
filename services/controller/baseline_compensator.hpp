// The classical baseline of the comparison: polynomial
// extrapolation of the target over the rig's delay, the compensator of the
// early RTHS tests (Horiuchi et al. 1999, Nakashima's group), here per DOF
// and with the identified delay, and nothing else: no gain correction, no
// coupling. controller.compensation: extrapolation.
//
//   x_cmd,d(t) = x_d(t + tau_d) ~ x_d + tau_d v_d + tau_d^2/2 a_d + tau_d^3/6 j_d
//
// with x, v, a of the target from numsub (interpolated within the step) and
// j the jerk over the step, tau_d the equivalent delay of the identified
// diagonal entry H_dd at f_ref: -arg H_dd(j 2 pi f_ref) / (2 pi f_ref).
//
// Why the Taylor form from numsub's derivatives and not a Lagrange
// polynomial through the last target samples: the delay is about 14 ms,
// 14 simulation steps ahead of samples 1 ms apart; a cubic through four of
// them weighs them by coefficients of several hundred, so any roughness of
// the targets (they carry the measured restoring force's noise) would be
// amplified by that much. numsub sends exact x, v, a; the extrapolation
// from them is the same polynomial without the ill-conditioning, so the
// baseline is a fair (if anything, a strong) one.
//
// Why it runs as a Compensator: the extrapolation is the real matrix
// polynomial G(s) = I + T s + T^2/2 s^2 + T^3/6 s^3 (T = diag(tau)), the
// form marths design's feedforward already has. The real-time part is
// Compensator::apply (noexcept, no allocation); this file only builds the
// diagonal G from the model. Pure math, no DDS.
#pragma once

#include <array>
#include <filesystem>

#include "common/formats/controller_file.hpp"
#include "common/formats/model.hpp"

namespace marths::controller {

// tau_d = -arg H_dd(j 2 pi f_ref) / (2 pi f_ref), s, for d = x y z rx ry rz.
// Throws if a diagonal entry is zero at f_ref or its lag is not within
// (0, 0.5 s) (nothing a delay compensator could use).
std::array<double, 6> equivalent_delays(const formats::StateSpace& m, double f_ref_hz = 1.0);

// G0 = I, G_k = diag(tau^k / k!) for k = 1..order (0..3).
formats::Feedforward extrapolation_polynomial(const std::array<double, 6>& delay_s, int order = 3);

// From controller.model: marths sysid's model.json, or a marths design file
// (then from the model it names in `source_model`). Throws naming the file.
formats::Feedforward load_extrapolation(const std::filesystem::path& file, double f_ref_hz = 1.0);

}  // namespace marths::controller
