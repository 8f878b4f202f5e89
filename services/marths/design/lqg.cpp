#include "services/marths/design/lqg.hpp"

#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <set>
#include <stdexcept>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "services/marths/design/riccati.hpp"

namespace marths::design {
namespace {

using Cd = std::complex<double>;

constexpr const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};

Eigen::MatrixXd diag(const Array6d& v, bool squared = false) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(6, 6);
  for (int i = 0; i < 6; ++i) m(i, i) = squared ? v[static_cast<std::size_t>(i)] * v[static_cast<std::size_t>(i)]
                                               : v[static_cast<std::size_t>(i)];
  return m;
}

bool has_integrator(const LqgWeights& w) { return w.integral[0] > 0.0; }

// (z I - A)^-1 B at z, for a real A and B.
Eigen::MatrixXcd resolvent(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, Cd z) {
  const Eigen::Index n = a.rows();
  const Eigen::MatrixXcd zi_a = z * Eigen::MatrixXcd::Identity(n, n) - a.cast<Cd>();
  return zi_a.partialPivLu().solve(b.cast<Cd>());
}

// For messages.
std::string json_array6(const Array6d& v) {
  return fmt::format("[{:.9g}, {:.9g}, {:.9g}, {:.9g}, {:.9g}, {:.9g}]", v[0], v[1], v[2], v[3], v[4], v[5]);
}

Array6d read_array6(const YAML::Node& n, const std::string& file, const std::string& key) {
  Array6d out{};
  if (n.IsScalar()) {
    double v = 0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      throw std::runtime_error(fmt::format("{}: '{}' = '{}' is not a number", file, key, n.as<std::string>()));
    }
    out.fill(v);
    return out;
  }
  if (!n.IsSequence() || n.size() != 6)
    throw std::runtime_error(fmt::format("{}: '{}' must be one number or a list of 6 (x y z rx ry rz)", file, key));
  for (std::size_t i = 0; i < 6; ++i) {
    try {
      out[i] = n[i].as<double>();
    } catch (const YAML::Exception&) {
      throw std::runtime_error(fmt::format("{}: '{}'[{}] is not a number", file, key, i));
    }
  }
  return out;
}

}  // namespace

void LqgWeights::validate(const std::string& what) const {
  auto check = [&](const Array6d& v, const char* name, bool positive) {
    for (int i = 0; i < 6; ++i) {
      const double x = v[static_cast<std::size_t>(i)];
      if (!std::isfinite(x) || x < 0.0 || (positive && x == 0.0))
        throw std::runtime_error(fmt::format("{}: lqg.{}[{}] ({}) = {:g} must be {}", what, name, i, kDof[i], x,
                                             positive ? "positive" : "zero or positive"));
    }
  };
  check(error, "error", false);
  check(integral, "integral", false);
  check(command, "command", true);
  check(sensor_noise, "sensor_noise", true);
  check(input_noise, "input_noise", true);
  check(limit, "limit", true);
  check(rolloff_hz, "rolloff_hz", false);
  const bool on = integral[0] > 0.0;
  for (int i = 1; i < 6; ++i) {
    if ((integral[static_cast<std::size_t>(i)] > 0.0) != on)
      throw std::runtime_error(fmt::format(
          "{}: lqg.integral must be positive on all six DOFs or zero on all (an integrator without weight sits on "
          "the unit circle, with no stabilising Riccati solution); got {}",
          what, json_array6(integral)));
  }
  if (!std::isfinite(ltr_q) || !(ltr_q > 0.0))
    throw std::runtime_error(fmt::format("{}: lqg.ltr_q = {:g} must be positive", what, ltr_q));
}

LqgWeights load_weights(const std::filesystem::path& file) {
  if (!std::filesystem::exists(file)) throw std::runtime_error(fmt::format("{}: does not exist", file.string()));
  YAML::Node root;
  try {
    root = YAML::LoadFile(file.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(fmt::format("{}: not valid YAML: {}", file.string(), e.what()));
  }
  const std::string f = file.string();
  const YAML::Node l = root["lqg"];
  if (!l || !l.IsMap()) throw std::runtime_error(fmt::format("{}: no 'lqg' section (a mapping of weights)", f));
  LqgWeights w;
  static const std::set<std::string> known = {"error", "integral", "command", "sensor_noise", "input_noise",
                                              "ltr_q", "limit", "rolloff_hz"};
  for (const auto& kv : l) {
    const std::string k = kv.first.as<std::string>();
    if (!known.count(k))
      throw std::runtime_error(fmt::format(
          "{}: 'lqg.{}' is not a weight (error, integral, command, sensor_noise, input_noise, ltr_q, limit, "
          "rolloff_hz)", f, k));
  }
  if (l["error"]) w.error = read_array6(l["error"], f, "lqg.error");
  if (l["integral"]) w.integral = read_array6(l["integral"], f, "lqg.integral");
  if (l["command"]) w.command = read_array6(l["command"], f, "lqg.command");
  if (l["sensor_noise"]) w.sensor_noise = read_array6(l["sensor_noise"], f, "lqg.sensor_noise");
  if (l["input_noise"]) w.input_noise = read_array6(l["input_noise"], f, "lqg.input_noise");
  if (l["limit"]) w.limit = read_array6(l["limit"], f, "lqg.limit");
  if (l["rolloff_hz"]) w.rolloff_hz = read_array6(l["rolloff_hz"], f, "lqg.rolloff_hz");
  if (l["ltr_q"]) {
    try {
      w.ltr_q = l["ltr_q"].as<double>();
    } catch (const YAML::Exception&) {
      throw std::runtime_error(fmt::format("{}: 'lqg.ltr_q' is not a number", f));
    }
  }
  w.validate(f);
  return w;
}

StateSpace balanced(const StateSpace& m) {
  StateSpace b = m;
  const Eigen::VectorXd d = balance(b.a);
  b.b = d.cwiseInverse().asDiagonal() * m.b;
  b.c = m.c * d.asDiagonal();
  return b;
}

OutputFilter output_filter(const Array6d& rolloff_hz, double dt) {
  int with = 0;
  for (double f : rolloff_hz) with += f > 0.0 ? 1 : 0;
  const Eigen::Index nf = 2 * with;
  OutputFilter f;
  f.af = Eigen::MatrixXd::Zero(nf, nf);
  f.bf = Eigen::MatrixXd::Zero(nf, 6);
  f.cf = Eigen::MatrixXd::Zero(6, nf);
  f.df = Eigen::MatrixXd::Zero(6, 6);
  Eigen::Index k = 0;
  for (int i = 0; i < 6; ++i) {
    const double fc = rolloff_hz[static_cast<std::size_t>(i)];
    if (!(fc > 0.0)) {
      f.df(i, i) = 1.0;
      continue;
    }
    // Butterworth: w^2 / (s^2 + sqrt(2) w s + w^2), states [y, y'].
    const double wn = 2.0 * std::numbers::pi * fc;
    Eigen::MatrixXd a(2, 2), b(2, 1), ad, bd;
    a << 0.0, 1.0, -wn * wn, -std::sqrt(2.0) * wn;
    b << 0.0, wn * wn;
    zoh(a, b, dt, ad, bd);
    f.af.block(k, k, 2, 2) = ad;
    f.bf.block(k, i, 2, 1) = bd;
    f.cf(i, k) = 1.0;
    k += 2;
  }
  return f;
}

void series_with_filter(const Eigen::MatrixXd& ad, const Eigen::MatrixXd& bd, const Eigen::MatrixXd& c,
                        const OutputFilter& f, Eigen::MatrixXd& pa, Eigen::MatrixXd& pb, Eigen::MatrixXd& pc) {
  const Eigen::Index n = ad.rows(), nf = f.states();
  pa = Eigen::MatrixXd::Zero(n + nf, n + nf);
  pb = Eigen::MatrixXd::Zero(n + nf, bd.cols());
  pc = Eigen::MatrixXd::Zero(c.rows(), n + nf);
  pa.topLeftCorner(n, n) = ad;
  pa.topRightCorner(n, nf) = bd * f.cf;
  pa.bottomRightCorner(nf, nf) = f.af;
  pb.topRows(n) = bd * f.df;
  pb.bottomRows(nf) = f.bf;
  pc.leftCols(n) = c;
}

LqgDesign design_lqg(const StateSpace& model, double dt, const LqgWeights& w) {
  check_model(model, "feedback design");
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::runtime_error(fmt::format("feedback design: dt {} s must be positive", dt));
  if (model.d.cwiseAbs().maxCoeff() > 0.0)
    throw std::runtime_error(fmt::format("feedback design: the model has a direct feedthrough (max |D| {:.3g}); the "
                                         "current-estimate compensator needs a strictly proper model",
                                         model.d.cwiseAbs().maxCoeff()));
  w.validate("feedback design");
  LqgDesign d;
  d.dt = dt;
  d.weights = w;
  d.model = balanced(model);
  for (int i = 0; i < 6; ++i) {
    const double fc = w.rolloff_hz[static_cast<std::size_t>(i)];
    if (fc > 0.25 / dt)
      throw std::runtime_error(fmt::format("feedback design: lqg.rolloff_hz[{}] ({}) = {:g} Hz must be below a quarter "
                                           "of the control rate ({:g} Hz)", i, kDof[i], fc, 0.25 / dt));
  }
  d.filter = output_filter(w.rolloff_hz, dt);
  {
    Eigen::MatrixXd ad, bd;
    zoh(d.model.a, d.model.b, dt, ad, bd);
    series_with_filter(ad, bd, d.model.c, d.filter, d.ad, d.bd, d.c);
  }
  const Eigen::Index n = d.ad.rows();
  const bool integ = has_integrator(w);
  const Eigen::Index ni = integ ? 6 : 0;

  // LQR on [dx; z]. Q and R scaled by one factor (K does not change) so
  // that R is of order one.
  Eigen::MatrixXd aa = Eigen::MatrixXd::Zero(n + ni, n + ni), ba = Eigen::MatrixXd::Zero(n + ni, 6);
  aa.topLeftCorner(n, n) = d.ad;
  ba.topRows(n) = d.bd;
  Eigen::MatrixXd q = Eigen::MatrixXd::Zero(n + ni, n + ni);
  q.topLeftCorner(n, n) = d.c.transpose() * diag(w.error) * d.c;
  if (integ) {
    aa.bottomLeftCorner(6, n) = dt * d.c;
    aa.bottomRightCorner(6, 6) = Eigen::MatrixXd::Identity(6, 6);
    q.bottomRightCorner(6, 6) = diag(w.integral);
  }
  double rmax = 0;
  for (double r : w.command) rmax = std::max(rmax, r);
  const DareResult lqr = solve_dare(aa, ba, q / rmax, diag(w.command) / rmax, 200, 1e-12);
  d.kx = lqr.k.leftCols(n);
  d.kz = integ ? Eigen::MatrixXd(lqr.k.rightCols(6)) : Eigen::MatrixXd::Zero(6, 6);
  d.lqr_iterations = lqr.iterations;
  d.lqr_residual = lqr.residual;

  // Kalman: P = DARE(Ad', C', W, V), W = q^2 Bd S Bd'; scaled likewise.
  const Eigen::MatrixXd v = diag(w.sensor_noise, true);
  const Eigen::MatrixXd wn = w.ltr_q * w.ltr_q * d.bd * diag(w.input_noise, true) * d.bd.transpose();
  const double vmax = v.diagonal().maxCoeff();
  const DareResult kf = solve_dare(d.ad.transpose(), d.c.transpose(), wn / vmax, v / vmax, 200, 1e-12);
  const Eigen::MatrixXd p = kf.x;  // the prior covariance / vmax
  d.m = p * d.c.transpose() * (d.c * p * d.c.transpose() + v / vmax).inverse();
  d.kalman_iterations = kf.iterations;
  d.kalman_residual = kf.residual;

  const Eigen::VectorXcd ev = closed_loop(d).eigenvalues();
  for (Eigen::Index i = 0; i < ev.size(); ++i) d.max_closed_loop_pole = std::max(d.max_closed_loop_pole, std::abs(ev(i)));
  if (!(d.max_closed_loop_pole < 1.0))
    throw std::runtime_error(fmt::format("feedback design: the closed loop has a pole at |z| = {:.9g} (not stable)",
                                         d.max_closed_loop_pole));
  d.margins = compute_margins(d);
  return d;
}

void compensator_state_space(const LqgDesign& d, Eigen::MatrixXd& ak, Eigen::MatrixXd& bk, Eigen::MatrixXd& ck,
                             Eigen::MatrixXd& dk) {
  const Eigen::Index n = d.ad.rows();
  const bool integ = has_integrator(d.weights);
  const Eigen::Index ni = integ ? 6 : 0;
  const Eigen::MatrixXd imc = Eigen::MatrixXd::Identity(n, n) - d.m * d.c;
  const Eigen::MatrixXd abk = d.ad - d.bd * d.kx;
  ak = Eigen::MatrixXd::Zero(n + ni, n + ni);
  bk = Eigen::MatrixXd::Zero(n + ni, 6);
  ck = Eigen::MatrixXd::Zero(6, n + ni);
  ak.topLeftCorner(n, n) = abk * imc;
  bk.topRows(n) = abk * d.m;
  ck.leftCols(n) = d.kx * imc;
  if (integ) {
    ak.topRightCorner(n, 6) = -d.bd * d.kz;
    ak.bottomRightCorner(6, 6) = Eigen::MatrixXd::Identity(6, 6);
    bk.bottomRows(6) = d.dt * Eigen::MatrixXd::Identity(6, 6);
    ck.rightCols(6) = d.kz;
  }
  dk = d.kx * d.m;
}

namespace {

// Plant x' = pa x + pb v, y = pc x; e = -y; compensator from e.
Eigen::MatrixXd closed_loop_on(const LqgDesign& d, const Eigen::MatrixXd& pa, const Eigen::MatrixXd& pb,
                               const Eigen::MatrixXd& pc) {
  Eigen::MatrixXd ak, bk, ck, dk;
  compensator_state_space(d, ak, bk, ck, dk);
  const Eigen::Index n = pa.rows(), nk = ak.rows();
  Eigen::MatrixXd acl(n + nk, n + nk);
  acl.topLeftCorner(n, n) = pa - pb * dk * pc;
  acl.topRightCorner(n, nk) = pb * ck;
  acl.bottomLeftCorner(nk, n) = -bk * pc;
  acl.bottomRightCorner(nk, nk) = ak;
  return acl;
}

Margins margins_on(const LqgDesign& d, const Eigen::MatrixXd& pa, const Eigen::MatrixXd& pb, const Eigen::MatrixXd& pc,
                   int lines);

}  // namespace

Eigen::MatrixXd closed_loop(const LqgDesign& d) { return closed_loop_on(d, d.ad, d.bd, d.c); }

Margins compute_margins(const LqgDesign& d, int lines) { return margins_on(d, d.ad, d.bd, d.c, lines); }

PlantCheck check_on_plant(const LqgDesign& d, const Eigen::MatrixXd& phi, const Eigen::MatrixXd& gamma,
                          const Eigen::MatrixXd& c, int lines) {
  if (phi.rows() != phi.cols() || gamma.rows() != phi.rows() || gamma.cols() != 6 || c.rows() != 6 ||
      c.cols() != phi.rows())
    throw std::runtime_error(fmt::format("feedback check: plant sizes do not agree (phi {}x{}, gamma {}x{}, c {}x{})",
                                         phi.rows(), phi.cols(), gamma.rows(), gamma.cols(), c.rows(), c.cols()));
  Eigen::MatrixXd pa, pb, pc;
  series_with_filter(phi, gamma, c, d.filter, pa, pb, pc);
  PlantCheck r;
  const Eigen::VectorXcd ev = closed_loop_on(d, pa, pb, pc).eigenvalues();
  for (Eigen::Index i = 0; i < ev.size(); ++i) {
    if (std::abs(ev(i)) > r.max_pole) {
      r.max_pole = std::abs(ev(i));
      r.max_pole_hz = std::abs(std::arg(ev(i))) / (2.0 * std::numbers::pi * d.dt);
    }
  }
  auto least_damped = [&](const Eigen::VectorXcd& poles, double& zeta, double& hz) {
    for (Eigen::Index i = 0; i < poles.size(); ++i) {
      const Cd sp = std::log(poles(i)) / d.dt;
      const double f = std::abs(sp.imag()) / (2.0 * std::numbers::pi);
      if (f < 1.0) continue;
      const double z = -sp.real() / std::abs(sp);
      if (z < zeta) {
        zeta = z;
        hz = f;
      }
    }
  };
  least_damped(ev, r.least_damping, r.least_damped_hz);
  // The plant's own mode nearest that frequency: how much damping the loop took.
  const Eigen::VectorXcd pe = phi.eigenvalues();
  double gap = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < pe.size(); ++i) {
    const Cd sp = std::log(pe(i)) / d.dt;
    const double f = std::abs(sp.imag()) / (2.0 * std::numbers::pi);
    if (f < 1.0 || std::abs(f - r.least_damped_hz) >= gap) continue;
    gap = std::abs(f - r.least_damped_hz);
    r.plant_least_damping = -sp.real() / std::abs(sp);
    r.plant_least_damped_hz = f;
  }
  r.margins = margins_on(d, pa, pb, pc, lines);
  return r;
}

namespace {

Margins margins_on(const LqgDesign& d, const Eigen::MatrixXd& pa, const Eigen::MatrixXd& pb, const Eigen::MatrixXd& pc,
                   int lines) {
  Eigen::MatrixXd ak, bk, ck, dk;
  compensator_state_space(d, ak, bk, ck, dk);
  const Eigen::Index n = d.ad.rows();
  const bool integ = has_integrator(d.weights);
  const Eigen::Index ni = integ ? 6 : 0;
  Eigen::MatrixXd aa = Eigen::MatrixXd::Zero(n + ni, n + ni), ba = Eigen::MatrixXd::Zero(n + ni, 6);
  aa.topLeftCorner(n, n) = d.ad;
  ba.topRows(n) = d.bd;
  Eigen::MatrixXd ka(6, n + ni);
  ka.leftCols(n) = d.kx;
  if (integ) {
    aa.bottomLeftCorner(6, n) = d.dt * d.c;
    aa.bottomRightCorner(6, 6) = Eigen::MatrixXd::Identity(6, 6);
    ka.rightCols(6) = d.kz;
  }
  const Eigen::MatrixXcd eye = Eigen::MatrixXcd::Identity(6, 6);
  Margins mg;
  mg.gain_margin_db.fill(std::numeric_limits<double>::infinity());
  mg.phase_margin_deg.fill(std::numeric_limits<double>::infinity());
  mg.crossover_hz.fill(0.0);
  double worst_st = 0;
  const double f_lo = 0.01, f_hi = 0.5 / d.dt;
  std::array<Cd, 6> prev{};
  double f_prev = 0;
  auto loop_at = [&](double f, Eigen::MatrixXcd& s_in) {
    const Cd z = std::exp(Cd(0.0, 2.0 * std::numbers::pi * f * d.dt));
    const Eigen::MatrixXcd g = pc.cast<Cd>() * resolvent(pa, pb, z);
    const Eigen::MatrixXcd k = ck.cast<Cd>() * resolvent(ak, bk, z) + dk.cast<Cd>();
    s_in = (eye + k * g).inverse();
  };
  for (int l = 0; l < lines; ++l) {
    const double f = f_lo * std::pow(f_hi / f_lo, static_cast<double>(l) / (lines - 1)) * (l == lines - 1 ? 0.999999 : 1.0);
    Eigen::MatrixXcd s;
    loop_at(f, s);
    const Eigen::MatrixXcd t = eye - s;
    const double ss = Eigen::JacobiSVD<Eigen::MatrixXcd>(s).singularValues()(0);
    const double ts = Eigen::JacobiSVD<Eigen::MatrixXcd>(t).singularValues()(0);
    const double st = Eigen::JacobiSVD<Eigen::MatrixXcd>(s - t).singularValues()(0);
    if (ss > mg.peak_sensitivity) {
      mg.peak_sensitivity = ss;
      mg.peak_sensitivity_hz = f;
    }
    mg.peak_complementary = std::max(mg.peak_complementary, ts);
    worst_st = std::max(worst_st, st);
    // LQR loop.
    {
      const Cd z = std::exp(Cd(0.0, 2.0 * std::numbers::pi * f * d.dt));
      const Eigen::MatrixXcd lq = ka.cast<Cd>() * resolvent(aa, ba, z);
      const double sl = Eigen::JacobiSVD<Eigen::MatrixXcd>((eye + lq).inverse()).singularValues()(0);
      mg.lqr_peak_sensitivity = std::max(mg.lqr_peak_sensitivity, sl);
    }
    for (int i = 0; i < 6; ++i) {
      const Cd li = 1.0 / s(i, i) - 1.0;
      if (l > 0) {
        const Cd lp = prev[static_cast<std::size_t>(i)];
        // Gain crossover |l| = 1, by interpolation of log|l| in log f.
        if ((std::abs(lp) - 1.0) * (std::abs(li) - 1.0) <= 0.0 && std::abs(lp) != std::abs(li)) {
          const double a = std::log(std::abs(lp)), b = std::log(std::abs(li));
          const double u = a / (a - b);
          const Cd lc = lp + u * (li - lp);
          const double pm = 180.0 + std::arg(lc) * 180.0 / std::numbers::pi;
          const double pmw = pm > 180.0 ? pm - 360.0 : pm;
          mg.phase_margin_deg[static_cast<std::size_t>(i)] = std::min(mg.phase_margin_deg[static_cast<std::size_t>(i)], pmw);
          if (mg.crossover_hz[static_cast<std::size_t>(i)] == 0.0)  // the first: the loop's bandwidth
            mg.crossover_hz[static_cast<std::size_t>(i)] = std::exp(std::log(f_prev) + u * (std::log(f) - std::log(f_prev)));
        }
        // Phase crossover: the locus crosses the negative real axis.
        if (lp.imag() * li.imag() <= 0.0 && lp.imag() != li.imag()) {
          const double u = lp.imag() / (lp.imag() - li.imag());
          const double re = lp.real() + u * (li.real() - lp.real());
          if (re < 0.0) {
            const double gm = -20.0 * std::log10(-re);
            mg.gain_margin_db[static_cast<std::size_t>(i)] = std::min(mg.gain_margin_db[static_cast<std::size_t>(i)], gm);
          }
        }
      }
      prev[static_cast<std::size_t>(i)] = li;
    }
    f_prev = f;
  }
  mg.disk_alpha = 2.0 / worst_st;
  const double h = mg.disk_alpha / 2.0;
  mg.disk_gain_margin_db = h < 1.0 ? 20.0 * std::log10((1.0 + h) / (1.0 - h)) : std::numeric_limits<double>::infinity();
  mg.disk_phase_margin_deg = 2.0 * std::atan(h) * 180.0 / std::numbers::pi;
  Eigen::MatrixXcd s1;
  loop_at(1.0, s1);
  for (int i = 0; i < 6; ++i) mg.sensitivity_1hz[static_cast<std::size_t>(i)] = std::abs(s1(i, i));
  return mg;
}

}  // namespace

FeedbackMatrices feedback_gains(const LqgDesign& d) {
  FeedbackMatrices g;
  g.dt = d.dt;
  g.ad = d.ad;
  g.bd = d.bd;
  g.c = d.c;
  g.kx = d.kx;
  g.kz = d.kz;
  g.m = d.m;
  g.filter = d.filter;
  g.limit = d.weights.limit;
  return g;
}

void add_feedback(formats::ControllerFile& file, const LqgDesign& d) {
  using formats::array6;
  using formats::Json;
  using formats::number;
  const LqgWeights& w = d.weights;
  const Margins& m = d.margins;
  file.feedback = feedback_gains(d);
  file.feedback_design = {
      {"description",
       "LQG/LTR on the Cartesian tracking error e = x_target - x_meas (services/marths/design/lqg.hpp): xh = xi + M (e "
       "- C xi); v = sat(Kx xh + Kz z); xi' = Ad xh - Bd v; z' = z + dt e (frozen at the limit); u = v, or with a "
       "roll-off (Af..Df) u = Cf xf + Df v, xf' = Af xf + Bf v; x_cmd = feedforward + u"},
      {"control_rate_hz", number(1.0 / d.dt)},
      {"states", d.ad.rows()},
      {"integrator", has_integrator(w)},
      {"weights",
       {{"error", array6(w.error)},
        {"integral", array6(w.integral)},
        {"command", array6(w.command)},
        {"sensor_noise", array6(w.sensor_noise)},
        {"input_noise", array6(w.input_noise)},
        {"ltr_q", number(w.ltr_q)},
        {"limit", array6(w.limit)},
        {"rolloff_hz", array6(w.rolloff_hz)}}},
      {"riccati",
       {{"lqr_iterations", d.lqr_iterations},
        {"lqr_residual", number(d.lqr_residual)},
        {"kalman_iterations", d.kalman_iterations},
        {"kalman_residual", number(d.kalman_residual)},
        {"max_closed_loop_pole", number(d.max_closed_loop_pole)}}}};
  file.margins = {
      {"what",
       "loop broken at the plant input (the Cartesian command), from a sweep 0.01 Hz to Nyquist; per channel: loop at "
       "a time, the others closed (l_i = 1/S_ii - 1); disk: balanced MIMO disk margin, all inputs at once; null: "
       "infinite"},
      {"gain_margin_db", array6(m.gain_margin_db)},
      {"phase_margin_deg", array6(m.phase_margin_deg)},
      {"crossover_hz", array6(m.crossover_hz)},
      {"disk_alpha", number(m.disk_alpha)},
      {"disk_gain_margin_db", number(m.disk_gain_margin_db)},
      {"disk_phase_margin_deg", number(m.disk_phase_margin_deg)},
      {"peak_sensitivity", number(m.peak_sensitivity)},
      {"peak_sensitivity_hz", number(m.peak_sensitivity_hz)},
      {"peak_complementary", number(m.peak_complementary)},
      {"lqr_peak_sensitivity", number(m.lqr_peak_sensitivity)},
      {"sensitivity_1hz", array6(m.sensitivity_1hz)}};
}

}  // namespace marths::design
