// Hysteretic restoring-force elements R_nl(u, u') of paper Eq. (2), each acting
// on the relative displacement d = u_i - u_j of a DOF pair (j < 0: ground).
// The element adds +f to DOF i and -f to DOF j. Evaluation is noexcept and
// allocation-free so it can run inside the integrator's RHS on the RT path.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace marths::numsub {

struct DofPair {
  Eigen::Index i = 0;
  Eigen::Index j = -1;  // < 0: the element connects DOF i to the ground
};

// Bilinear (kinematic hardening) spring: an elastic branch alpha*k0 in
// parallel with an elastic-perfectly-plastic branch (1 - alpha) k0 yielding at
// (1 - alpha) fy, so the initial yield force is fy and the post-yield stiffness
// alpha k0. Return mapping from the committed state is exact for a
// displacement step (the force path is piecewise linear), so the dissipated
// energy (1 - alpha) fy |delta d_p| is exact at the step.
struct BilinearParams {
  double k0 = 0.0;     // N/m, > 0
  double fy = 0.0;     // N, > 0
  double alpha = 0.0;  // post-yield ratio in [0, 1)
};

class BilinearElement {
 public:
  // Throws std::invalid_argument naming the field and value.
  BilinearElement(DofPair dofs, BilinearParams p);

  struct Response {
    double force;    // N
    double tangent;  // N/m, d force / d d at the trial state
  };
  // Trial response at relative displacement d from the committed state; does
  // not change the state (integrator stages and Newton iterations call this).
  Response trial(double d) const noexcept;
  // Accept d as the end of the step: update the plastic displacement and the
  // dissipated energy.
  void commit(double d) noexcept;
  void revert_to_start() noexcept;  // back to the virgin state

  double dissipated_energy() const noexcept { return dissipated_; }  // J, committed
  // Recoverable strain energy at the committed state (both branches), J.
  double stored_energy() const noexcept;
  double plastic_displacement() const noexcept { return dp_; }
  const DofPair& dofs() const noexcept { return dofs_; }
  const BilinearParams& params() const noexcept { return p_; }

 private:
  DofPair dofs_;
  BilinearParams p_;
  double kp_ = 0.0;   // (1 - alpha) k0
  double fyp_ = 0.0;  // (1 - alpha) fy
  double d_ = 0.0, dp_ = 0.0, dissipated_ = 0.0;
};

// Bouc-Wen smooth hysteresis: f = alpha k0 d + (1 - alpha) k0 z with
//   z' = A d' - beta |d'| |z|^(n-1) z - gamma d' |z|^n      (z in metres)
// z is a state of the integrator (integrated with u and u'), and so is the
// dissipated energy E_h' = (1 - alpha) k0 (z d' - z z'), i.e. the work of the
// hysteretic branch minus its recoverable part (1 - alpha) k0 z^2 / 2.
struct BoucWenParams {
  double k0 = 0.0;     // N/m, > 0
  double alpha = 0.0;  // [0, 1)
  double A = 1.0;      // > 0
  double beta = 0.0;   // 1/m^n, with beta + gamma > 0 for a bounded z
  double gamma = 0.0;  // 1/m^n
  double n = 1.0;      // >= 1
};

class BoucWenElement {
 public:
  BoucWenElement(DofPair dofs, BoucWenParams p);
  double force(double d, double z) const noexcept {
    return p_.alpha * p_.k0 * d + (1.0 - p_.alpha) * p_.k0 * z;
  }
  double zdot(double ddot, double z) const noexcept;
  // Partial derivatives of zdot for the Newton Jacobian (one-sided at d' = 0).
  double dzdot_dddot(double ddot, double z) const noexcept;
  double dzdot_dz(double ddot, double z) const noexcept;
  double dissipation_rate(double ddot, double z) const noexcept {
    return (1.0 - p_.alpha) * p_.k0 * z * (ddot - zdot(ddot, z));
  }
  // Largest |z| reachable from z = 0 under monotonic loading: (A/(beta+gamma))^(1/n).
  double z_ultimate() const noexcept;
  double stored_energy(double d, double z) const noexcept {
    return 0.5 * p_.alpha * p_.k0 * d * d + 0.5 * (1.0 - p_.alpha) * p_.k0 * z * z;
  }
  const DofPair& dofs() const noexcept { return dofs_; }
  const BoucWenParams& params() const noexcept { return p_; }

 private:
  DofPair dofs_;
  BoucWenParams p_;
};

struct NonlinearElements {
  std::vector<BilinearElement> bilinear;
  std::vector<BoucWenElement> bouc_wen;
  bool empty() const { return bilinear.empty() && bouc_wen.empty(); }
  // Throws std::invalid_argument if an element's DOF is outside 0..n-1 or i == j.
  void validate(Eigen::Index n) const;
};

}  // namespace marths::numsub
