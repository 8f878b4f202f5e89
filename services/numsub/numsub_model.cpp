#include "services/numsub/numsub_model.hpp"

#include <arkode/arkode_erkstep.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <string>

#include "services/numsub/input_checks.hpp"
#include "services/numsub/sundials_check.hpp"

namespace marths::numsub {

namespace {

std::string shape(const Eigen::MatrixXd& m) {
  return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
}

void require_shape(const char* name, const Eigen::MatrixXd& m, Eigen::Index rows,
                   Eigen::Index cols) {
  if (m.rows() != rows || m.cols() != cols) {
    throw std::invalid_argument(std::string("structure: ") + name + " is " + shape(m) +
                                ", must be " + std::to_string(rows) + "x" +
                                std::to_string(cols));
  }
}

void require_finite(const char* name, const Eigen::MatrixXd& m) {
  for (Eigen::Index j = 0; j < m.cols(); ++j) {
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      if (!std::isfinite(m(i, j))) {
        throw std::invalid_argument(std::string("structure: ") + name + "(" + std::to_string(i) +
                                    "," + std::to_string(j) + ") = " + num(m(i, j)));
      }
    }
  }
}

template <std::size_t N>
void require_finite_input(const char* name, const std::array<double, N>& a) {
  for (std::size_t i = 0; i < N; ++i) {
    if (!std::isfinite(a[i])) {
      // Only the failure path allocates; a NaN here would otherwise poison the
      // state and reach the actuator command.
      throw std::invalid_argument("Integrator::step: " + std::string(name) + "[" +
                                  std::to_string(i) + "] = " + num(a[i]));
    }
  }
}

// Stability polynomial of any 4-stage 4th-order explicit RK. Zonneveld 5(3)4
// has b_5 = 0, so with a fixed step (no embedding) it is classic RK4.
std::complex<double> rk4_amplification(std::complex<double> z) {
  return 1.0 + z * (1.0 + z / 2.0 * (1.0 + z / 3.0 * (1.0 + z / 4.0)));
}

}  // namespace

void LinearModel::validate() const {
  if (M.rows() == 0 || M.cols() == 0) throw std::invalid_argument("structure: M is empty");
  if (M.rows() != M.cols()) {
    throw std::invalid_argument("structure: M is " + shape(M) + ", must be square");
  }
  const Eigen::Index n = M.rows();
  require_shape("C", C, n, n);
  require_shape("K", K, n, n);
  require_shape("iota", iota, n, 3);
  require_shape("B", B, n, 6);
  require_finite("M", M);
  require_finite("C", C);
  require_finite("K", K);
  require_finite("iota", iota);
  require_finite("B", B);

  // LLT reads only one triangle, so an asymmetric M would pass silently.
  const double scale = M.cwiseAbs().maxCoeff();
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = j + 1; i < n; ++i) {
      if (std::abs(M(i, j) - M(j, i)) > 1e-12 * scale) {
        throw std::invalid_argument("structure: M is not symmetric: M(" + std::to_string(i) + "," +
                                    std::to_string(j) + ") = " + num(M(i, j)) + ", M(" +
                                    std::to_string(j) + "," + std::to_string(i) +
                                    ") = " + num(M(j, i)));
      }
    }
  }
  if (Eigen::LLT<Eigen::MatrixXd>(M).info() != Eigen::Success) {
    throw std::invalid_argument("structure: M not positive definite");
  }
}

LinearModel make_sdof(double k_num, double k_phys, double frequency_hz, double damping_ratio,
                      int direction) {
  if (!(std::isfinite(k_num) && k_num > 0.0)) {
    throw std::invalid_argument("make_sdof: k_num = " + num(k_num) + " N/m, must be positive");
  }
  if (!(std::isfinite(k_phys) && k_phys >= 0.0)) {
    throw std::invalid_argument("make_sdof: k_phys = " + num(k_phys) +
                                " N/m, must be non-negative");
  }
  if (!(std::isfinite(frequency_hz) && frequency_hz > 0.0)) {
    throw std::invalid_argument("make_sdof: frequency = " + num(frequency_hz) +
                                " Hz, must be positive");
  }
  if (!(std::isfinite(damping_ratio) && damping_ratio >= 0.0 && damping_ratio < 1.0)) {
    throw std::invalid_argument("make_sdof: damping ratio = " + num(damping_ratio) +
                                ", must be in [0, 1)");
  }
  if (direction < 0 || direction > 2) {
    throw std::invalid_argument("make_sdof: direction = " + std::to_string(direction) +
                                ", must be 0 (x), 1 (y) or 2 (z)");
  }
  // The mass is sized for the whole structure so that, with the physical
  // column's stiffness returned through r_E, the hybrid system has the target
  // frequency and damping ratio.
  const double omega = 2.0 * std::numbers::pi * frequency_hz;
  const double m = (k_num + k_phys) / (omega * omega);
  LinearModel model;
  model.M = Eigen::MatrixXd::Constant(1, 1, m);
  model.C = Eigen::MatrixXd::Constant(1, 1, 2.0 * damping_ratio * omega * m);
  model.K = Eigen::MatrixXd::Constant(1, 1, k_num);
  model.iota = Eigen::MatrixXd::Zero(1, 3);
  model.iota(0, direction) = 1.0;
  model.B = Eigen::MatrixXd::Zero(1, 6);
  model.B(0, direction) = 1.0;
  return model;
}

struct Integrator::Impl {
  Eigen::Index n = 0;
  double dt = 0.0;
  double inv_dt = 0.0;

  // M^-1 folded in once: the RHS is then two gemv and no solve, and the ground
  // term M^-1 (-M iota ag) collapses to -iota ag.
  Eigen::MatrixXd minv_k, minv_c, minv_b, iota;
  // The same rows projected on the boundary, so boundary() needs no n-sized
  // temporary.
  Eigen::MatrixXd bt, bt_minv_k, bt_minv_c, bt_minv_b, bt_iota;

  // Inputs of the step in progress: acceleration forcing at the step start
  // and its change over the step (ag linear, r_E held).
  Eigen::VectorXd forcing0, dforcing;
  double t_step = 0.0;

  long count = 0;
  double t = 0.0;
  Eigen::VectorXd u, v;

  SUNContext ctx = nullptr;
  N_Vector y = nullptr;
  void* mem = nullptr;

  ~Impl() {
    if (mem != nullptr) ERKStepFree(&mem);
    if (y != nullptr) N_VDestroy(y);
    if (ctx != nullptr) SUNContext_Free(&ctx);
  }

  static int rhs(double time, N_Vector yv, N_Vector ydot, void* user) noexcept {
    const Impl& s = *static_cast<const Impl*>(user);
    const double* yd = N_VGetArrayPointer(yv);
    double* dd = N_VGetArrayPointer(ydot);
    const Eigen::Map<const Eigen::VectorXd> uu(yd, s.n), vv(yd + s.n, s.n);
    Eigen::Map<Eigen::VectorXd> du(dd, s.n), dv(dd + s.n, s.n);
    du = vv;
    const double frac = (time - s.t_step) * s.inv_dt;
    dv = s.forcing0 + frac * s.dforcing;
    dv.noalias() -= s.minv_k * uu;
    dv.noalias() -= s.minv_c * vv;
    return 0;
  }

  void sync_from_y() {
    const double* yd = N_VGetArrayPointer(y);
    u = Eigen::Map<const Eigen::VectorXd>(yd, n);
    v = Eigen::Map<const Eigen::VectorXd>(yd + n, n);
  }
};

Integrator::Integrator(const LinearModel& model, double dt) : impl_(std::make_unique<Impl>()) {
  model.validate();
  if (!(std::isfinite(dt) && dt > 0.0)) {
    throw std::invalid_argument("Integrator: dt = " + num(dt) + " s, must be positive");
  }
  Impl& s = *impl_;
  s.n = model.M.rows();
  s.dt = dt;
  s.inv_dt = 1.0 / dt;

  const Eigen::LLT<Eigen::MatrixXd> llt(model.M);
  s.minv_k = llt.solve(model.K);
  s.minv_c = llt.solve(model.C);
  s.minv_b = llt.solve(model.B);
  s.iota = model.iota;
  s.bt = model.B.transpose();
  s.bt_minv_k = s.bt * s.minv_k;
  s.bt_minv_c = s.bt * s.minv_c;
  s.bt_minv_b = s.bt * s.minv_b;
  s.bt_iota = s.bt * s.iota;
  s.forcing0 = Eigen::VectorXd::Zero(s.n);
  s.dforcing = Eigen::VectorXd::Zero(s.n);
  s.u = Eigen::VectorXd::Zero(s.n);
  s.v = Eigen::VectorXd::Zero(s.n);

  // An explicit method past its stability limit grows without bound, and here
  // that growth would be sent to an actuator; refuse the step size up front.
  // (The physical substructure's stiffness, fed back through r_E, shifts the
  // modes further; that loop is the controller's to check.)
  const Eigen::Index n2 = 2 * s.n;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n2, n2);
  a.topRightCorner(s.n, s.n).setIdentity();
  a.bottomLeftCorner(s.n, s.n) = -s.minv_k;
  a.bottomRightCorner(s.n, s.n) = -s.minv_c;
  const Eigen::EigenSolver<Eigen::MatrixXd> eig(a, false);
  if (eig.info() != Eigen::Success) {
    throw std::invalid_argument("Integrator: eigenvalues of the structural model did not converge");
  }
  for (Eigen::Index i = 0; i < n2; ++i) {
    const std::complex<double> lambda = eig.eigenvalues()(i);
    const double amp = std::abs(rk4_amplification(dt * lambda));
    if (amp > 1.0 + 1e-12) {
      throw std::invalid_argument(
          "Integrator: dt = " + num(dt) + " s is outside the RK4 stability region for the mode " +
          "at " + num(std::abs(lambda) / (2.0 * std::numbers::pi)) +
          " Hz (|R(dt*lambda)| = " + num(amp) + "); reduce dt");
    }
  }

  // Context, vector, integrator, options, user data: the SUNDIALS example
  // order; the destructor of Impl frees in reverse.
  check(SUNContext_Create(nullptr, &s.ctx), "SUNContext_Create");
  s.y = N_VNew_Serial(static_cast<sunindextype>(n2), s.ctx);
  if (s.y == nullptr) throw std::runtime_error("N_VNew_Serial failed: returned NULL");
  N_VConst(0.0, s.y);
  s.mem = ERKStepCreate(&Impl::rhs, 0.0, s.y, s.ctx);
  if (s.mem == nullptr) throw std::runtime_error("ERKStepCreate failed: returned NULL");
  check(ERKStepSetTableNum(s.mem, ARKODE_ZONNEVELD_5_3_4), "ERKStepSetTableNum");
  check(ERKStepSetFixedStep(s.mem, dt), "ERKStepSetFixedStep");
  check(ERKStepSetUserData(s.mem, &s), "ERKStepSetUserData");
}

Integrator::~Integrator() = default;

void Integrator::set_state(const Eigen::VectorXd& u, const Eigen::VectorXd& v) {
  Impl& s = *impl_;
  if (u.size() != s.n || v.size() != s.n) {
    throw std::invalid_argument("Integrator::set_state: u has " + std::to_string(u.size()) +
                                " and v " + std::to_string(v.size()) + " entries, model has " +
                                std::to_string(s.n));
  }
  if (!u.allFinite() || !v.allFinite()) {
    throw std::invalid_argument("Integrator::set_state: non-finite initial state");
  }
  double* yd = N_VGetArrayPointer(s.y);
  Eigen::Map<Eigen::VectorXd>(yd, s.n) = u;
  Eigen::Map<Eigen::VectorXd>(yd + s.n, s.n) = v;
  s.sync_from_y();
}

void Integrator::step(const std::array<double, 3>& ag0, const std::array<double, 3>& ag1,
                      const Vec6& r_e) {
  require_finite_input("ag0", ag0);
  require_finite_input("ag1", ag1);
  require_finite_input("r_e", r_e);
  Impl& s = *impl_;
  const Eigen::Map<const Eigen::Vector3d> a0(ag0.data()), a1(ag1.data());
  const Eigen::Map<const Eigen::Matrix<double, 6, 1>> re(r_e.data());
  s.forcing0.noalias() = -s.iota * a0;
  s.forcing0.noalias() -= s.minv_b * re;
  s.dforcing.noalias() = s.iota * (a0 - a1);
  s.t_step = s.t;

  // ERKStep keeps f(t_n+1, y_n+1) from the end of a step and reuses it as the
  // first stage of the next one; that value was computed with the previous
  // step's r_E. The reset makes the first stage see this step's inputs (it
  // keeps the step counters and allocates nothing). ONE_STEP mode then takes
  // exactly one fixed step and returns y_n+1 itself, not an interpolant, and
  // needs no tstop round-off logic.
  check(ERKStepReset(s.mem, s.t, s.y), "ERKStepReset");
  double tret = 0.0;
  check(ERKStepEvolve(s.mem, s.t + s.dt, s.y, &tret, ARK_ONE_STEP), "ERKStepEvolve");
  ++s.count;
  // k*dt rather than a running sum, so the clock does not drift over long runs.
  s.t = static_cast<double>(s.count) * s.dt;
  s.sync_from_y();
}

double Integrator::time() const { return impl_->t; }

const Eigen::VectorXd& Integrator::displacement() const { return impl_->u; }

const Eigen::VectorXd& Integrator::velocity() const { return impl_->v; }

Eigen::VectorXd Integrator::acceleration(const std::array<double, 3>& ag, const Vec6& r_e) const {
  const Impl& s = *impl_;
  const Eigen::Map<const Eigen::Vector3d> a(ag.data());
  const Eigen::Map<const Eigen::Matrix<double, 6, 1>> re(r_e.data());
  Eigen::VectorXd acc = -s.iota * a;
  acc.noalias() -= s.minv_b * re;
  acc.noalias() -= s.minv_k * s.u;
  acc.noalias() -= s.minv_c * s.v;
  return acc;
}

void Integrator::boundary(const std::array<double, 3>& ag, const Vec6& r_e, Vec6& x, Vec6& v,
                          Vec6& a) const {
  const Impl& s = *impl_;
  using Vec6d = Eigen::Matrix<double, 6, 1>;
  const Eigen::Map<const Eigen::Vector3d> agv(ag.data());
  const Eigen::Map<const Vec6d> re(r_e.data());
  Eigen::Map<Vec6d> xb(x.data()), vb(v.data()), ab(a.data());
  xb.noalias() = s.bt * s.u;
  vb.noalias() = s.bt * s.v;
  ab.noalias() = -s.bt_iota * agv;
  ab.noalias() -= s.bt_minv_b * re;
  ab.noalias() -= s.bt_minv_k * s.u;
  ab.noalias() -= s.bt_minv_c * s.v;
}

long Integrator::steps_taken() const {
  long nst = 0;
  check(ERKStepGetNumSteps(impl_->mem, &nst), "ERKStepGetNumSteps");
  return nst;
}

}  // namespace marths::numsub
