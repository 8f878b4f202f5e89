#include "services/marths/sysid/fit.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <ceres/ceres.h>
#include <fmt/format.h>

namespace marths::sysid {
namespace {

using cd = std::complex<double>;

// Polynomial (ascending coefficients) at s.
cd polyval(const Eigen::VectorXd& c, cd s) {
  cd v = 0.0;
  for (Eigen::Index k = c.size() - 1; k >= 0; --k) v = v * s + c(k);
  return v;
}

// Monic polynomial of order n (ascending, n + 1 coefficients) from the
// factor parameters: nq pairs (ζ, ω) of s² + 2ζω s + ω², then n − 2 nq
// values c of s + c.
Eigen::VectorXd expand(const std::vector<double>& p, int nq, int n) {
  Eigen::VectorXd poly = Eigen::VectorXd::Ones(1);
  auto times = [&](const Eigen::VectorXd& f) {
    Eigen::VectorXd r = Eigen::VectorXd::Zero(poly.size() + f.size() - 1);
    for (Eigen::Index a = 0; a < poly.size(); ++a)
      for (Eigen::Index b = 0; b < f.size(); ++b) r(a + b) += poly(a) * f(b);
    poly = r;
  };
  for (int q = 0; q < nq; ++q) {
    times((Eigen::VectorXd(3) << p[2 * q + 1] * p[2 * q + 1], 2.0 * p[2 * q] * p[2 * q + 1], 1.0).finished());
  }
  for (int k = 2 * nq; k < n; ++k) times((Eigen::VectorXd(2) << p[k], 1.0).finished());
  return poly;
}

// The factor parameters of a polynomial's roots: complex pairs as (ζ, ω),
// real roots as c; unstable roots reflected into the left half plane (the
// fit starts stable). Returns the number of quadratic factors in nq.
std::vector<double> factors_from_roots(const Eigen::VectorXcd& roots, int& nq) {
  std::vector<double> quad, real;
  for (Eigen::Index k = 0; k < roots.size(); ++k) {
    cd r = roots(k);
    if (r.real() > 0.0) r = {-r.real(), r.imag()};
    if (std::abs(r.imag()) > 1e-9 * std::max(1.0, std::abs(r))) {
      if (r.imag() > 0.0) {
        quad.push_back(-r.real() / std::abs(r));
        quad.push_back(std::abs(r));
      }
    } else {
      real.push_back(-r.real());
    }
  }
  nq = static_cast<int>(quad.size() / 2);
  quad.insert(quad.end(), real.begin(), real.end());
  return quad;
}

// Start values with nq quadratic factors: the SK complex pairs first (the
// largest first), then neighbouring real roots paired (ζ = 1 from two
// equal ones, else their geometric mean); extra pairs become two real
// poles at |r|; the rest real poles.
std::vector<double> start_factors(const Eigen::VectorXcd& roots, int nq, int n) {
  int have = 0;
  std::vector<double> f = factors_from_roots(roots, have);
  std::vector<std::pair<double, double>> quads;
  for (int q = 0; q < have; ++q) quads.emplace_back(f[2 * q], f[2 * q + 1]);
  std::vector<double> reals(f.begin() + 2 * have, f.end());
  std::sort(quads.begin(), quads.end(), [](auto& a, auto& b) { return a.second > b.second; });
  while (static_cast<int>(quads.size()) > nq) {
    reals.push_back(quads.back().second);
    reals.push_back(quads.back().second);
    quads.pop_back();
  }
  std::sort(reals.begin(), reals.end());
  while (static_cast<int>(quads.size()) < nq && reals.size() >= 2) {
    const double a = reals[reals.size() - 1], b = reals[reals.size() - 2];
    const double w = std::sqrt(std::max(a * b, 1e-12));
    quads.emplace_back(std::min(1.0, (a + b) / (2.0 * w)), w);
    reals.resize(reals.size() - 2);
  }
  std::vector<double> out;
  for (auto& q : quads) {
    out.push_back(q.first);
    out.push_back(q.second);
  }
  out.insert(out.end(), reals.begin(), reals.end());
  out.resize(static_cast<std::size_t>(n), 1.0);
  return out;
}

Eigen::VectorXcd roots_of_monic(const Eigen::VectorXd& poly) {
  const auto n = poly.size() - 1;
  Eigen::MatrixXd comp = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index k = 0; k < n; ++k) comp(0, k) = -poly(n - 1 - k) / poly(n);
  for (Eigen::Index k = 1; k < n; ++k) comp(k, k - 1) = 1.0;
  return Eigen::EigenSolver<Eigen::MatrixXd>(comp, false).eigenvalues();
}

struct Line {
  double w = 0.0;            // normalised angular frequency ω / ω0
  double weight = 0.0;       // sqrt of the coherence weight
  Eigen::VectorXcd h;        // the row's m entries
};

// The row's complex error at one line, residuals 2m: weight · scale_j ·
// (N_j(jω)/D(jω) − H_j), real and imaginary parts.
struct RowResidual {
  const Line* line;
  int n, nq, m;
  const Eigen::VectorXd* scale;  // per input: in_scale_j / out_scale_i

  template <typename T>
  bool operator()(T const* const* params, T* residuals) const {
    const T* p = params[0];
    const T* num = params[1];
    const double w = line->w;
    T dr(1.0), di(0.0);
    for (int q = 0; q < nq; ++q) {
      const T fr = p[2 * q + 1] * p[2 * q + 1] - T(w * w);
      const T fi = T(2.0) * p[2 * q] * p[2 * q + 1] * w;
      const T r = dr * fr - di * fi;
      di = dr * fi + di * fr;
      dr = r;
    }
    for (int k = 2 * nq; k < n; ++k) {
      const T fr = p[k];
      const T fi(w);
      const T r = dr * fr - di * fi;
      di = dr * fi + di * fr;
      dr = r;
    }
    const T dd = dr * dr + di * di;
    for (int j = 0; j < m; ++j) {
      T nr(0.0), ni(0.0);
      double wk = 1.0;
      for (int k = 0; k < n; ++k) {
        // (jω)^k: 1, j, −1, −j, ...
        const T c = num[j * n + k] * wk;
        switch (k % 4) {
          case 0: nr += c; break;
          case 1: ni += c; break;
          case 2: nr -= c; break;
          default: ni -= c; break;
        }
        wk *= w;
      }
      const T hr = (nr * dr + ni * di) / dd;
      const T hi = (ni * dr - nr * di) / dd;
      const double s = line->weight * (*scale)(j);
      residuals[2 * j] = s * (hr - line->h(j).real());
      residuals[2 * j + 1] = s * (hi - line->h(j).imag());
    }
    return true;
  }
};

// Linear least squares for the numerators given D (normalised s).
Eigen::MatrixXd solve_numerators(const std::vector<Line>& lines, const Eigen::VectorXd& den, int n, int m,
                                 const Eigen::VectorXd& scale) {
  Eigen::MatrixXd num(m, n);
  for (int j = 0; j < m; ++j) {
    Eigen::MatrixXd a(2 * lines.size(), n);
    Eigen::VectorXd b(2 * lines.size());
    for (std::size_t l = 0; l < lines.size(); ++l) {
      const cd s(0.0, lines[l].w);
      const cd d = polyval(den, s);
      const double g = lines[l].weight * scale(j);
      cd sk = 1.0;
      for (int k = 0; k < n; ++k) {
        const cd v = g * sk / d;
        a(2 * l, k) = v.real();
        a(2 * l + 1, k) = v.imag();
        sk *= s;
      }
      b(2 * l) = g * lines[l].h(j).real();
      b(2 * l + 1) = g * lines[l].h(j).imag();
    }
    num.row(j) = a.colPivHouseholderQr().solve(b).transpose();
  }
  return num;
}

}  // namespace

std::complex<double> MimoModel::entry(int i, int j, double f_hz) const {
  const RowModel& r = rows.at(static_cast<std::size_t>(i));
  const cd s(0.0, 2.0 * std::numbers::pi * f_hz);
  Eigen::VectorXd den(r.den.size() + 1);
  den << r.den, 1.0;
  return polyval(r.num.row(j).transpose(), s) / polyval(den, s);
}

Eigen::MatrixXcd MimoModel::eval(double f_hz) const {
  Eigen::MatrixXcd h(static_cast<Eigen::Index>(rows.size()), inputs);
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int j = 0; j < inputs; ++j) h(static_cast<Eigen::Index>(i), j) = entry(static_cast<int>(i), j, f_hz);
  return h;
}

StateSpace MimoModel::realize() const {
  Eigen::Index total = 0;
  for (const RowModel& r : rows) total += r.den.size();
  StateSpace ss;
  const auto p = static_cast<Eigen::Index>(rows.size());
  ss.a = Eigen::MatrixXd::Zero(total, total);
  ss.b = Eigen::MatrixXd::Zero(total, inputs);
  ss.c = Eigen::MatrixXd::Zero(p, total);
  ss.d = Eigen::MatrixXd::Zero(p, inputs);
  Eigen::Index o = 0;
  for (Eigen::Index i = 0; i < p; ++i) {
    const RowModel& r = rows[static_cast<std::size_t>(i)];
    const Eigen::Index n = r.den.size();
    // Observable canonical form: x1' = −d_{n−1} x1 + x2 + b1 u, ...,
    // xn' = −d_0 x1 + bn u, y = x1, with b_k the coefficient of s^(n−k).
    for (Eigen::Index k = 0; k < n; ++k) {
      ss.a(o + k, o) = -r.den(n - 1 - k);
      if (k + 1 < n) ss.a(o + k, o + k + 1) = 1.0;
      for (int j = 0; j < inputs; ++j) ss.b(o + k, j) = r.num(j, n - 1 - k);
    }
    ss.c(i, o) = 1.0;
    o += n;
  }
  return ss;
}

MimoModel fit_mimo(const std::vector<double>& f, const std::vector<Eigen::MatrixXcd>& h,
                   const std::vector<Eigen::VectorXd>& coherence, const FitOptions& o) {
  if (f.size() != h.size() || f.size() != coherence.size()) {
    throw std::invalid_argument(fmt::format("fit_mimo: {} frequencies, {} responses, {} coherences", f.size(), h.size(),
                                            coherence.size()));
  }
  if (f.empty()) throw std::invalid_argument("fit_mimo: no frequency lines");
  const auto p = h[0].rows();
  const auto m = h[0].cols();
  const int n = o.order;
  if (n < 1) throw std::invalid_argument(fmt::format("fit_mimo: order {} must be >= 1", n));
  if (o.in_scale.size() != m || o.out_scale.size() != p) {
    throw std::invalid_argument(fmt::format("fit_mimo: scales of size {} and {} for a {} x {} response",
                                            o.in_scale.size(), o.out_scale.size(), p, m));
  }
  const double w0 = 2.0 * std::numbers::pi * o.f_max;
  MimoModel model;
  model.inputs = static_cast<int>(m);
  for (Eigen::Index i = 0; i < p; ++i) {
    std::vector<Line> lines;
    for (std::size_t l = 0; l < f.size(); ++l) {
      if (f[l] < o.f_min || f[l] > o.f_max || f[l] <= 0.0) continue;
      const double g = coherence[l](i);
      if (!std::isfinite(g) || !h[l].row(i).allFinite()) continue;
      const double gc = std::clamp(g, 0.0, 1.0);
      const double wt = std::min(o.max_weight, gc / std::max(1.0 - gc, 1.0 / o.max_weight));
      if (wt <= 0.0) continue;
      lines.push_back({2.0 * std::numbers::pi * f[l] / w0, std::sqrt(wt), h[l].row(i).transpose()});
    }
    const auto n_params = static_cast<std::size_t>(n) * static_cast<std::size_t>(m + 1);
    if (2 * lines.size() * static_cast<std::size_t>(m) < n_params) {
      throw std::invalid_argument(fmt::format("fit_mimo: output {} has {} usable lines in {:g}-{:g} Hz, too few for "
                                              "order {}", i, lines.size(), o.f_min, o.f_max, n));
    }
    Eigen::VectorXd scale(m);
    for (Eigen::Index j = 0; j < m; ++j) scale(j) = o.in_scale(j) / o.out_scale(i);

    // Sanathanan–Koerner: min Σ |N_j − H_j D|² / |D_prev|², D monic.
    Eigen::VectorXd den = Eigen::VectorXd::Zero(n + 1);
    den(n) = 1.0;
    den(0) = 1.0;
    {
      Eigen::VectorXd prev = den;
      // A neutral start: all poles near the band edge.
      prev = expand(std::vector<double>(static_cast<std::size_t>(n), 1.0), 0, n);
      for (int it = 0; it < o.sk_iterations; ++it) {
        const Eigen::Index unknowns = n + m * n;
        Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * static_cast<Eigen::Index>(lines.size()) * m, unknowns);
        Eigen::VectorXd b(a.rows());
        Eigen::Index row = 0;
        for (const Line& ln : lines) {
          const cd s(0.0, ln.w);
          const cd dp = polyval(prev, s);
          for (Eigen::Index j = 0; j < m; ++j) {
            const double g = ln.weight * scale(j);
            cd sk = 1.0;
            for (int k = 0; k < n; ++k) {
              const cd vd = -g * ln.h(j) * sk / dp;
              const cd vn = g * sk / dp;
              a(row, k) = vd.real();
              a(row + 1, k) = vd.imag();
              a(row, n + j * n + k) = vn.real();
              a(row + 1, n + j * n + k) = vn.imag();
              sk *= s;
            }
            const cd rhs = g * ln.h(j) * sk / dp;  // sk = s^n
            b(row) = rhs.real();
            b(row + 1) = rhs.imag();
            row += 2;
          }
        }
        const Eigen::VectorXd x = a.colPivHouseholderQr().solve(b);
        den.head(n) = x.head(n);
        den(n) = 1.0;
        prev = den;
      }
    }
    // Every split of the n poles into complex pairs and real poles is
    // tried from the SK roots (a pair cannot split into two real poles
    // during the fit, nor two real poles merge into a pair); the lowest
    // cost wins.
    const Eigen::VectorXcd sk_roots = roots_of_monic(den);
    const double w_min = 2.0 * std::numbers::pi * o.f_min / w0;
    struct Trial {
      int nq = 0;
      std::vector<double> fac, numv;
      ceres::Solver::Summary summary;
    };
    Trial best;
    bool have_best = false;
    for (int nq = 0; 2 * nq <= n; ++nq) {
      Trial tr;
      tr.nq = nq;
      tr.fac = start_factors(sk_roots, nq, n);
      tr.numv.assign(static_cast<std::size_t>(m * n), 0.0);
      ceres::Problem problem;
      for (const Line& ln : lines) {
        auto* cost = new ceres::DynamicAutoDiffCostFunction<RowResidual, 8>(
            new RowResidual{&ln, n, nq, static_cast<int>(m), &scale});
        cost->AddParameterBlock(n);
        cost->AddParameterBlock(static_cast<int>(m * n));
        cost->SetNumResiduals(static_cast<int>(2 * m));
        problem.AddResidualBlock(cost, nullptr, tr.fac.data(), tr.numv.data());
      }
      // Poles below the lowest line are not identifiable, nor are modes
      // damped less than min_damping (they would be pole-zero artefacts of
      // noisy lines): bound ω, ζ (up to 1: distinct real poles are the
      // linear factors) and c, so that the model is well posed for a
      // controller design. Start inside the bounds.
      auto bound = [&](int k, double lo, double hi) {
        tr.fac[static_cast<std::size_t>(k)] = std::clamp(tr.fac[static_cast<std::size_t>(k)], lo, hi);
        problem.SetParameterLowerBound(tr.fac.data(), k, lo);
        problem.SetParameterUpperBound(tr.fac.data(), k, hi);
      };
      for (int q = 0; q < nq; ++q) {
        bound(2 * q, o.min_damping, 1.0);
        bound(2 * q + 1, w_min, 100.0);
      }
      for (int k = 2 * nq; k < n; ++k) bound(k, w_min, 100.0);
      const Eigen::MatrixXd num = solve_numerators(lines, expand(tr.fac, nq, n), n, static_cast<int>(m), scale);
      for (Eigen::Index j = 0; j < m; ++j)
        for (int k = 0; k < n; ++k) tr.numv[static_cast<std::size_t>(j * n + k)] = num(j, k);
      ceres::Solver::Options so;
      so.linear_solver_type = ceres::DENSE_QR;
      so.max_num_iterations = o.max_iterations;
      so.function_tolerance = 1e-12;
      so.parameter_tolerance = 1e-12;
      so.gradient_tolerance = 1e-14;
      ceres::Solve(so, &problem, &tr.summary);
      if (!have_best || tr.summary.final_cost < best.summary.final_cost) {
        best = std::move(tr);
        have_best = true;
      }
    }
    const int nq = best.nq;
    const std::vector<double>& fac = best.fac;
    const std::vector<double>& numv = best.numv;
    const ceres::Solver::Summary& summary = best.summary;

    RowModel r;
    r.iterations = static_cast<int>(summary.iterations.size());
    r.initial_cost = summary.initial_cost;
    r.final_cost = summary.final_cost;
    // Back to physical s = ω0 s': D(s) = ω0^n D'(s/ω0), N(s) = ω0^n N'(s/ω0).
    const Eigen::VectorXd dn = expand(fac, nq, n);
    r.den.resize(n);
    for (int k = 0; k < n; ++k) r.den(k) = dn(k) * std::pow(w0, n - k);
    r.num.resize(m, n);
    for (Eigen::Index j = 0; j < m; ++j)
      for (int k = 0; k < n; ++k) r.num(j, k) = numv[static_cast<std::size_t>(j * n + k)] * std::pow(w0, n - k);
    r.poles = roots_of_monic(dn) * w0;
    model.rows.push_back(std::move(r));
  }
  return model;
}

}  // namespace marths::sysid
