#include "services/marths/calibrate/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <ceres/ceres.h>

namespace marths::calibrate {
namespace {

using V3 = Eigen::Vector3d;
using M3 = Eigen::Matrix3d;

// ---------------------------------------------------------------- fitting

// Rest-relative length change of one leg at a known pose.
struct LengthResidual {
  LengthResidual(const Vec6& q, double measured, double inv_sigma)
      : r(lbcb::rotation_xyz(q[3], q[4], q[5])), t(q[0], q[1], q[2]), y(measured), w(inv_sigma) {}

  template <typename T>
  bool operator()(const T* f, const T* p, T* res) const {
    T d2 = T(0.0);
    T d02 = T(0.0);
    for (int k = 0; k < 3; ++k) {
      const T d = r(k, 0) * p[0] + r(k, 1) * p[1] + r(k, 2) * p[2] + t[k] - f[k];
      const T d0 = p[k] - f[k];
      d2 += d * d;
      d02 += d0 * d0;
    }
    using std::sqrt;
    res[0] = (sqrt(d2) - sqrt(d02) - y) * w;
    return true;
  }

  M3 r;
  V3 t;
  double y;
  double w;
};

struct PriorResidual {
  PriorResidual(const V3& mean, double inv_sigma) : m(mean), w(inv_sigma) {}
  template <typename T>
  bool operator()(const T* x, T* res) const {
    for (int k = 0; k < 3; ++k) res[k] = (x[k] - m[k]) * w;
    return true;
  }
  V3 m;
  double w;
};

// Fits `start` so that the rest-relative lengths at the reference poses match
// `measured(sample, leg)`.
template <typename Measured>
lbcb::Geometry fit_geometry(const lbcb::Geometry& start, const std::vector<Sample>& samples,
                            const FitOptions& opt, FitSummary* summary, Measured measured) {
  if (samples.empty()) throw std::invalid_argument("calibration fit: no samples");
  if (!(opt.prior_sigma > 0.0) || !(opt.data_sigma > 0.0)) {
    throw std::invalid_argument("calibration fit: prior_sigma and data_sigma must be > 0");
  }
  lbcb::Geometry g = start;
  ceres::Problem problem;
  for (int i = 0; i < lbcb::kLegs; ++i) {
    double* f = g.fixed[i].data();
    double* p = g.platform[i].data();
    for (const Sample& s : samples) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LengthResidual, 1, 3, 3>(
                                   new LengthResidual(s.reference, measured(s, i),
                                                      1.0 / opt.data_sigma)),
                               nullptr, f, p);
    }
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorResidual, 3, 3>(
                                 new PriorResidual(start.fixed[i], 1.0 / opt.prior_sigma)),
                             nullptr, f);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorResidual, 3, 3>(
                                 new PriorResidual(start.platform[i], 1.0 / opt.prior_sigma)),
                             nullptr, p);
  }
  ceres::Solver::Options so;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = opt.max_iterations;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &problem, &sum);
  if (!sum.IsSolutionUsable()) {
    throw std::runtime_error("calibration fit failed: " + sum.BriefReport());
  }
  if (summary != nullptr) {
    summary->initial_cost = sum.initial_cost;
    summary->final_cost = sum.final_cost;
    summary->iterations = static_cast<int>(sum.iterations.size());
    summary->usable = sum.IsSolutionUsable();
    double ss = 0.0;
    int n = 0;
    double shift = 0.0;
    for (int i = 0; i < lbcb::kLegs; ++i) {
      for (const Sample& s : samples) {
        LengthResidual lr(s.reference, measured(s, i), 1.0);
        double r = 0.0;
        lr(g.fixed[i].data(), g.platform[i].data(), &r);
        ss += r * r;
        ++n;
      }
      shift = std::max({shift, (g.fixed[i] - start.fixed[i]).norm(),
                        (g.platform[i] - start.platform[i]).norm()});
    }
    summary->rms_residual = std::sqrt(ss / n);
    summary->max_pin_shift = shift;
  }
  g.validate("fitted geometry");
  return g;
}

void accumulate(ErrorStats& st, const Vec6& a, const Vec6& b) {
  const double et = std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
  const double er = std::hypot(a[3] - b[3], a[4] - b[4], a[5] - b[5]);
  st.max_translation = std::max(st.max_translation, et);
  st.max_rotation = std::max(st.max_rotation, er);
  // Sums of squares until finish().
  st.rms_translation += et * et;
  st.rms_rotation += er * er;
  ++st.count;
}

void finish(ErrorStats& st) {
  if (st.count > 0) {
    st.rms_translation = std::sqrt(st.rms_translation / st.count);
    st.rms_rotation = std::sqrt(st.rms_rotation / st.count);
  }
}

}  // namespace

// ---------------------------------------------------------------- pattern

std::array<double, 6> default_pattern_range() noexcept {
  const lbcb::Capacity c = lbcb::small_lbcb_capacity();
  constexpr double deg = std::numbers::pi / 180.0;
  return {0.6 * c.pose[0], 0.6 * c.pose[1], 0.6 * c.pose[2], 7.0 * deg, 7.0 * deg, 7.0 * deg};
}

std::vector<Vec6> random_pattern(int n, const std::array<double, 6>& half_range,
                                 std::uint64_t seed, const lbcb::LbcbKinematics& kin,
                                 const lbcb::Capacity& capacity, double stroke_fraction) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Vec6> out;
  out.reserve(static_cast<std::size_t>(std::max(n, 0)));
  long tries = 0;
  while (static_cast<int>(out.size()) < n) {
    if (++tries > 1000L * n) {
      throw std::runtime_error("random_pattern: too few poses within the stroke limits");
    }
    Vec6 q{};
    for (int j = 0; j < 6; ++j) q[j] = half_range[j] * u(rng);
    Vec6 s{};
    kin.inverse(q, s);
    bool ok = true;
    for (int i = 0; i < 6; ++i) ok = ok && std::abs(s[i]) <= stroke_fraction * capacity.stroke[i];
    if (ok) out.push_back(q);
  }
  return out;
}

// ---------------------------------------------------------------- driver

QuasiStaticDriver::QuasiStaticDriver(plant::LbcbPlant& plant, const DriverOptions& options)
    : plant_(plant), opt_(options), last_cmd_(plant.applied_command()), rng_(options.reference_seed) {
  if (!(opt_.ramp_time >= 0.0) || !(opt_.settle_time >= 0.0) || opt_.scans < 1) {
    throw std::invalid_argument("QuasiStaticDriver: negative times or scans < 1");
  }
}

void QuasiStaticDriver::move(const Vec6& strokes) {
  const double dt = plant_.dt();
  const int n_ramp = static_cast<int>(std::ceil(opt_.ramp_time / dt));
  const int n_hold = static_cast<int>(std::ceil(opt_.settle_time / dt));
  const Vec6 from = last_cmd_;
  Vec6 cmd{};
  for (int k = 1; k <= n_ramp + n_hold; ++k) {
    const double a = k >= n_ramp ? 1.0
                                 : 0.5 - 0.5 * std::cos(std::numbers::pi * k / n_ramp);
    for (int i = 0; i < 6; ++i) cmd[i] = from[i] + a * (strokes[i] - from[i]);
    plant_.step(cmd);
    if (plant_.interlock().tripped) {
      const plant::InterlockStatus& st = plant_.interlock();
      throw std::runtime_error(std::string("quasi-static driver: interlock tripped (") +
                               plant::to_string(st.reason) + ", index " +
                               std::to_string(st.index) + ", value " + std::to_string(st.value) +
                               ", limit " + std::to_string(st.limit) + ")");
    }
  }
  last_cmd_ = strokes;
}

Sample QuasiStaticDriver::go_to(const Vec6& target, const lbcb::Geometry& actuators) {
  const lbcb::LbcbKinematics kin(actuators, actuators);
  Sample s;
  s.target = target;
  kin.inverse(target, s.command);
  move(s.command);
  plant::DaqReading d;
  for (int k = 0; k < opt_.scans; ++k) {
    if (k > 0) plant_.step(s.command);
    plant_.measure(d);
    for (int i = 0; i < 6; ++i) {
      s.stroke[i] += d.stroke[i] / opt_.scans;
      s.force[i] += d.force[i] / opt_.scans;
      s.ext[i] += d.ext[i] / opt_.scans;
    }
    for (double v : plant_.velocity()) s.residual_speed = std::max(s.residual_speed, std::abs(v));
  }
  s.true_pose = plant_.pose();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int j = 0; j < 3; ++j) {
    s.reference[j] = s.true_pose[j] + opt_.reference_translation_noise * u(rng_);
  }
  for (int j = 3; j < 6; ++j) {
    s.reference[j] = s.true_pose[j] + opt_.reference_rotation_noise * u(rng_);
  }
  return s;
}

std::vector<Sample> QuasiStaticDriver::run(const std::vector<Vec6>& pattern,
                                           const lbcb::Geometry& actuators) {
  std::vector<Sample> out;
  out.reserve(pattern.size());
  for (const Vec6& q : pattern) out.push_back(go_to(q, actuators));
  return out;
}

void QuasiStaticDriver::go_home(const lbcb::Geometry& actuators) {
  (void)go_to(Vec6{}, actuators);
}

// ---------------------------------------------------------------- fits

lbcb::Geometry fit_string_pots(const lbcb::Geometry& start, const std::vector<Sample>& samples,
                               const FitOptions& options, FitSummary* summary) {
  return fit_geometry(start, samples, options, summary,
                      [](const Sample& s, int i) { return s.ext[i]; });
}

lbcb::Geometry fit_actuators(const lbcb::Geometry& start, const std::vector<Sample>& samples,
                             const FitOptions& options, FitSummary* summary) {
  for (double k : options.frame_stiffness) {
    if (!(k > 0.0)) throw std::invalid_argument("fit_actuators: frame_stiffness must be > 0");
  }
  const bool sub = options.subtract_frame_yield;
  const std::array<double, 6> kf = options.frame_stiffness;
  return fit_geometry(start, samples, options, summary, [sub, kf](const Sample& s, int i) {
    return sub ? s.stroke[i] - s.force[i] / kf[i] : s.stroke[i];
  });
}

Calibration fit_calibration(const Calibration& start, const std::vector<Sample>& samples,
                            const FitOptions& options, FitSummary* pots, FitSummary* actuators) {
  Calibration c;
  c.string_pots = fit_string_pots(start.string_pots, samples, options, pots);
  c.actuators = fit_actuators(start.actuators, samples, options, actuators);
  return c;
}

// ---------------------------------------------------------------- evaluation

Evaluation evaluate(const std::vector<Sample>& samples, const Calibration& cal) {
  const lbcb::LbcbKinematics kin(cal.actuators, cal.string_pots);
  Evaluation ev;
  for (const Sample& s : samples) {
    accumulate(ev.command, s.reference, s.target);
    Vec6 q{};  // Newton from rest
    if (kin.forward(s.ext, q)) {
      accumulate(ev.measurement, q, s.reference);
    } else {
      ++ev.forward_failures;
    }
  }
  finish(ev.command);
  finish(ev.measurement);
  return ev;
}

Evaluation evaluate(QuasiStaticDriver& driver, const std::vector<Vec6>& pattern,
                    const Calibration& cal) {
  return evaluate(driver.run(pattern, cal.actuators), cal);
}

}  // namespace marths::calibrate
