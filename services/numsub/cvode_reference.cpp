#include "services/numsub/cvode_reference.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "services/numsub/first_order_system.hpp"
#include "services/numsub/input_checks.hpp"
#include "services/numsub/sundials_check.hpp"

namespace marths::numsub {

struct CvodeReference::Impl {
  FirstOrderSystem core;
  CvodeOptions opt;
  double dt;
  long count = 0, internal = 0;
  double t = 0.0;
  SUNContext ctx = nullptr;
  N_Vector y = nullptr, atol = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS = nullptr;
  void* mem = nullptr;
  std::vector<double> ydot;  // boundary(): the RHS at the current state

  Impl(const Structure& s, NonlinearElements el, double dt_, CvodeOptions o)
      : core(s, std::move(el), dt_, true), opt(o), dt(dt_),
        ydot(static_cast<std::size_t>(core.N), 0.0) {}
  ~Impl() {
    if (mem != nullptr) CVodeFree(&mem);
    if (LS != nullptr) SUNLinSolFree(LS);
    if (A != nullptr) SUNMatDestroy(A);
    if (atol != nullptr) N_VDestroy(atol);
    if (y != nullptr) N_VDestroy(y);
    if (ctx != nullptr) SUNContext_Free(&ctx);
  }
};

CvodeReference::CvodeReference(const Structure& structure, NonlinearElements elements,
                               double dt_out, CvodeOptions o)
    : impl_(std::make_unique<Impl>(structure, std::move(elements), dt_out, o)) {
  Impl& s = *impl_;
  FirstOrderSystem& c = s.core;
  if (!(o.rtol > 0.0 && o.atol_u > 0.0 && o.atol_v > 0.0 && o.atol_z > 0.0)) {
    throw std::invalid_argument("CvodeOptions: tolerances must be positive (rtol = " +
                                num(o.rtol) + ")");
  }
  if (o.linear_solver == LinearSolverKind::klu && !c.lumped) {
    throw std::invalid_argument("CvodeOptions: linear_solver = klu needs a lumped M");
  }
  if (o.linear_solver == LinearSolverKind::schur) {
    throw std::invalid_argument("CvodeOptions: linear_solver = schur is ARKODE-only; use dense or klu");
  }
  check(SUNContext_Create(nullptr, &s.ctx), "SUNContext_Create", SundialsPackage::other);
  const auto N = static_cast<sunindextype>(c.N);
  s.y = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  N_VConst(0.0, s.y);
  s.atol = not_null(N_VNew_Serial(N, s.ctx), "N_VNew_Serial");
  c.set_atol(s.atol, o.atol_u, o.atol_v, o.atol_z, o.atol_u * 1e3);
  if (o.linear_solver == LinearSolverKind::klu) {
    s.A = not_null(SUNSparseMatrix(N, N, static_cast<sunindextype>(c.jval.size()), CSC_MAT, s.ctx),
                   "SUNSparseMatrix");
    s.LS = not_null(SUNLinSol_KLU(s.y, s.A, s.ctx), "SUNLinSol_KLU");
  } else {
    s.A = not_null(SUNDenseMatrix(N, N, s.ctx), "SUNDenseMatrix");
    s.LS = not_null(SUNLinSol_Dense(s.y, s.A, s.ctx), "SUNLinSol_Dense");
  }
  s.mem = not_null(CVodeCreate(CV_BDF, s.ctx), "CVodeCreate");
  check(CVodeInit(s.mem, &FirstOrderSystem::rhs_cb, 0.0, s.y), "CVodeInit", SundialsPackage::cvode);
  check(CVodeSetUserData(s.mem, &c), "CVodeSetUserData", SundialsPackage::cvode);
  check(CVodeSVtolerances(s.mem, o.rtol, s.atol), "CVodeSVtolerances", SundialsPackage::cvode);
  check(CVodeSetLinearSolver(s.mem, s.LS, s.A), "CVodeSetLinearSolver", SundialsPackage::cvode);
  check(CVodeSetJacFn(s.mem, &FirstOrderSystem::jac_cb), "CVodeSetJacFn", SundialsPackage::cvode);
  check(CVodeSetMaxNumSteps(s.mem, o.max_steps_per_interval), "CVodeSetMaxNumSteps", SundialsPackage::cvode);
}

CvodeReference::~CvodeReference() = default;

void CvodeReference::step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) {
  Impl& s = *impl_;
  require_finite_inputs("CvodeReference::step", ag0, ag1, r_e, s.core.interfaces.size());
  s.core.set_inputs(ag0, ag1, r_e, s.t);
  const double t1 = static_cast<double>(s.count + 1) * s.dt;
  // Restart at every output time: the inputs are only piecewise smooth, and a
  // multistep history across the kink would cost accuracy.
  check(CVodeReInit(s.mem, s.t, s.y), "CVodeReInit", SundialsPackage::cvode);
  check(CVodeSetStopTime(s.mem, t1), "CVodeSetStopTime", SundialsPackage::cvode);
  double tret = 0.0;
  check(CVode(s.mem, t1, s.y, &tret, CV_NORMAL), "CVode", SundialsPackage::cvode);
  long nst = 0;
  check(CVodeGetNumSteps(s.mem, &nst), "CVodeGetNumSteps", SundialsPackage::cvode);
  s.internal += nst;
  ++s.count;
  s.t = t1;
}

double CvodeReference::time() const { return impl_->t; }
Eigen::Map<const Eigen::VectorXd> CvodeReference::displacement() const {
  return {N_VGetArrayPointer(impl_->y), impl_->core.n};
}
Eigen::Map<const Eigen::VectorXd> CvodeReference::velocity() const {
  return {N_VGetArrayPointer(impl_->y) + impl_->core.n, impl_->core.n};
}
long CvodeReference::internal_steps() const { return impl_->internal; }

void CvodeReference::boundary(std::size_t interface, const Vec3& ag, std::span<const Vec6> r_e,
                              Vec6& x, Vec6& v, Vec6& a) {
  Impl& s = *impl_;
  FirstOrderSystem& c = s.core;
  if (interface >= c.interfaces.size()) {
    throw std::invalid_argument("CvodeReference::boundary: interface = " +
                                std::to_string(interface) + ", model has " +
                                std::to_string(c.interfaces.size()));
  }
  require_finite_inputs("CvodeReference::boundary", ag, ag, r_e, c.interfaces.size());
  c.set_inputs(ag, ag, r_e, s.t);
  const double* y = N_VGetArrayPointer(s.y);
  c.rhs(s.t, y, s.ydot.data());
  const Interface& itf = c.interfaces[interface];
  for (std::size_t k = 0; k < 6; ++k) {
    double xs = 0.0, vs = 0.0, as = 0.0;
    for (std::size_t b = 0; b < itf.dofs.size(); ++b) {
      const double tkb = itf.T(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(b));
      xs += tkb * y[itf.dofs[b]];
      vs += tkb * y[c.n + itf.dofs[b]];
      as += tkb * s.ydot[static_cast<std::size_t>(c.n + itf.dofs[b])];
    }
    x[k] = xs;
    v[k] = vs;
    a[k] = as;
  }
}

}  // namespace marths::numsub
