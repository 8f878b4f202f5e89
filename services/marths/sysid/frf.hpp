// Frequency response matrix from records: the H1 estimator with Welch
// averaging (Hann window, constant detrend per segment), one-sided spectral
// densities scaled as scipy.signal.csd(..., scaling='density') does, and
// the multiple coherence of each output. Pure math (FFTW), no DDS.
#pragma once

#include <complex>
#include <vector>

#include <Eigen/Dense>

namespace marths::sysid {

struct WelchOptions {
  int segment = 2048;  // samples per segment
  int overlap = 1024;  // samples shared by consecutive segments
};

struct FrfEstimate {
  double fs = 0.0;
  int segment = 0, overlap = 0, averages = 0;
  std::vector<double> f;                 // Hz, bins 0..segment/2
  // Per bin: Guu (m x m), Gyy (p x p), Gyu (p x m), with
  // Gyu(i, j) = scipy.signal.csd(u_j, y_i) and Guu(j, k) = csd(u_k, u_j).
  std::vector<Eigen::MatrixXcd> guu, gyy, gyu;
  std::vector<Eigen::MatrixXcd> h;       // H1 = Gyu Guu⁻¹ (p x m)
  std::vector<Eigen::VectorXd> coherence;  // multiple coherence per output (p)
};

// u: N x m inputs, y: N x p outputs, sampled at fs. Throws
// std::invalid_argument when the records differ in length, are shorter than
// one segment, or the segment parameters are inconsistent; bins where Guu is
// singular (no excitation) get NaN.
FrfEstimate estimate_h1(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y, double fs, const WelchOptions& o);

}  // namespace marths::sysid
