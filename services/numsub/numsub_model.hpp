// The numerical substructure as a pure model: linear structural dynamics
//   M u'' + C u' + K u = -M (iota_x ag_x + iota_y ag_y + iota_z ag_z) - B r_E
// (paper Eq. 2 with R^N(u) = K u), integrated with SUNDIALS at a fixed step,
// and the loop's step of a test's model (SubstructureModel, below).
// No DDS inside; the node in numsub_node.cpp feeds it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/ground_motion.hpp"
#include "common/vec6.hpp"

namespace marths {
struct TestDefinition;
}

namespace marths::numsub {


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

// What one step of the loop's model reports. The node turns a code into its
// Event and exit status; the step itself formats no text.
enum class StepCode {
  ok,                    // integrated k -> k+1; the targets of k+1 are filled
  end_of_record,         // k is the last step: nothing integrated, the test is complete
  non_finite_restoring,  // a restoring force is not finite: refused, nothing integrated
  not_converged,         // the step failed to converge; the state is the one at step k
  failed,                // the integrator threw (a SUNDIALS failure); failure() says why
};

// Cartesian displacement, velocity and acceleration of one interface: what
// a Target of that interface carries.
struct BoundaryState {
  Vec6 x{}, v{}, a{};
};

// The numerical substructure of a test definition with its ground motion,
// stepped by the loop: the paper's SDOF (structure.type sdof, Integrator) or
// a general structure (StructuralIntegrator, or CvodeReference for
// integrator.method cvode). Pure math: the node owns DDS, timing and the
// lifecycle, and feeds step() the restoring forces it received.
class SubstructureModel {
 public:
  // Builds the model; all that may fail fails here. records: one per
  // t.ground_motions entry, in that order; the test lasts t.duration_s or,
  // if that is 0 or longer, the shortest record. Throws what make_sdof,
  // model_from_definition and the integrators' constructors throw.
  SubstructureModel(const TestDefinition& t, std::vector<GroundMotion> records);
  ~SubstructureModel();
  SubstructureModel(const SubstructureModel&) = delete;
  SubstructureModel& operator=(const SubstructureModel&) = delete;

  std::size_t interfaces() const;
  const std::vector<int>& sites() const;   // site key of each interface
  const std::string& description() const;  // one line for the log
  double dt() const;
  std::uint64_t last_step() const;         // steps 0..last_step() have targets
  std::uint64_t step_index() const;        // k: the step whose targets are current

  // Targets of step k into out (one per interface). Real-time safe.
  StepCode targets(std::span<BoundaryState> out) noexcept;
  // With the restoring forces of step k (one per interface), integrates to
  // k + 1 and fills out with the targets of k + 1. Real-time safe: allocates
  // nothing on the ok path. On any other code but a failed of the targets,
  // k and the state are those before the call.
  StepCode step(std::span<const Vec6> r_e, std::span<BoundaryState> out) noexcept;

  // For the non-real-time side after a step: the integrator's message on
  // not_converged or failed, the interface of a non_finite_restoring.
  const char* failure() const;
  std::size_t refused_interface() const;

  class Backend;

 private:
  std::vector<GroundMotion> records_;
  std::vector<int> directions_;
  std::vector<int> sites_;
  std::string description_;
  double dt_ = 0.0;
  std::uint64_t n_steps_ = 0, k_ = 0;
  std::size_t refused_ = 0;
  std::array<char, 512> failure_{};
  std::unique_ptr<Backend> backend_;

  std::vector<Vec6> zero_forces_;  // the restoring forces before the first Restoring

  std::array<double, 3> ground(double t) const noexcept;
  StepCode targets_with(std::span<const Vec6> r_e, std::span<BoundaryState> out) noexcept;
};

}  // namespace marths::numsub
