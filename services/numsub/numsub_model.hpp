// The numerical substructure as a pure model: linear structural dynamics
//   M u'' + C u' + K u = -M (iota_x ag_x + iota_y ag_y + iota_z ag_z) - B r_E
// (paper Eq. 2 with R^N(u) = K u), integrated with SUNDIALS at a fixed step.
// No DDS inside; the node in numsub_node.cpp feeds it.
#pragma once

#include <array>
#include <memory>
#include <stdexcept>

#include <Eigen/Dense>

namespace marths::numsub {

using Vec6 = std::array<double, 6>;

// The structural model. n = M.rows(). B (n x 6) maps the six Cartesian DOFs of
// the experimental interface onto the model's DOFs: boundary displacement
// x_b = B^T u, and the measured restoring force enters as B r_E.
struct LinearModel {
  Eigen::MatrixXd M, C, K;
  Eigen::MatrixXd iota;   // n x 3: influence of ground acceleration in x, y, z
  Eigen::MatrixXd B;      // n x 6
  // Throws std::invalid_argument naming the matrix and the offending size or
  // value (non-square, mismatched sizes, non-finite, M not positive definite).
  void validate() const;
};

// The paper's example: an SDOF whose frequency and damping ratio are those of
// the whole structure (numerical plus physical column), so
//   m = (k_num + k_phys) / (2 pi f)^2,  c = 2 zeta (2 pi f) m,
// with the numerical stiffness k_num in the model and the physical one
// supplied by the experiment through r_E. `direction` 0..2 is the ground
// motion direction and Cartesian DOF of the boundary (x, y, z).
// Throws std::invalid_argument on non-positive values.
LinearModel make_sdof(double k_num, double k_phys, double frequency_hz, double damping_ratio,
                      int direction = 0);

// One RAII owner of a SUNDIALS context and an ARKODE ERKStep integrator (fixed
// step, 4th-order explicit Runge-Kutta) on the first-order form
// y = [u; u'], y' = [u'; M^-1 (F(t) - C u' - K u - B r_E)].
// Ground acceleration is linear within a step, r_E held constant (ZOH).
// Every SUNDIALS flag is checked; failures throw std::runtime_error with the
// function name and flag.
class Integrator {
 public:
  // Validates the model; throws std::invalid_argument for a non-positive dt or
  // one outside the RK4 stability region of the model's fastest mode (an
  // explicit method would otherwise diverge silently).
  Integrator(const LinearModel& model, double dt);
  ~Integrator();
  Integrator(const Integrator&) = delete;
  Integrator& operator=(const Integrator&) = delete;

  // Advance from t to t + dt. ag0/ag1: ground acceleration (x, y, z, m/s^2)
  // at the start and end of the step. r_e: measured restoring force (6).
  void step(const std::array<double, 3>& ag0, const std::array<double, 3>& ag1,
            const Vec6& r_e);

  // Initial (or restart) conditions at the current time; the state starts at
  // rest otherwise. Throws std::invalid_argument on a size mismatch or a
  // non-finite value.
  void set_state(const Eigen::VectorXd& u, const Eigen::VectorXd& v);

  double time() const;
  const Eigen::VectorXd& displacement() const;   // u, size n
  const Eigen::VectorXd& velocity() const;       // u', size n
  // Acceleration at the current time with the given inputs (for the Target's a).
  Eigen::VectorXd acceleration(const std::array<double, 3>& ag, const Vec6& r_e) const;

  // Boundary (Cartesian) displacement, velocity and acceleration: B^T u etc.
  void boundary(const std::array<double, 3>& ag, const Vec6& r_e, Vec6& x, Vec6& v,
                Vec6& a) const;

  long steps_taken() const;        // ARKODE's own count, for checks
 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace marths::numsub
