// The offline reference integrator (CVODE BDF at tight tolerances).
#pragma once

#include <cstddef>
#include <memory>
#include <span>

#include <Eigen/Dense>

#include "services/numsub/integrator_options.hpp"
#include "services/numsub/nonlinear_elements.hpp"
#include "services/numsub/structure_models.hpp"

namespace marths::numsub {

struct CvodeOptions {
  double rtol = 1e-10;
  double atol_u = 1e-13;
  double atol_v = 1e-12;
  double atol_z = 1e-13;
  long max_steps_per_interval = 200000;
  LinearSolverKind linear_solver = LinearSolverKind::dense;
};

// Offline reference: CVODE BDF with Newton and an exact Jacobian. Re-initialised
// at every output step, since r_E jumps and a_g kinks there. Bilinear elements
// are integrated in rate form (their plastic-branch force is a state with
// f' = (1-alpha) k0 d' while elastic or unloading, 0 while yielding), i.e. a
// formulation independent of the return mapping used by StructuralIntegrator.
class CvodeReference {
 public:
  CvodeReference(const Structure& structure, NonlinearElements elements, double dt_out,
                 CvodeOptions options = {});
  ~CvodeReference();
  CvodeReference(const CvodeReference&) = delete;
  CvodeReference& operator=(const CvodeReference&) = delete;
  void step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e);
  double time() const;
  Eigen::Map<const Eigen::VectorXd> displacement() const;
  Eigen::Map<const Eigen::VectorXd> velocity() const;
  // Cartesian x, v, a of interface k at the current state (a from the
  // equations of motion with the given inputs), as StructuralIntegrator's.
  void boundary(std::size_t interface, const Vec3& ag, std::span<const Vec6> r_e, Vec6& x,
                Vec6& v, Vec6& a);
  long internal_steps() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace marths::numsub
