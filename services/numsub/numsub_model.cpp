#include "services/numsub/numsub_model.hpp"

#include <arkode/arkode_erkstep.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <exception>
#include <numbers>
#include <string>

#include <fmt/format.h>

#include "common/config.hpp"
#include "services/numsub/input_checks.hpp"
#include "services/numsub/structure_config.hpp"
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

// ---------------------------------------------------------------------------

// The model families behind one face, each with its interfaces. Any of
// these may throw from step() or boundary(); SubstructureModel::step catches.
class SubstructureModel::Backend {
 public:
  virtual ~Backend() = default;
  // Cartesian x, v, a of interface i at the current state.
  virtual void boundary(std::size_t i, const Vec3& ag, std::span<const Vec6> r_e,
                        BoundaryState& out) = 0;
  // false: the step did not converge (the state is left at its start), and
  // failure() says why.
  virtual bool step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) = 0;
  virtual const char* failure() const { return ""; }
};

namespace {

class SdofBackend final : public SubstructureModel::Backend {
 public:
  SdofBackend(const LinearModel& m, double dt) : integ_(m, dt) {}
  void boundary(std::size_t, const Vec3& ag, std::span<const Vec6> r_e,
                BoundaryState& out) override {
    integ_.boundary(ag, r_e[0], out.x, out.v, out.a);
  }
  bool step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) override {
    integ_.step(ag0, ag1, r_e[0]);
    return true;
  }

 private:
  Integrator integ_;
};

class GeneralBackend final : public SubstructureModel::Backend {
 public:
  GeneralBackend(const ModelFromDefinition& m, double dt)
      : integ_(m.structure, m.elements, dt, m.options) {}
  void boundary(std::size_t i, const Vec3& ag, std::span<const Vec6> r_e,
                BoundaryState& out) override {
    integ_.boundary(i, ag, r_e, out.x, out.v, out.a);
  }
  bool step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) override {
    return integ_.step(ag0, ag1, r_e) == StepStatus::ok;
  }
  const char* failure() const override { return integ_.last_error(); }

 private:
  StructuralIntegrator integ_;
};

// The offline reference (integrator.method cvode, lockstep only): a CVODE
// failure is that step's failure to converge, with CVODE's flag named.
class CvodeBackend final : public SubstructureModel::Backend {
 public:
  CvodeBackend(const ModelFromDefinition& m, double dt)
      : integ_(m.structure, m.elements, dt, m.cvode_options) {}
  void boundary(std::size_t i, const Vec3& ag, std::span<const Vec6> r_e,
                BoundaryState& out) override {
    integ_.boundary(i, ag, r_e, out.x, out.v, out.a);
  }
  bool step(const Vec3& ag0, const Vec3& ag1, std::span<const Vec6> r_e) override {
    try {
      integ_.step(ag0, ag1, r_e);
    } catch (const std::exception& e) {  // offline, so the message may allocate
      failure_ = e.what();
      return false;
    }
    return true;
  }
  const char* failure() const override { return failure_.c_str(); }

 private:
  CvodeReference integ_;
  std::string failure_;
};

}  // namespace

SubstructureModel::SubstructureModel(const TestDefinition& t, std::vector<GroundMotion> records)
    : records_(std::move(records)) {
  if (records_.size() != t.ground_motions.size()) {
    throw std::invalid_argument("SubstructureModel: " + std::to_string(records_.size()) +
                                " ground-motion records for " +
                                std::to_string(t.ground_motions.size()) + " components");
  }
  double duration = t.duration_s;
  for (std::size_t c = 0; c < records_.size(); ++c) {
    directions_.push_back(t.ground_motions[c].direction);
    // Several components: the test ends with the shortest record.
    duration = duration > 0.0 ? std::min(duration, records_[c].duration()) : records_[c].duration();
  }
  const auto& s = t.structure;
  dt_ = 1.0 / t.sim_rate_hz;
  n_steps_ = static_cast<std::uint64_t>(std::floor(duration / dt_ + 1e-9));
  if (s.type == "sdof") {
    const LinearModel m = make_sdof(s.stiffness, s.physical_stiffness, s.frequency_hz,
                                    s.damping_ratio, t.ground_motion.direction);
    backend_ = std::make_unique<SdofBackend>(m, dt_);
    sites_ = {t.site};
    description_ = fmt::format("SDOF m = {:.2f} kg, c = {:.2f} N s/m, k_num = {:.1f} N/m",
                               m.M(0, 0), m.C(0, 0), m.K(0, 0));
  } else {
    const ModelFromDefinition m = model_from_definition(t);
    if (m.cvode) {
      backend_ = std::make_unique<CvodeBackend>(m, dt_);
    } else {
      backend_ = std::make_unique<GeneralBackend>(m, dt_);
    }
    sites_ = m.sites;
    description_ = m.description;
  }
  zero_forces_.assign(sites_.size(), Vec6{});
}

SubstructureModel::~SubstructureModel() = default;

std::size_t SubstructureModel::interfaces() const { return sites_.size(); }
const std::vector<int>& SubstructureModel::sites() const { return sites_; }
const std::string& SubstructureModel::description() const { return description_; }
double SubstructureModel::dt() const { return dt_; }
std::uint64_t SubstructureModel::last_step() const { return n_steps_; }
std::uint64_t SubstructureModel::step_index() const { return k_; }
const char* SubstructureModel::failure() const { return failure_.data(); }
std::size_t SubstructureModel::refused_interface() const { return refused_; }

std::array<double, 3> SubstructureModel::ground(double t) const noexcept {
  Vec3 ag{0.0, 0.0, 0.0};
  for (std::size_t c = 0; c < records_.size(); ++c)
    ag[static_cast<std::size_t>(directions_[c])] = records_[c].at(t);
  return ag;
}

StepCode SubstructureModel::targets_with(std::span<const Vec6> r_e,
                                         std::span<BoundaryState> out) noexcept {
  if (out.size() != sites_.size()) {
    std::snprintf(failure_.data(), failure_.size(), "targets: out has %zu entries, model has %zu interfaces",
                  out.size(), sites_.size());
    return StepCode::failed;
  }
  const Vec3 ag = ground(static_cast<double>(k_) * dt_);
  try {
    for (std::size_t i = 0; i < sites_.size(); ++i) backend_->boundary(i, ag, r_e, out[i]);
  } catch (const std::exception& e) {
    std::snprintf(failure_.data(), failure_.size(), "%s", e.what());
    return StepCode::failed;
  }
  return StepCode::ok;
}

StepCode SubstructureModel::targets(std::span<BoundaryState> out) noexcept {
  // Before the first Restoring the targets' accelerations see zero forces.
  return targets_with(zero_forces_, out);
}

StepCode SubstructureModel::step(std::span<const Vec6> r_e, std::span<BoundaryState> out) noexcept {
  if (k_ >= n_steps_) return StepCode::end_of_record;
  if (r_e.size() != sites_.size()) {
    std::snprintf(failure_.data(), failure_.size(), "step: r_e has %zu entries, model has %zu interfaces",
                  r_e.size(), sites_.size());
    return StepCode::failed;
  }
  for (std::size_t i = 0; i < r_e.size(); ++i) {
    for (double f : r_e[i]) {
      if (!std::isfinite(f)) {
        refused_ = i;
        return StepCode::non_finite_restoring;
      }
    }
  }
  const double tk = static_cast<double>(k_) * dt_;
  try {
    if (!backend_->step(ground(tk), ground(tk + dt_), r_e)) {
      std::snprintf(failure_.data(), failure_.size(), "%s", backend_->failure());
      return StepCode::not_converged;
    }
  } catch (const std::exception& e) {
    std::snprintf(failure_.data(), failure_.size(), "%s", e.what());
    return StepCode::failed;
  }
  ++k_;
  return targets_with(r_e, out);
}

}  // namespace marths::numsub
