// Fixed-step integrators for large numerical substructures (paper Eq. 2 with
// hysteretic elements), RAII owners over SUNDIALS 6.4:
//   - ERK:  ARKODE ERKStep, 4th order explicit (cheap per step, conditionally stable)
//   - DIRK: ARKODE ARKStep, SDIRK 2 or ESDIRK 3, Newton with a fixed maximum of
//           iterations and a dense or KLU (sparse) linear solver
//   - Newmark: average acceleration (trapezoidal rule), not ARKODE: one sparse
//           LDL^T of M 4/dt^2 + C 2/dt + K factored once, one triangular solve
//           per step; nonlinear elements by exact Newton condensed onto the
//           elements' deformations (m unknowns, see newmark.hpp)
//   - CvodeReference: CVODE BDF at tight rtol/atol, offline reference responses.
// First-order form y = [u; u'; z (Bouc-Wen); E_h (Bouc-Wen dissipation)]:
//   u'' = M^-1 (-M iota a_g(t) - B r_E - C u' - K u - R_nl(u, u', z)).
// Inputs per step: a_g linear over the step, r_E held (ZOH), one Vec6 per
// interface of the Structure.
//
// The public entry of the integrators; each lives in its own file:
//   sundials_integrator.hpp  StructuralIntegrator (ERK, DIRK, Newmark)
//   cvode_reference.hpp      CvodeReference
//   integrator_options.hpp   Method, LinearSolverKind, options, statistics
#pragma once

#include "services/numsub/cvode_reference.hpp"
#include "services/numsub/integrator_options.hpp"
#include "services/numsub/sundials_integrator.hpp"
