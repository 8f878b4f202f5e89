#include "services/controller/feedback.hpp"

#include <cmath>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "common/formats/controller_file.hpp"


namespace marths::controller {
namespace {

std::vector<double> row_major(const Eigen::MatrixXd& m) {
  std::vector<double> v(static_cast<std::size_t>(m.rows() * m.cols()));
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) v[static_cast<std::size_t>(i * m.cols() + j)] = m(i, j);
  return v;
}

}  // namespace

Feedback::Feedback(const formats::FeedbackGains& m, double control_dt) {
  const Eigen::Index n = m.ad.rows();
  if (n < 1 || m.ad.cols() != n || m.bd.rows() != n || m.bd.cols() != 6 || m.c.rows() != 6 || m.c.cols() != n ||
      m.m.rows() != n || m.m.cols() != 6 || m.kx.rows() != 6 || m.kx.cols() != n || m.kz.rows() != 6 || m.kz.cols() != 6)
    throw std::runtime_error(fmt::format("feedback: matrix sizes do not agree ({} states)", n));
  // No roll-off: all four empty, or Df = I with no states (read_feedback).
  const Eigen::Index nf = m.filter.af.rows();
  const bool no_filter = nf == 0 && (m.filter.df.size() == 0 || m.filter.df.isIdentity(0.0));
  if (!no_filter && (m.filter.af.cols() != nf || m.filter.bf.rows() != nf || m.filter.bf.cols() != 6 || m.filter.cf.rows() != 6 ||
      m.filter.cf.cols() != nf || m.filter.df.rows() != 6 || m.filter.df.cols() != 6))
    throw std::runtime_error(fmt::format("feedback: roll-off matrix sizes do not agree ({} states)", nf));
  if (std::abs(m.dt - control_dt) > 1e-9 * control_dt)
    throw std::runtime_error(fmt::format("feedback: designed for a control period of {:.9g} s ({:.6g} Hz), the test "
                                         "runs at {:.9g} s ({:.6g} Hz): design it again at rates.control",
                                         m.dt, 1.0 / m.dt, control_dt, 1.0 / control_dt));
  n_ = static_cast<int>(n);
  dt_ = m.dt;
  ad_ = row_major(m.ad);
  bd_ = row_major(m.bd);
  c_ = row_major(m.c);
  m_ = row_major(m.m);
  kx_ = row_major(m.kx);
  kz_ = row_major(m.kz);
  if (!no_filter) {
    nf_ = static_cast<int>(nf);
    af_ = row_major(m.filter.af);
    bf_ = row_major(m.filter.bf);
    cf_ = row_major(m.filter.cf);
    df_ = row_major(m.filter.df);
  }
  xf_.assign(static_cast<std::size_t>(nf), 0.0);
  xf_next_.assign(static_cast<std::size_t>(nf), 0.0);
  xi_.assign(static_cast<std::size_t>(n), 0.0);
  xh_.assign(static_cast<std::size_t>(n), 0.0);
  for (int i = 0; i < 6; ++i) limit_[static_cast<std::size_t>(i)] = m.limit[static_cast<std::size_t>(i)];
}

Feedback::Feedback(Feedback&& o) noexcept
    : n_(o.n_), nf_(o.nf_), dt_(o.dt_),
      ad_(std::move(o.ad_)), bd_(std::move(o.bd_)), c_(std::move(o.c_)), m_(std::move(o.m_)),
      kx_(std::move(o.kx_)), kz_(std::move(o.kz_)),
      af_(std::move(o.af_)), bf_(std::move(o.bf_)), cf_(std::move(o.cf_)), df_(std::move(o.df_)),
      xi_(std::move(o.xi_)), xh_(std::move(o.xh_)), xf_(std::move(o.xf_)), xf_next_(std::move(o.xf_next_)),
      z_(o.z_), limit_(o.limit_), limited_ticks_(o.limited_ticks_.load(std::memory_order_relaxed)) {
  o.n_ = 0;  // the moved-from block is inactive
  o.nf_ = 0;
}

void Feedback::reset() noexcept {
  for (double& x : xi_) x = 0.0;
  for (double& x : xh_) x = 0.0;
  for (double& x : xf_) x = 0.0;
  z_.fill(0.0);
}

void Feedback::update(const Vec6& e, Vec6& u, double gain, double authority) noexcept {
  if (n_ == 0) {
    u.fill(0.0);
    return;
  }
  const std::size_t n = static_cast<std::size_t>(n_);
  // innovation e - C xi
  Vec6 innov{};
  for (std::size_t i = 0; i < 6; ++i) {
    double s = 0.0;
    const double* c = &c_[i * n];
    for (std::size_t j = 0; j < n; ++j) s += c[j] * xi_[j];
    innov[i] = e[i] - s;
  }
  for (std::size_t j = 0; j < n; ++j) {
    double s = xi_[j];
    const double* m = &m_[j * 6];
    for (std::size_t i = 0; i < 6; ++i) s += m[i] * innov[i];
    xh_[j] = s;
  }
  bool limited = false;
  for (std::size_t i = 0; i < 6; ++i) {
    double s = 0.0;
    const double* k = &kx_[i * n];
    for (std::size_t j = 0; j < n; ++j) s += k[j] * xh_[j];
    const double* kz = &kz_[i * 6];
    for (std::size_t j = 0; j < 6; ++j) s += kz[j] * z_[j];
    s *= gain;
    const double lim = authority * limit_[i];
    if (s > lim || s < -lim) {
      s = s > lim ? lim : -lim;
      limited = true;
    }
    // A non-finite u (it cannot come from finite inputs and a finite
    // design) stays non-finite: the node's checks after it trip on it.
    u[i] = s;
  }
  for (std::size_t j = 0; j < n; ++j) {
    double s = 0.0;
    const double* a = &ad_[j * n];
    for (std::size_t k = 0; k < n; ++k) s += a[k] * xh_[k];
    const double* b = &bd_[j * 6];
    for (std::size_t i = 0; i < 6; ++i) s -= b[i] * u[i];
    xi_[j] = s;
  }
  // Integrate only while nothing is at its limit: Kz couples the DOFs, so
  // one saturated DOF could wind the others' integrals up.
  if (!limited && gain > 0.0) {
    for (std::size_t i = 0; i < 6; ++i) z_[i] += dt_ * e[i];
  } else if (limited) {
    limited_ticks_.fetch_add(1, std::memory_order_relaxed);
  }
  if (df_.empty()) return;  // a block without the roll-off matrices: u = v
  // The roll-off: u = Cf xf + Df v, xf = Af xf + Bf v (v is u so far).
  const std::size_t nf = static_cast<std::size_t>(nf_);
  const Vec6 v = u;
  for (std::size_t i = 0; i < 6; ++i) {
    double s = 0.0;
    const double* c = &cf_[i * nf];
    for (std::size_t j = 0; j < nf; ++j) s += c[j] * xf_[j];
    const double* dv = &df_[i * 6];
    for (std::size_t j = 0; j < 6; ++j) s += dv[j] * v[j];
    u[i] = s;
  }
  for (std::size_t j = 0; j < nf; ++j) {
    double s = 0.0;
    const double* a = &af_[j * nf];
    for (std::size_t k = 0; k < nf; ++k) s += a[k] * xf_[k];
    const double* b = &bf_[j * 6];
    for (std::size_t i = 0; i < 6; ++i) s += b[i] * v[i];
    xf_next_[j] = s;
  }
  for (std::size_t j = 0; j < nf; ++j) xf_[j] = xf_next_[j];
}

Feedback make_feedback(const std::string& mode, const std::filesystem::path& model, double control_dt) {
  if (mode != "ff+fb" && mode != "ff+fb+adaptive") return Feedback();
  if (model.empty())
    throw std::runtime_error(fmt::format("controller.compensation {} needs controller.model (marths design --weights)", mode));
  const formats::FeedbackGains gains = formats::read_feedback(model);
  try {
    return Feedback(gains, control_dt);
  } catch (const std::runtime_error& e) {
    // The block says what is wrong; the operator needs to know in which file.
    throw std::runtime_error(fmt::format("{}: {}", model.string(), e.what()));
  }
}

}  // namespace marths::controller
