// A parametric MIMO model fitted to a measured frequency response: one
// common denominator per output (row), H_ij(s) = N_ij(s) / D_i(s), D_i monic
// of order n and stable by construction (a product of quadratic factors
// s² + 2ζω s + ω², min_damping ≤ ζ ≤ 1, and s + c, with ω and c at least
// the lowest fitted line, 2π f_min: poles below it are not identifiable;
// how many of each follows from the initial roots), N_ij of
// degree n − 1 (strictly proper, as the servo loop is). Initial values by
// Sanathanan–Koerner iterations (linear least squares), then Ceres
// Levenberg–Marquardt on the complex error, weighted by the multiple
// coherence of the row: w(f) = γ²/(1 − γ²), so lines that noise spoils
// count less, and by the excitation scales so that entries of mixed units
// (m/m, m/rad, rad/m) weigh alike. Pure math, no DDS.
#pragma once

#include <complex>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/formats/model.hpp"

namespace marths::sysid {

struct FitOptions {
  int order = 4;               // n, per row
  double f_min = 0.1, f_max = 25.0;  // Hz: the lines fitted
  Eigen::VectorXd in_scale;    // per input (size m): its typical amplitude (excitation rms)
  Eigen::VectorXd out_scale;   // per output (size p)
  double max_weight = 1e4;     // cap of γ²/(1 − γ²)
  double min_damping = 0.02;   // ζ of every quadratic factor at least this
  int sk_iterations = 8;
  int max_iterations = 200;    // Ceres
};

// One output: D(s) = s^n + den[n-1] s^(n-1) + ... + den[0] and
// N_j(s) = num(j, n-1) s^(n-1) + ... + num(j, 0); SI, s in 1/s.
struct RowModel {
  Eigen::VectorXd den;        // n
  Eigen::MatrixXd num;        // m x n
  Eigen::VectorXcd poles;     // roots of D, 1/s
  int iterations = 0;         // Ceres
  double initial_cost = 0.0, final_cost = 0.0;
};

// A continuous state-space realisation x' = A x + B u, y = C x + D u
// (observable canonical form of each row, rows stacked: n states per
// output): what model.json carries (common/formats/model.hpp).
using formats::StateSpace;

struct MimoModel {
  std::vector<RowModel> rows;  // p
  int inputs = 0;
  std::complex<double> entry(int i, int j, double f_hz) const;
  Eigen::MatrixXcd eval(double f_hz) const;
  StateSpace realize() const;
};

// f: Hz per line; h: p x m per line; coherence: p per line (NaN lines are
// skipped). Throws std::invalid_argument on inconsistent sizes, no usable
// line, or fewer lines than parameters per row.
MimoModel fit_mimo(const std::vector<double>& f, const std::vector<Eigen::MatrixXcd>& h,
                   const std::vector<Eigen::VectorXd>& coherence, const FitOptions& o);

}  // namespace marths::sysid
