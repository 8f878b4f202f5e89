// Discrete algebraic Riccati equation, for the LQR and Kalman halves of the
// LQG/LTR feedback (services/marths/design/lqg.hpp):
//   X = A' X A - A' X B (R + B' X B)^-1 B' X A + Q,
// by the structured doubling algorithm (Chu, Fan, Lin 2005), quadratically
// convergent, with no eigenvector sort (unlike the Schur method of
// scipy.linalg.solve_discrete_are, which the test compares against). Also
// the zero-order-hold discretisation of a continuous state space at the
// control rate. Pure math.
#pragma once

#include <Eigen/Dense>

namespace marths::design {

struct DareResult {
  Eigen::MatrixXd x;     // the stabilising solution
  Eigen::MatrixXd k;     // LQR gain (R + B' X B)^-1 B' X A: u = -K x
  int iterations = 0;
  double residual = 0;   // max |entry| of the equation's residual, relative to max |X|
};

// Throws on mismatched sizes, R not positive definite, or no convergence in
// max_iterations (with the last relative change).
DareResult solve_dare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                      const Eigen::MatrixXd& r, int max_iterations = 100, double tolerance = 1e-13);

// Balances m in place by a diagonal similarity with powers of two
// (m <- D^-1 m D, row and column norms alike; Parlett-Reinsch, as LAPACK's
// gebal without permutation) and returns D's diagonal.
Eigen::VectorXd balance(Eigen::MatrixXd& m);

// ZOH: Ad = e^(A dt), Bd = int_0^dt e^(A s) ds B (one matrix exponential of
// the augmented [[A B], [0 0]] dt).
void zoh(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double dt, Eigen::MatrixXd& ad, Eigen::MatrixXd& bd);

}  // namespace marths::design
