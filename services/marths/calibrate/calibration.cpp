#include "services/marths/calibrate/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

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

// ---------------------------------------------------------------- samples

std::vector<Sample> samples_at(const std::vector<PoseWindow>& windows, const DaqRecord& daq,
                               const ReferenceRecord& reference, double settle_s,
                               std::vector<std::string>* problems) {
  auto note = [&](std::string what) {
    if (problems != nullptr) problems->push_back(std::move(what));
  };
  // Both are in time order from the recorder; sort indices anyway (a
  // reader may deliver two writers' samples interleaved).
  std::vector<std::size_t> di(daq.time.size()), ri(reference.time.size());
  for (std::size_t k = 0; k < di.size(); ++k) di[k] = k;
  for (std::size_t k = 0; k < ri.size(); ++k) ri[k] = k;
  std::sort(di.begin(), di.end(), [&](std::size_t a, std::size_t b) { return daq.time[a] < daq.time[b]; });
  std::sort(ri.begin(), ri.end(), [&](std::size_t a, std::size_t b) { return reference.time[a] < reference.time[b]; });
  std::vector<Sample> out;
  out.reserve(windows.size());
  for (std::size_t p = 0; p < windows.size(); ++p) {
    const PoseWindow& w = windows[p];
    Sample s;
    s.target = w.target;
    // (start, end]: the window's `scans` ticks, not one more.
    const auto first = std::upper_bound(di.begin(), di.end(), w.scan_start_s,
                                        [&](double v, std::size_t k) { return v < daq.time[k]; });
    int n = 0;
    for (auto it = first; it != di.end() && daq.time[*it] <= w.scan_end_s; ++it) {
      for (int i = 0; i < 6; ++i) {
        s.stroke[i] += daq.stroke[*it][i];
        s.force[i] += daq.force[*it][i];
        s.ext[i] += daq.ext[*it][i];
      }
      ++n;
    }
    if (n == 0) {
      note(fmt::format("pose {}: no DAQ scan in its window {:.6f}-{:.6f} s", p, w.scan_start_s, w.scan_end_s));
      continue;
    }
    for (int i = 0; i < 6; ++i) {
      s.stroke[i] /= n;
      s.force[i] /= n;
      s.ext[i] /= n;
    }
    // The platform is at rest over the second half of the hold.
    const double mid = 0.5 * (w.scan_start_s + w.scan_end_s);
    const double lo = w.scan_end_s - 0.5 * settle_s, hi = w.scan_end_s + (w.scan_end_s - w.scan_start_s);
    auto r = std::lower_bound(ri.begin(), ri.end(), lo, [&](std::size_t k, double v) { return reference.time[k] < v; });
    double best = -1.0;
    for (; r != ri.end() && reference.time[*r] <= hi; ++r) {
      const double d = std::abs(reference.time[*r] - mid);
      if (best < 0.0 || d < best) {
        best = d;
        s.reference = reference.pose[*r];
      }
    }
    if (best < 0.0) {
      note(fmt::format("pose {}: no reference sample between {:.6f} and {:.6f} s", p, lo, hi));
      continue;
    }
    out.push_back(s);
  }
  return out;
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

}  // namespace marths::calibrate
