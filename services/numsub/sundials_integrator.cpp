#include "services/numsub/sundials_integrator.hpp"

#include <arkode/arkode_arkstep.h>
#include <arkode/arkode_erkstep.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <cstdio>
#include <stdexcept>
#include <string>

#include "services/numsub/cached_solver.hpp"
#include "services/numsub/first_order_system.hpp"
#include "services/numsub/input_checks.hpp"
#include "services/numsub/newmark.hpp"
#include "services/numsub/schur_solver.hpp"
#include "services/numsub/sundials_check.hpp"

namespace marths::numsub {

namespace {

// ARKODE prints failures to stderr by default; the RT path must not log, and a
// failed step is reported through StepStatus. Keep the last message in a fixed
// buffer for the non-RT side to read.
struct ErrorSink {
  char last[256] = {0};
  int code = 0;
  static void handler(int error_code, const char*, const char* function, char* msg,
                      void* data) {
    auto& e = *static_cast<ErrorSink*>(data);
    e.code = error_code;
    std::snprintf(e.last, sizeof e.last, "%s: %s", function, msg);
  }
};

}  // namespace

struct StructuralIntegrator::Impl {
  FirstOrderSystem core;
  IntegratorOptions opt;
  double dt;
  bool erk, nm;
  long count = 0, not_converged = 0;
  double t = 0.0;

  SUNContext ctx = nullptr;
  N_Vector y = nullptr, ysave = nullptr, ytmp = nullptr, atol = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS_inner = nullptr, LS = nullptr;
  CachedSolver cache;
  SchurSolver schur;
  NewmarkSolver newmark;
  ErrorSink errors;
  void* mem = nullptr;

  Impl(const Structure& s, NonlinearElements el, double dt_, IntegratorOptions o)
      : core(s, std::move(el), dt_, false), opt(o), dt(dt_), erk(o.method == Method::erk4),
        nm(o.method == Method::newmark) {}

  ~Impl() {
    if (mem != nullptr) {
      if (erk) {
        ERKStepFree(&mem);
      } else {
        ARKStepFree(&mem);
      }
    }
    if (LS != nullptr) SUNLinSolFree(LS);
    if (LS_inner != nullptr) SUNLinSolFree(LS_inner);
    if (A != nullptr) SUNMatDestroy(A);
    if (atol != nullptr) N_VDestroy(atol);
    if (ytmp != nullptr) N_VDestroy(ytmp);
    if (ysave != nullptr) N_VDestroy(ysave);
    if (y != nullptr) N_VDestroy(y);
    if (ctx != nullptr) SUNContext_Free(&ctx);
  }
};

StructuralIntegrator::StructuralIntegrator(const Structure& structure, NonlinearElements elements,
                                           double dt, IntegratorOptions o)
    : impl_(std::make_unique<Impl>(structure, std::move(elements), dt, o)) {
  Impl& s = *impl_;
  FirstOrderSystem& c = s.core;
  c.initial_tangent = o.bilinear_tangent == IntegratorOptions::BilinearTangent::initial;
  if (o.newton_iterations < 1) {
    throw std::invalid_argument("IntegratorOptions: newton_iterations = " +
                                std::to_string(o.newton_iterations) + ", must be >= 1");
  }
  if (!(o.newton_conv_coef > 0.0)) {
    throw std::invalid_argument("IntegratorOptions: newton_conv_coef = " +
                                num(o.newton_conv_coef) + ", must be positive");
  }
  if (o.jacobian_every < 1) {
    throw std::invalid_argument("IntegratorOptions: jacobian_every = " +
                                std::to_string(o.jacobian_every) + ", must be >= 1");
  }
  for (double tol : {o.rtol, o.atol_u, o.atol_v, o.atol_z, o.atol_e}) {
    if (!(tol > 0.0)) {
      throw std::invalid_argument("IntegratorOptions: tolerance = " + num(tol) +
                                  ", must be positive");
    }
  }
  if (s.nm) {
    // Unconditionally stable, its own solver: nothing to check here (init()
    // checks symmetry and definiteness).
  } else if (!s.erk) {
    if (o.linear_solver == LinearSolverKind::schur && !c.el.empty()) {
      throw std::invalid_argument(
          "IntegratorOptions: linear_solver = schur is for linear structures; this model has "
          "nonlinear elements (use klu)");
    }
    if (o.linear_solver == LinearSolverKind::klu && !c.lumped) {
      throw std::invalid_argument(
          "IntegratorOptions: linear_solver = klu needs a lumped M (M^-1 K would be dense)");
    }
    if (o.linear_solver == LinearSolverKind::dense && c.N > 4000) {
      throw std::invalid_argument("IntegratorOptions: linear_solver = dense with " +
                                  std::to_string(c.N) + " states, limit 4000; use klu");
    }
  } else {
    // An explicit method past its stability limit grows without bound and the
    // growth would be sent to an actuator: refuse the step size up front. RK4
    // reaches 2.78 on the real and 2.83 on the imaginary axis; 2% margin on the
    // power-iteration estimate.
    const double wmax = c.omega_max_estimate() * 1.02;
    if (dt * wmax > 2.78) {
      throw std::invalid_argument("StructuralIntegrator: dt = " + num(dt) +
                                  " s is outside the RK4 stability region (fastest mode ~" +
                                  num(wmax / (2.0 * 3.141592653589793)) +
                                  " Hz, dt must be < " + num(2.78 / wmax) +
                                  " s); use an implicit method");
    }
  }

  check(SUNContext_Create(nullptr, &s.ctx), "SUNContext_Create", SundialsPackage::other);
  const auto N = static_cast<sunindextype>(c.N);
  s.y = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  s.ysave = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  s.ytmp = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  N_VConst(0.0, s.y);
  N_VConst(0.0, s.ysave);
  N_VConst(0.0, s.ytmp);
  if (s.erk) {
    s.mem = not_null(ERKStepCreate(&FirstOrderSystem::rhs_cb, 0.0, s.y, s.ctx), "ERKStepCreate");
    check(ERKStepSetTableNum(s.mem, ARKODE_ZONNEVELD_5_3_4), "ERKStepSetTableNum");
    check(ERKStepSetFixedStep(s.mem, dt), "ERKStepSetFixedStep");
    check(ERKStepSetUserData(s.mem, &c), "ERKStepSetUserData");
    check(ERKStepSetErrHandlerFn(s.mem, &ErrorSink::handler, &s.errors), "ERKStepSetErrHandlerFn");
    return;
  }
  if (s.nm) {
    s.newmark.init(structure, c.el, dt, o);
    return;
  }
  s.atol = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  c.set_atol(s.atol, o.atol_u, o.atol_v, o.atol_z, o.atol_e);
  if (o.linear_solver == LinearSolverKind::schur) {
    s.schur.init(structure);
    s.LS = s.schur.make(s.ctx);
  } else if (o.linear_solver == LinearSolverKind::klu) {
    s.A = not_null(SUNSparseMatrix(N, N, static_cast<sunindextype>(c.jval.size()), CSC_MAT, s.ctx),
                   "SUNSparseMatrix");
    s.LS_inner = not_null(SUNLinSol_KLU(s.y, s.A, s.ctx), "SUNLinSol_KLU");
    s.LS = s.cache.make(s.ctx, static_cast<std::size_t>(c.jval.size()));
  } else {
    s.A = not_null(SUNDenseMatrix(N, N, s.ctx), "SUNDenseMatrix");
    s.LS_inner = not_null(SUNLinSol_Dense(s.y, s.A, s.ctx), "SUNLinSol_Dense");
    s.cache.dense = true;
    s.LS = s.cache.make(s.ctx, static_cast<std::size_t>(N) * static_cast<std::size_t>(N));
  }
  s.cache.inner = s.LS_inner;
  s.mem = not_null(ARKStepCreate(nullptr, &FirstOrderSystem::rhs_cb, 0.0, s.y, s.ctx), "ARKStepCreate");
  s.schur.mem = s.mem;
  check(ARKStepSetUserData(s.mem, &c), "ARKStepSetUserData");
  check(ARKStepSetErrHandlerFn(s.mem, &ErrorSink::handler, &s.errors), "ARKStepSetErrHandlerFn");
  const ARKODE_DIRKTableID table =
      o.method == Method::sdirk2 ? ARKODE_SDIRK_2_1_2 : ARKODE_KVAERNO_4_2_3;
  check(ARKStepSetTableNum(s.mem, table, ARKODE_ERK_NONE), "ARKStepSetTableNum");
  check(ARKStepSetFixedStep(s.mem, dt), "ARKStepSetFixedStep");
  check(ARKStepSVtolerances(s.mem, o.rtol, s.atol), "ARKStepSVtolerances");
  check(ARKStepSetLinearSolver(s.mem, s.LS, s.A), "ARKStepSetLinearSolver");
  if (s.A != nullptr) check(ARKStepSetJacFn(s.mem, &FirstOrderSystem::jac_cb), "ARKStepSetJacFn");
  if (c.el.empty()) {
    // Linear structure: one Newton iteration is exact and the Jacobian (so the
    // factorisation) is constant, which keeps the cost per step flat.
    check(ARKStepSetLinear(s.mem, 0), "ARKStepSetLinear");
  } else {
    check(ARKStepSetMaxNonlinIters(s.mem, o.newton_iterations), "ARKStepSetMaxNonlinIters");
    check(ARKStepSetNonlinConvCoef(s.mem, o.newton_conv_coef), "ARKStepSetNonlinConvCoef");
    check(ARKStepSetLSetupFrequency(s.mem, o.jacobian_every), "ARKStepSetLSetupFrequency");
  }
}

StructuralIntegrator::~StructuralIntegrator() = default;

StepStatus StructuralIntegrator::step(const Vec3& ag0, const Vec3& ag1,
                                      std::span<const Vec6> r_e) {
  Impl& s = *impl_;
  FirstOrderSystem& c = s.core;
  require_finite_inputs("StructuralIntegrator::step", ag0, ag1, r_e, c.interfaces.size());
  c.set_inputs(ag0, ag1, r_e, s.t);
  double tret = 0.0;
  if (s.nm) {
    if (!s.newmark.step(c, c.el, ag0, ag1, r_e, N_VGetArrayPointer(s.y))) {
      std::snprintf(s.errors.last, sizeof s.errors.last,
                    "newmark: the elements' Newton did not converge within %d iterations",
                    s.opt.newton_iterations);
      ++s.not_converged;
      return StepStatus::not_converged;
    }
  } else if (s.erk) {
    // ERKStep would reuse f(t_n+1, y_n+1), computed with the previous r_E, as
    // this step's first stage; the reset makes it see this step's inputs.
    check(ERKStepReset(s.mem, s.t, s.y), "ERKStepReset");
    check(ERKStepEvolve(s.mem, s.t + s.dt, s.y, &tret, ARK_ONE_STEP), "ERKStepEvolve");
  } else {
    N_VScale(1.0, s.y, s.ysave);
    // Same reason for ARKStep (explicit first stage of the ESDIRK).
    check(ARKStepReset(s.mem, s.t, s.y), "ARKStepReset");
    const int flag = ARKStepEvolve(s.mem, s.t + s.dt, s.y, &tret, ARK_ONE_STEP);
    if (flag == ARK_CONV_FAILURE || flag == ARK_TOO_MUCH_WORK || flag == ARK_LSOLVE_FAIL ||
        flag == ARK_LSETUP_FAIL) {
      // With a fixed step ARKODE cannot shrink h, so the failed Newton solve is
      // reported; the state is the one at the start of the step.
      N_VScale(1.0, s.ysave, s.y);
      ++s.not_converged;
      return StepStatus::not_converged;
    }
    check(flag, "ARKStepEvolve");
  }
  const double* y = N_VGetArrayPointer(s.y);
  for (auto& e : c.el.bilinear) e.commit(FirstOrderSystem::rel(y, e.dofs()));
  ++s.count;
  s.t = static_cast<double>(s.count) * s.dt;  // no drift from a running sum
  return StepStatus::ok;
}

void StructuralIntegrator::set_state(const Eigen::VectorXd& u, const Eigen::VectorXd& v) {
  Impl& s = *impl_;
  const Eigen::Index n = s.core.n;
  if (u.size() != n || v.size() != n) {
    throw std::invalid_argument("StructuralIntegrator::set_state: u has " +
                                std::to_string(u.size()) + " and v " + std::to_string(v.size()) +
                                " entries, model has " + std::to_string(n));
  }
  if (!u.allFinite() || !v.allFinite()) {
    throw std::invalid_argument("StructuralIntegrator::set_state: non-finite initial state");
  }
  double* y = N_VGetArrayPointer(s.y);
  Eigen::Map<Eigen::VectorXd>(y, n) = u;
  Eigen::Map<Eigen::VectorXd>(y + n, n) = v;
}

double StructuralIntegrator::time() const { return impl_->t; }
Eigen::Index StructuralIntegrator::dofs() const { return impl_->core.n; }

Eigen::Map<const Eigen::VectorXd> StructuralIntegrator::displacement() const {
  return {N_VGetArrayPointer(impl_->y), impl_->core.n};
}
Eigen::Map<const Eigen::VectorXd> StructuralIntegrator::velocity() const {
  return {N_VGetArrayPointer(impl_->y) + impl_->core.n, impl_->core.n};
}

void StructuralIntegrator::acceleration(const Vec3& ag, std::span<const Vec6> r_e,
                                        Eigen::Ref<Eigen::VectorXd> out) {
  Impl& s = *impl_;
  FirstOrderSystem& c = s.core;
  require_finite_inputs("StructuralIntegrator::acceleration", ag, ag, r_e, c.interfaces.size());
  if (out.size() != c.n) {
    throw std::invalid_argument("StructuralIntegrator::acceleration: out has " +
                                std::to_string(out.size()) + " entries, need " +
                                std::to_string(c.n));
  }
  c.set_inputs(ag, ag, r_e, s.t);
  c.rhs(s.t, N_VGetArrayPointer(s.y), N_VGetArrayPointer(s.ytmp));
  out = Eigen::Map<const Eigen::VectorXd>(N_VGetArrayPointer(s.ytmp) + c.n, c.n);
}

void StructuralIntegrator::boundary(std::size_t interface, Vec6& x, Vec6& v) const {
  const Impl& s = *impl_;
  if (interface >= s.core.interfaces.size()) {
    throw std::invalid_argument("StructuralIntegrator::boundary: interface = " +
                                std::to_string(interface) + ", model has " +
                                std::to_string(s.core.interfaces.size()));
  }
  const Interface& itf = s.core.interfaces[interface];
  const double* y = N_VGetArrayPointer(s.y);
  for (std::size_t c = 0; c < 6; ++c) {
    double xs = 0.0, vs = 0.0;
    for (std::size_t b = 0; b < itf.dofs.size(); ++b) {
      const double tcb = itf.T(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(b));
      xs += tcb * y[itf.dofs[b]];
      vs += tcb * y[s.core.n + itf.dofs[b]];
    }
    x[c] = xs;
    v[c] = vs;
  }
}

void StructuralIntegrator::boundary(std::size_t interface, const Vec3& ag,
                                    std::span<const Vec6> r_e, Vec6& x, Vec6& v, Vec6& a) {
  boundary(interface, x, v);
  Impl& s = *impl_;
  FirstOrderSystem& c = s.core;
  require_finite_inputs("StructuralIntegrator::boundary", ag, ag, r_e, c.interfaces.size());
  c.set_inputs(ag, ag, r_e, s.t);
  c.rhs(s.t, N_VGetArrayPointer(s.y), N_VGetArrayPointer(s.ytmp));
  const double* acc = N_VGetArrayPointer(s.ytmp) + c.n;
  const Interface& itf = c.interfaces[interface];
  for (std::size_t k = 0; k < 6; ++k) {
    double as = 0.0;
    for (std::size_t b = 0; b < itf.dofs.size(); ++b)
      as += itf.T(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(b)) * acc[itf.dofs[b]];
    a[k] = as;
  }
}

const NonlinearElements& StructuralIntegrator::elements() const { return impl_->core.el; }

double StructuralIntegrator::bouc_wen_z(std::size_t k) const {
  if (k >= impl_->core.el.bouc_wen.size()) {
    throw std::invalid_argument("bouc_wen_z: k = " + std::to_string(k));
  }
  return N_VGetArrayPointer(impl_->y)[impl_->core.zi(k)];
}

double StructuralIntegrator::hysteretic_dissipated() const {
  const FirstOrderSystem& c = impl_->core;
  double e = 0.0;
  for (const auto& b : c.el.bilinear) e += b.dissipated_energy();
  const double* y = N_VGetArrayPointer(impl_->y);
  for (std::size_t k = 0; k < c.el.bouc_wen.size(); ++k) e += y[c.ei(k)];
  return e;
}

double StructuralIntegrator::hysteretic_stored() const {
  const FirstOrderSystem& c = impl_->core;
  double e = 0.0;
  for (const auto& b : c.el.bilinear) e += b.stored_energy();
  const double* y = N_VGetArrayPointer(impl_->y);
  for (std::size_t k = 0; k < c.el.bouc_wen.size(); ++k) {
    const auto& w = c.el.bouc_wen[k];
    e += w.stored_energy(FirstOrderSystem::rel(y, w.dofs()), y[c.zi(k)]);
  }
  return e;
}

void StructuralIntegrator::nonlinear_forces(Eigen::Ref<Eigen::VectorXd> out) const {
  const FirstOrderSystem& c = impl_->core;
  out.setZero();
  const double* y = N_VGetArrayPointer(impl_->y);
  auto add = [&](const DofPair& d, double f) {
    out(d.i) += f;
    if (d.j >= 0) out(d.j) -= f;
  };
  for (const auto& b : c.el.bilinear) add(b.dofs(), b.trial(FirstOrderSystem::rel(y, b.dofs())).force);
  for (std::size_t k = 0; k < c.el.bouc_wen.size(); ++k) {
    const auto& w = c.el.bouc_wen[k];
    add(w.dofs(), w.force(FirstOrderSystem::rel(y, w.dofs()), y[c.zi(k)]));
  }
}

IntegratorStats StructuralIntegrator::stats() const {
  const Impl& s = *impl_;
  IntegratorStats st;
  st.not_converged = s.not_converged;
  if (s.nm) {
    st.steps = s.count;
    st.newton_iters = s.newmark.newton;
    st.linear_solves = s.newmark.solves;
    st.factorisations = 1;
    return st;
  }
  if (s.erk) {
    check(ERKStepGetNumSteps(s.mem, &st.steps), "ERKStepGetNumSteps");
    check(ERKStepGetNumRhsEvals(s.mem, &st.rhs_evals), "ERKStepGetNumRhsEvals");
    return st;
  }
  long fe = 0;
  check(ARKStepGetNumSteps(s.mem, &st.steps), "ARKStepGetNumSteps");
  check(ARKStepGetNumRhsEvals(s.mem, &fe, &st.rhs_evals), "ARKStepGetNumRhsEvals");
  check(ARKStepGetNumNonlinSolvIters(s.mem, &st.newton_iters), "ARKStepGetNumNonlinSolvIters");
  check(ARKStepGetNumNonlinSolvConvFails(s.mem, &st.newton_conv_fails),
        "ARKStepGetNumNonlinSolvConvFails");
  check(ARKStepGetNumJacEvals(s.mem, &st.jac_evals), "ARKStepGetNumJacEvals");
  check(ARKStepGetNumLinSolvSetups(s.mem, &st.lin_setups), "ARKStepGetNumLinSolvSetups");
  st.linear_solves = st.newton_iters;  // direct solvers: one solve per Newton iteration
  st.factorisations = s.cache.factorisations + s.schur.factorisations;
  return st;
}

const char* StructuralIntegrator::last_error() const { return impl_->errors.last; }

}  // namespace marths::numsub
