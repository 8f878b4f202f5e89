// The fixed-step integrator of a large numerical substructure: one RAII owner
// over SUNDIALS (ARKODE ERKStep or ARKStep) or the Newmark solver, chosen by
// IntegratorOptions::method. See integrators.hpp for the methods.
#pragma once

#include <cstddef>
#include <memory>
#include <span>

#include <Eigen/Dense>

#include "services/numsub/integrator_options.hpp"
#include "services/numsub/nonlinear_elements.hpp"
#include "services/numsub/structure_models.hpp"

namespace marths::numsub {

class StructuralIntegrator {
 public:
  // Validates the structure and elements. Throws std::invalid_argument for a
  // non-positive dt, an ERK dt outside the stability region of the (power-
  // iteration estimated) fastest mode, KLU or nonlinear elements with a
  // non-lumped M, a dense solver beyond 4000 states, or bad options (naming
  // the field). Throws std::runtime_error if SUNDIALS fails (function, flag).
  StructuralIntegrator(const Structure& structure, NonlinearElements elements, double dt,
                       IntegratorOptions options = {});
  ~StructuralIntegrator();
  StructuralIntegrator(const StructuralIntegrator&) = delete;
  StructuralIntegrator& operator=(const StructuralIntegrator&) = delete;

  // One step t -> t + dt. r_e: one Vec6 per interface (size must match; an
  // empty span is allowed only for a model without interfaces). Allocation-
  // free. On not_converged the state is left at the start of the step and the
  // time does not advance: the caller decides (the node stops the test).
  // Throws std::invalid_argument on non-finite input or a size mismatch.
  StepStatus step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e);

  void set_state(const Eigen::VectorXd& u, const Eigen::VectorXd& v);
  double time() const;
  Eigen::Index dofs() const;
  Eigen::Map<const Eigen::VectorXd> displacement() const;
  Eigen::Map<const Eigen::VectorXd> velocity() const;
  // u'' at the current state with the given inputs into a preallocated vector
  // of size dofs() (no allocation).
  void acceleration(const Vec3& ag, std::span<const Vec6> r_e, Eigen::Ref<Eigen::VectorXd> out);
  // Cartesian x = T u_b and v of interface k (acceleration via acceleration()).
  void boundary(std::size_t interface, Vec6& x, Vec6& v) const;
  void boundary(std::size_t interface, const Vec3& ag, std::span<const Vec6> r_e, Vec6& x,
                Vec6& v, Vec6& a);

  const NonlinearElements& elements() const;
  double bouc_wen_z(std::size_t k) const;
  // Energy dissipated by all hysteretic elements and their recoverable
  // strain energy, at the current (committed) state, J.
  double hysteretic_dissipated() const;
  double hysteretic_stored() const;
  // Total force of the nonlinear elements on each DOF at the current state.
  void nonlinear_forces(Eigen::Ref<Eigen::VectorXd> out) const;

  IntegratorStats stats() const;
  // SUNDIALS' message for the last failure (empty if none); for the non-RT
  // side, after a not_converged step.
  const char* last_error() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace marths::numsub
