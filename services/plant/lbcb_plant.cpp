#include "services/plant/lbcb_plant.hpp"
#include "services/plant/param_checks.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>

#include <Eigen/Eigenvalues>

namespace marths::plant {
namespace {

using checks::fail;
using checks::number;
using checks::require_finite;
using checks::require_non_negative;
using checks::require_positive;

using Mat3 = Eigen::Matrix3d;
using V3 = Eigen::Vector3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Col6 = Eigen::Matrix<double, 6, 1>;

// State layout.
constexpr int kT = 0;      // translation t (3)
constexpr int kTh = 3;     // rotation angles θ (3)
constexpr int kV = 6;      // velocity v (3), world
constexpr int kW = 9;      // angular velocity ω (3), world
constexpr int kAct = 12;   // per actuator i: q, q', f at kAct + 3 i
constexpr int kQ = 0;
constexpr int kQd = 1;
constexpr int kF = 2;

// RK4 step size target: |λ|max h at most this (see the header).
constexpr double kLambdaH = 0.25;
// RK4's stability boundary on the real axis is 2.785; keep a margin when the
// user fixes the substep count.
constexpr double kLambdaHMax = 2.5;

std::string field(std::string_view group, int i, std::string_view name) {
  std::string s = "lbcb_plant.";
  s += group;
  s += '[';
  s += std::to_string(i);
  s += ']';
  if (!name.empty()) {
    s += '.';
    s += name;
  }
  return s;
}

void validate_sensor(std::string_view group, int i, const SensorParams& s) {
  checks::validate_sensor("lbcb_plant." + std::string(group) + "[" + std::to_string(i) + "]", s);
}

// Parlett–Reinsch balancing with power-of-two factors (exact): the servo
// gain a1b0·kp ≈ 3e13 sits beside unit entries, and an unbalanced
// eigensolve would lose the slow poles to rounding. Returns diag(D) with
// D⁻¹ a D balanced.
Eigen::VectorXd balance_scales(Eigen::MatrixXd a) {
  const Eigen::Index n = a.rows();
  Eigen::VectorXd d = Eigen::VectorXd::Ones(n);
  bool done = false;
  for (int sweep = 0; sweep < 100 && !done; ++sweep) {
    done = true;
    for (Eigen::Index i = 0; i < n; ++i) {
      double c = 0.0;
      double r = 0.0;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (j == i) continue;
        c += std::abs(a(j, i));
        r += std::abs(a(i, j));
      }
      if (c == 0.0 || r == 0.0) continue;
      const double s = c + r;
      double f = 1.0;
      double g = r / 2.0;
      while (c < g) {
        f *= 2.0;
        c *= 4.0;
      }
      g = r * 2.0;
      while (c > g) {
        f /= 2.0;
        c /= 4.0;
      }
      if ((c + r) / f < 0.95 * s) {
        done = false;
        a.row(i) /= f;
        a.col(i) *= f;
        d(i) *= f;
      }
    }
  }
  return d;
}

}  // namespace

// ---------------------------------------------------------------- parameters

void ColumnParams::validate() const {
  require_positive("lbcb_plant.column.lateral_stiffness", lateral_stiffness);
  require_positive("lbcb_plant.column.length", length);
  require_positive("lbcb_plant.column.diameter", diameter);
  require_finite("lbcb_plant.column.poisson", poisson);
  if (!(poisson > -1.0 && poisson < 0.5)) {
    fail("lbcb_plant.column.poisson", poisson, "must be in (-1, 0.5)");
  }
  require_non_negative("lbcb_plant.column.beta", beta);
}

Eigen::Matrix<double, 6, 6> ColumnParams::stiffness() const {
  const double l = length;
  const double ei = lateral_stiffness * l * l * l / 12.0;
  const double pi = std::numbers::pi;
  const double i_sec = pi * std::pow(diameter, 4) / 64.0;
  const double e = ei / i_sec;
  const double g = e / (2.0 * (1.0 + poisson));
  const double area = pi * diameter * diameter / 4.0;
  const double j_sec = 2.0 * i_sec;
  Mat6 k = Mat6::Zero();
  const double kl = 12.0 * ei / (l * l * l);
  const double kc = 6.0 * ei / (l * l);
  const double kr = 4.0 * ei / l;
  // Column along +z, top at the reference point. In the x–z plane the
  // beam slope dx/dz is +θy; in the y–z plane dy/dz is −θx (Rx(θ)·e_z =
  // (0, −sin θ, cos θ)), hence the opposite signs of the coupling terms.
  k(0, 0) = kl;
  k(0, 4) = k(4, 0) = -kc;
  k(4, 4) = kr;
  k(1, 1) = kl;
  k(1, 3) = k(3, 1) = kc;
  k(3, 3) = kr;
  k(2, 2) = e * area / l;
  k(5, 5) = g * j_sec / l;
  return k;
}

LbcbPlantParams LbcbPlantParams::small_lbcb(const std::string& pin_file, double pin_sigma,
                                            std::uint64_t pin_seed) {
  const lbcb::Geometry nominal = lbcb::load_pin_file(pin_file);
  LbcbPlantParams p;
  p.actuators = nominal.with_pin_errors(pin_sigma, pin_seed);
  p.string_pots = lbcb::string_pots_along_axes(nominal).with_pin_errors(pin_sigma, pin_seed + 1);
  for (int i = 0; i < 6; ++i) {
    p.stroke[i] = {p.capacity.stroke[i], 5e-6, 16};
    p.force[i] = {8.9e3, 2.0, 16};
    p.ext[i] = {0.0508, 5e-6, 16};
  }
  return p;
}

void LbcbPlantParams::validate() const {
  actuators.validate("lbcb_plant.actuators");
  string_pots.validate("lbcb_plant.string_pots");
  for (int i = 0; i < 6; ++i) {
    const ActuatorParams& a = actuator[i];
    require_positive(field("actuator", i, "a1b0"), a.a1b0);
    require_positive(field("actuator", i, "kp"), a.kp);
    require_non_negative(field("actuator", i, "a2"), a.a2);
    require_finite(field("actuator", i, "a3"), a.a3);
    require_finite(field("actuator", i, "beta1"), a.beta1);
    require_finite(field("actuator", i, "beta2"), a.beta2);
    require_positive(field("frame_stiffness", i, ""), frame_stiffness[i]);
    validate_sensor("stroke", i, stroke[i]);
    validate_sensor("force", i, force[i]);
    validate_sensor("ext", i, ext[i]);
    require_positive(field("capacity.pose", i, ""), capacity.pose[i]);
    require_positive(field("capacity.wrench", i, ""), capacity.wrench[i]);
    require_positive(field("capacity.stroke", i, ""), capacity.stroke[i]);
  }
  require_positive("lbcb_plant.platform.mass", platform.mass);
  for (int k = 0; k < 3; ++k) {
    require_positive(field("platform.inertia", k, ""), platform.inertia(k));
  }
  column.validate();
  require_non_negative("lbcb_plant.interlock_hold", interlock_hold);
  require_positive("lbcb_plant.interlock_velocity", interlock_velocity);
  require_positive("lbcb_plant.interlock_acceleration", interlock_acceleration);
  if (substeps < 0 || substeps > 1000) {
    throw std::invalid_argument("lbcb_plant.substeps = " + std::to_string(substeps) +
                                ": must be in [0, 1000] (0: automatic)");
  }
}

const char* to_string(InterlockReason r) noexcept {
  switch (r) {
    case InterlockReason::kNone: return "none";
    case InterlockReason::kCommandNotFinite: return "command not finite";
    case InterlockReason::kCommandStroke: return "command past stroke limit";
    case InterlockReason::kStroke: return "stroke limit";
    case InterlockReason::kPose: return "Cartesian displacement limit";
    case InterlockReason::kForce: return "Cartesian force limit";
    case InterlockReason::kStateNotFinite: return "state not finite";
  }
  return "unknown";
}

// ---------------------------------------------------------------- the model

LbcbPlant::LbcbPlant(const LbcbPlantParams& params, double dt)
    : p_(params),
      kin_((params.validate(), params.actuators), params.string_pots),
      dt_(dt),
      rng_(params.seed) {
  if (!std::isfinite(dt) || !(dt > 0.0)) fail("lbcb_plant.dt", dt, "must be > 0 and finite");
  k_col_ = p_.column.stiffness();
  c_col_ = p_.column.beta * k_col_;
  for (int i = 0; i < 6; ++i) rest_len_[i] = p_.actuators.rest_length(i);

  const Linearization lin = linearize();
  const Eigen::MatrixXd balanced =
      lin.balance.cwiseInverse().asDiagonal() * lin.a * lin.balance.asDiagonal();
  const Eigen::EigenSolver<Eigen::MatrixXd> eig(balanced, false);
  if (eig.info() != Eigen::Success) {
    throw std::invalid_argument("lbcb_plant: closed-loop eigenvalues did not converge");
  }
  poles_ = eig.eigenvalues();
  const auto& ev = poles_;
  double worst_re = -std::numeric_limits<double>::infinity();
  Eigen::Index worst = 0;
  for (Eigen::Index k = 0; k < ev.size(); ++k) {
    lambda_max_ = std::max(lambda_max_, std::abs(ev(k)));
    if (ev(k).real() > worst_re) {
      worst_re = ev(k).real();
      worst = k;
    }
  }
  if (!(worst_re < -1e-9 * std::max(lambda_max_, 1.0))) {
    throw std::invalid_argument("lbcb_plant: closed loop is not stable (eigenvalue " +
                                number(ev(worst).real()) + (ev(worst).imag() < 0 ? "" : "+") +
                                number(ev(worst).imag()) +
                                "i; check kp, a1b0, a2, a3, beta1, beta2, platform, column)");
  }
  if (p_.substeps == 0) {
    substeps_ = std::max(1, static_cast<int>(std::ceil(lambda_max_ * dt_ / kLambdaH)));
  } else {
    substeps_ = p_.substeps;
    if (lambda_max_ * dt_ / substeps_ > kLambdaHMax) {
      throw std::invalid_argument(
          "lbcb_plant.substeps = " + std::to_string(substeps_) + ": RK4 unstable for dt " +
          number(dt_) + " s and fastest mode " + number(lambda_max_) + " 1/s (need at least " +
          std::to_string(static_cast<int>(std::ceil(lambda_max_ * dt_ / kLambdaHMax))) + ")");
    }
  }
}

LbcbPlant::Linearization LbcbPlant::linearize() const {
  // Central differences (the rhs is linear apart from the geometry, which is
  // quadratic at rest, so this is exact up to rounding); step sizes are a
  // small fraction of each state's scale.
  Linearization lin;
  lin.a.resize(kStates, kStates);
  lin.b.resize(kStates, 6);
  const lbcb::Vec6 zero{};
  for (int j = 0; j < kStates; ++j) {
    double h = 1e-7;
    if (j >= kAct) {
      const int k = (j - kAct) % 3;
      h = k == kQ ? 1e-2 : (k == kQd ? 1.0 : 1e-3);
    } else if (j >= kV) {
      h = 1e-5;
    }
    State xp = State::Zero();
    State xm = State::Zero();
    xp(j) = h;
    xm(j) = -h;
    lin.a.col(j) = (rhs(xp, zero) - rhs(xm, zero)) / (2.0 * h);
  }
  for (int i = 0; i < 6; ++i) {
    const double h = 1e-4;  // m; the command enters linearly
    lbcb::Vec6 cp{};
    lbcb::Vec6 cm{};
    cp[i] = h;
    cm[i] = -h;
    lin.b.col(i) = (rhs(State::Zero(), cp) - rhs(State::Zero(), cm)) / (2.0 * h);
  }
  lin.balance = balance_scales(lin.a);
  return lin;
}

LbcbPlant::State LbcbPlant::rhs(const State& x, const lbcb::Vec6& cmd) const noexcept {
  State dx;
  const V3 t = x.segment<3>(kT);
  const V3 v = x.segment<3>(kV);
  const V3 w = x.segment<3>(kW);
  const double th_a = x(kTh), th_b = x(kTh + 1), th_c = x(kTh + 2);
  const Mat3 r = lbcb::rotation_xyz(th_a, th_b, th_c);
  V3 force = V3::Zero();
  V3 moment = V3::Zero();
  for (int i = 0; i < 6; ++i) {
    const ActuatorParams& ap = p_.actuator[i];
    const int o = kAct + 3 * i;
    const V3 arm = r * p_.actuators.platform[i];
    const V3 d = arm + t - p_.actuators.fixed[i];
    const double len = d.norm();
    const V3 u = d / len;
    const double ell = len - rest_len_[i];
    const double ell_dot = u.dot(v + w.cross(arm));
    const double kf = p_.frame_stiffness[i];
    const double f = x(o + kF);
    const double s = ell + f / kf;  // LVDT: the frame yields f/kf under load
    // s' = ℓ' + f'/kf in f' = q − a3 f − a2 s', solved for f'.
    const double f_dot = (x(o + kQ) - ap.a3 * f - ap.a2 * ell_dot) / (1.0 + ap.a2 / kf);
    dx(o + kQ) = x(o + kQd);
    dx(o + kQd) =
        -ap.beta1 * x(o + kQd) - ap.beta2 * x(o + kQ) + ap.a1b0 * ap.kp * (cmd[i] - s);
    dx(o + kF) = f_dot;
    const V3 fi = f * u;
    force += fi;
    moment += arm.cross(fi);
  }
  // θ' from ω = E θ', E = [e_x, Rx e_y, Rx Ry e_z] for R = Rx Ry Rz.
  const double ca = std::cos(th_a), sa = std::sin(th_a);
  const double cb = std::cos(th_b), sb = std::sin(th_b);
  Mat3 e;
  e << 1.0, 0.0, sb, 0.0, ca, -sa * cb, 0.0, sa, ca * cb;
  const V3 th_dot = e.inverse() * w;
  // The column's wrench on the platform, linear in the pose (small
  // rotations: its rotation components are applied as moments).
  Col6 qs;
  Col6 qs_dot;
  qs << t, x.segment<3>(kTh);
  qs_dot << v, th_dot;
  const Col6 ws = -(k_col_ * qs + c_col_ * qs_dot);
  force += ws.head<3>();
  moment += ws.tail<3>();

  dx.segment<3>(kT) = v;
  dx.segment<3>(kTh) = th_dot;
  dx.segment<3>(kV) = force / p_.platform.mass;
  // Euler in the world frame: I_w ω' + ω × I_w ω = M, I_w = R I Rᵀ.
  const V3 w_body = r.transpose() * w;
  const V3 h_body = p_.platform.inertia.cwiseProduct(w_body);
  const V3 m_body = r.transpose() * moment - w_body.cross(h_body);
  dx.segment<3>(kW) = r * m_body.cwiseQuotient(p_.platform.inertia);
  return dx;
}

void LbcbPlant::trip(InterlockReason reason, int index, double value, double limit) noexcept {
  interlock_.tripped = true;
  interlock_.reason = reason;
  interlock_.index = index;
  interlock_.value = value;
  interlock_.limit = limit;
  interlock_.step = steps_;
  interlock_.at_rest = false;
  applied_ = last_safe_;
  ramp_from_ = last_safe_;
  hold_left_ = p_.interlock_hold;
  ramp_span_ = 0.0;
  for (double c : last_safe_) ramp_span_ = std::max(ramp_span_, std::abs(c));
  ramp_pos_ = ramp_span_;
  ramp_vel_ = 0.0;
}

void LbcbPlant::ramp() noexcept {
  if (hold_left_ > 0.0) {
    hold_left_ -= dt_;
    applied_ = ramp_from_;
    return;
  }
  if (ramp_pos_ > 0.0) {
    // One scalar profile along the straight line to rest in actuator space:
    // the largest actuator moves with (vel, acc) and the others in
    // proportion, so every actuator respects both bounds and the platform
    // follows a consistent path.
    const double acc = p_.interlock_acceleration;
    const double dv = acc * dt_;
    // The fastest speed from which decelerating by dv per tick still stops
    // within the remaining distance (an arithmetic series of ticks), so
    // the discrete ramp never has to brake harder than `acc` at the end.
    const double n = 0.5 * (std::sqrt(1.0 + 8.0 * ramp_pos_ / (dv * dt_)) - 1.0);
    const double v_target = std::min(p_.interlock_velocity, dv * n);
    ramp_vel_ += std::clamp(v_target - ramp_vel_, -dv, dv);
    ramp_pos_ -= ramp_vel_ * dt_;
    if (ramp_pos_ <= 0.0) {
      ramp_pos_ = 0.0;
      ramp_vel_ = 0.0;
    }
  }
  const double frac = ramp_span_ > 0.0 ? ramp_pos_ / ramp_span_ : 0.0;
  for (int i = 0; i < 6; ++i) applied_[i] = ramp_from_[i] * frac;
  interlock_.at_rest = ramp_pos_ <= 0.0;
}

bool LbcbPlant::reset_interlock() noexcept {
  if (!interlock_.tripped || !interlock_.at_rest) return false;
  interlock_ = InterlockStatus{};
  last_safe_ = applied_;
  return true;
}

void LbcbPlant::check_state() noexcept {
  if (!x_.allFinite()) {
    trip(InterlockReason::kStateNotFinite, -1, std::numeric_limits<double>::quiet_NaN(), 0.0);
    return;
  }
  const lbcb::Capacity& cap = p_.capacity;
  for (int j = 0; j < 6; ++j) {
    if (std::abs(x_(j)) > cap.pose[j]) {
      trip(InterlockReason::kPose, j, x_(j), cap.pose[j]);
      return;
    }
  }
  const lbcb::Vec6 s = strokes();
  for (int i = 0; i < 6; ++i) {
    if (std::abs(s[i]) > cap.stroke[i]) {
      trip(InterlockReason::kStroke, i, s[i], cap.stroke[i]);
      return;
    }
  }
  lbcb::Vec6 w{};
  kin_.wrench(pose(), forces(), w);
  for (int j = 0; j < 6; ++j) {
    if (std::abs(w[j]) > cap.wrench[j]) {
      trip(InterlockReason::kForce, j, w[j], cap.wrench[j]);
      return;
    }
  }
}

void LbcbPlant::step(const lbcb::Vec6& stroke_cmd) noexcept {
  if (!interlock_.tripped) {
    for (int i = 0; i < 6 && !interlock_.tripped; ++i) {
      if (!std::isfinite(stroke_cmd[i])) {
        trip(InterlockReason::kCommandNotFinite, i, stroke_cmd[i], p_.capacity.stroke[i]);
      } else if (std::abs(stroke_cmd[i]) > p_.capacity.stroke[i]) {
        trip(InterlockReason::kCommandStroke, i, stroke_cmd[i], p_.capacity.stroke[i]);
      }
    }
    if (!interlock_.tripped) {
      applied_ = stroke_cmd;
      last_safe_ = stroke_cmd;
    }
  }
  if (interlock_.tripped) ramp();

  const double h = dt_ / substeps_;
  for (int k = 0; k < substeps_; ++k) {
    const State k1 = rhs(x_, applied_);
    const State k2 = rhs(x_ + 0.5 * h * k1, applied_);
    const State k3 = rhs(x_ + 0.5 * h * k2, applied_);
    const State k4 = rhs(x_ + h * k3, applied_);
    x_ += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  if (!interlock_.tripped) check_state();
  ++steps_;
}

void LbcbPlant::measure(DaqReading& out) noexcept {
  const lbcb::Vec6 s = strokes();
  const lbcb::Vec6 f = forces();
  const lbcb::Vec6 e = string_pot_lengths();
  for (int i = 0; i < 6; ++i) {
    // Every channel draws its variate even when its noise is zero, so one
    // channel's noise setting never shifts another channel's sequence.
    const double n_stroke = normal_(rng_);
    const double n_force = normal_(rng_);
    const double n_ext = normal_(rng_);
    const SensorParams& ss = p_.stroke[i];
    const SensorParams& fs = p_.force[i];
    const SensorParams& es = p_.ext[i];
    out.stroke[i] = quantize(s[i] + ss.noise_std * n_stroke, ss.range, ss.bits);
    out.force[i] = quantize(f[i] + fs.noise_std * n_force, fs.range, fs.bits);
    out.ext[i] = quantize(e[i] + es.noise_std * n_ext, es.range, es.bits);
  }
}

lbcb::Vec6 LbcbPlant::pose() const noexcept {
  lbcb::Vec6 q{};
  for (int j = 0; j < 6; ++j) q[j] = x_(j);
  return q;
}

lbcb::Vec6 LbcbPlant::velocity() const noexcept {
  lbcb::Vec6 v{};
  for (int j = 0; j < 6; ++j) v[j] = x_(kV + j);
  return v;
}

lbcb::Vec6 LbcbPlant::lengths() const noexcept {
  lbcb::Vec6 l{};
  kin_.inverse(pose(), l);
  return l;
}

lbcb::Vec6 LbcbPlant::strokes() const noexcept {
  lbcb::Vec6 s = lengths();
  for (int i = 0; i < 6; ++i) s[i] += x_(kAct + 3 * i + kF) / p_.frame_stiffness[i];
  return s;
}

lbcb::Vec6 LbcbPlant::forces() const noexcept {
  lbcb::Vec6 f{};
  for (int i = 0; i < 6; ++i) f[i] = x_(kAct + 3 * i + kF);
  return f;
}

lbcb::Vec6 LbcbPlant::string_pot_lengths() const noexcept {
  lbcb::Vec6 e{};
  kin_.sensor_inverse(pose(), e);
  return e;
}

lbcb::Vec6 LbcbPlant::specimen_wrench() const noexcept {
  // Uses θ' (not ω) in the damping, as rhs() does.
  const State dx = rhs(x_, applied_);
  Col6 qs;
  Col6 qs_dot;
  qs << x_.segment<6>(kT);
  qs_dot << dx.segment<6>(kT);
  const Col6 ws = -(k_col_ * qs + c_col_ * qs_dot);
  lbcb::Vec6 out{};
  for (int j = 0; j < 6; ++j) out[j] = ws(j);
  return out;
}

}  // namespace marths::plant
