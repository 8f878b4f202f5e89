#include "services/sysid/fit.hpp"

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
// factor parameters: pairs (ζ, ω) of s² + 2ζω s + ω², and a last c of s + c.
Eigen::VectorXd expand(const std::vector<double>& p, int n) {
  Eigen::VectorXd poly = Eigen::VectorXd::Ones(1);
  auto times = [&](const Eigen::VectorXd& f) {
    Eigen::VectorXd r = Eigen::VectorXd::Zero(poly.size() + f.size() - 1);
    for (Eigen::Index a = 0; a < poly.size(); ++a)
      for (Eigen::Index b = 0; b < f.size(); ++b) r(a + b) += poly(a) * f(b);
    poly = r;
  };
  for (int q = 0; q + 1 < n; q += 2) {
    times((Eigen::VectorXd(3) << p[q + 1] * p[q + 1], 2.0 * p[q] * p[q + 1], 1.0).finished());
  }
  if (n % 2 == 1) times((Eigen::VectorXd(2) << p[n - 1], 1.0).finished());
  return poly;
}

// The factor parameters of a monic polynomial's roots, unstable roots
// reflected into the left half plane (the fit starts stable).
std::vector<double> factors_from_roots(Eigen::VectorXcd roots, int n) {
  std::vector<cd> complex_roots;
  std::vector<double> real_roots;
  for (Eigen::Index k = 0; k < roots.size(); ++k) {
    cd r = roots(k);
    if (r.real() > 0.0) r = {-r.real(), r.imag()};
    if (r.real() > -1e-6) r = {-1e-6, r.imag()};
    if (std::abs(r.imag()) > 1e-9 * std::max(1.0, std::abs(r))) {
      if (r.imag() > 0.0) complex_roots.push_back(r);
    } else {
      real_roots.push_back(r.real());
    }
  }
  std::sort(real_roots.begin(), real_roots.end());
  std::vector<double> p;
  for (const cd& r : complex_roots) {
    p.push_back(-r.real() / std::abs(r));
    p.push_back(std::abs(r));
  }
  std::size_t k = 0;
  for (; k + 1 < real_roots.size() && static_cast<int>(p.size()) + 2 <= n - n % 2; k += 2) {
    const double w = std::sqrt(real_roots[k] * real_roots[k + 1]);
    p.push_back(-(real_roots[k] + real_roots[k + 1]) / (2.0 * w));
    p.push_back(w);
  }
  if (n % 2 == 1) p.push_back(k < real_roots.size() ? -real_roots[k++] : 1.0);
  // A count mismatch (a complex pair where the odd factor sits) is filled
  // with a neutral guess.
  while (static_cast<int>(p.size()) < n) p.insert(p.begin() + (p.size() / 2) * 2, {1.0, 1.0});
  p.resize(static_cast<std::size_t>(n));
  return p;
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
  int n, m;
  const Eigen::VectorXd* scale;  // per input: in_scale_j / out_scale_i

  template <typename T>
  bool operator()(T const* const* params, T* residuals) const {
    const T* p = params[0];
    const T* num = params[1];
    const double w = line->w;
    T dr(1.0), di(0.0);
    for (int q = 0; q + 1 < n; q += 2) {
      const T fr = p[q + 1] * p[q + 1] - T(w * w);
      const T fi = T(2.0) * p[q] * p[q + 1] * w;
      const T r = dr * fr - di * fi;
      di = dr * fi + di * fr;
      dr = r;
    }
    if (n % 2 == 1) {
      const T fr = p[n - 1];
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
      prev = expand(std::vector<double>(static_cast<std::size_t>(n), 1.0), n);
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
    std::vector<double> fac = factors_from_roots(roots_of_monic(den), n);
    ceres::Problem problem;
    std::vector<double> numv(static_cast<std::size_t>(m * n));
    for (const Line& ln : lines) {
      auto* cost = new ceres::DynamicAutoDiffCostFunction<RowResidual, 8>(
          new RowResidual{&ln, n, static_cast<int>(m), &scale});
      cost->AddParameterBlock(n);
      cost->AddParameterBlock(static_cast<int>(m * n));
      cost->SetNumResiduals(static_cast<int>(2 * m));
      problem.AddResidualBlock(cost, nullptr, fac.data(), numv.data());
    }
    // Poles below half the lowest line are not identifiable, nor are modes
    // damped less than min_damping (they would be pole-zero artefacts of a
    // noisy line): bound ω, ζ and c so that the model is well posed for a
    // controller design. Start inside the bounds.
    const double w_min = 0.5 * 2.0 * std::numbers::pi * o.f_min / w0;
    for (int q = 0; q + 1 < n; q += 2) {
      fac[q] = std::clamp(fac[q], o.min_damping, 50.0);
      fac[q + 1] = std::clamp(fac[q + 1], w_min, 100.0);
      problem.SetParameterLowerBound(fac.data(), q, o.min_damping);
      problem.SetParameterUpperBound(fac.data(), q, 50.0);
      problem.SetParameterLowerBound(fac.data(), q + 1, w_min);
      problem.SetParameterUpperBound(fac.data(), q + 1, 100.0);
    }
    if (n % 2 == 1) {
      fac[n - 1] = std::clamp(fac[n - 1], w_min, 100.0);
      problem.SetParameterLowerBound(fac.data(), n - 1, w_min);
      problem.SetParameterUpperBound(fac.data(), n - 1, 100.0);
    }
    {
      const Eigen::MatrixXd num = solve_numerators(lines, expand(fac, n), n, static_cast<int>(m), scale);
      for (Eigen::Index j = 0; j < m; ++j)
        for (int k = 0; k < n; ++k) numv[static_cast<std::size_t>(j * n + k)] = num(j, k);
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = o.max_iterations;
    so.function_tolerance = 1e-12;
    so.parameter_tolerance = 1e-12;
    so.gradient_tolerance = 1e-14;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);

    RowModel r;
    r.iterations = static_cast<int>(summary.iterations.size());
    r.initial_cost = summary.initial_cost;
    r.final_cost = summary.final_cost;
    // Back to physical s = ω0 s': D(s) = ω0^n D'(s/ω0), N(s) = ω0^n N'(s/ω0).
    const Eigen::VectorXd dn = expand(fac, n);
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
