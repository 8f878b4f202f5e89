#include "services/numsub/nonlinear_elements.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace marths::numsub {

namespace {

std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

void require(bool ok, const char* who, const char* field, double v, const char* rule) {
  if (!ok) {
    throw std::invalid_argument(std::string(who) + ": " + field + " = " + num(v) + ", " + rule);
  }
}

void check_pair(const char* who, const DofPair& d) {
  if (d.i < 0) throw std::invalid_argument(std::string(who) + ": dofs.i = " + std::to_string(d.i));
  if (d.i == d.j) {
    throw std::invalid_argument(std::string(who) + ": dofs.i = dofs.j = " + std::to_string(d.i));
  }
}

}  // namespace

BilinearElement::BilinearElement(DofPair dofs, BilinearParams p) : dofs_(dofs), p_(p) {
  const char* w = "BilinearElement";
  check_pair(w, dofs);
  require(std::isfinite(p.k0) && p.k0 > 0.0, w, "k0", p.k0, "must be positive");
  require(std::isfinite(p.fy) && p.fy > 0.0, w, "fy", p.fy, "must be positive");
  require(std::isfinite(p.alpha) && p.alpha >= 0.0 && p.alpha < 1.0, w, "alpha", p.alpha,
          "must be in [0, 1)");
  kp_ = (1.0 - p.alpha) * p.k0;
  fyp_ = (1.0 - p.alpha) * p.fy;
}

BilinearElement::Response BilinearElement::trial(double d) const noexcept {
  const double fe = kp_ * (d - dp_);
  if (std::abs(fe) <= fyp_) return {p_.alpha * p_.k0 * d + fe, p_.k0};
  return {p_.alpha * p_.k0 * d + std::copysign(fyp_, fe), p_.alpha * p_.k0};
}

void BilinearElement::commit(double d) noexcept {
  const double fe = kp_ * (d - dp_);
  if (std::abs(fe) > fyp_) {
    // Radial return: the plastic branch sits on the yield surface and the
    // overshoot is plastic flow; the work done on the flow is fy_p |ddp|.
    const double ddp = (std::abs(fe) - fyp_) / kp_;
    dp_ += std::copysign(ddp, fe);
    dissipated_ += fyp_ * ddp;
  }
  d_ = d;
}

void BilinearElement::revert_to_start() noexcept { d_ = dp_ = dissipated_ = 0.0; }

double BilinearElement::stored_energy() const noexcept {
  const double fe = kp_ * (d_ - dp_);
  return 0.5 * p_.alpha * p_.k0 * d_ * d_ + 0.5 * fe * fe / kp_;
}

BoucWenElement::BoucWenElement(DofPair dofs, BoucWenParams p) : dofs_(dofs), p_(p) {
  const char* w = "BoucWenElement";
  check_pair(w, dofs);
  require(std::isfinite(p.k0) && p.k0 > 0.0, w, "k0", p.k0, "must be positive");
  require(std::isfinite(p.alpha) && p.alpha >= 0.0 && p.alpha < 1.0, w, "alpha", p.alpha,
          "must be in [0, 1)");
  require(std::isfinite(p.A) && p.A > 0.0, w, "A", p.A, "must be positive");
  require(std::isfinite(p.beta), w, "beta", p.beta, "must be finite");
  require(std::isfinite(p.gamma), w, "gamma", p.gamma, "must be finite");
  require(p.beta + p.gamma > 0.0, w, "beta + gamma", p.beta + p.gamma,
          "must be positive (bounded z)");
  // |gamma| <= beta keeps unloading stiffer than loading, so every closed
  // cycle dissipates energy.
  require(std::abs(p.gamma) <= p.beta, w, "gamma", p.gamma, "must satisfy |gamma| <= beta");
  require(std::isfinite(p.n) && p.n >= 1.0, w, "n", p.n, "must be >= 1");
}

double BoucWenElement::zdot(double ddot, double z) const noexcept {
  const double az = std::abs(z);
  const double azn1 = p_.n == 1.0 ? 1.0 : std::pow(az, p_.n - 1.0);
  return p_.A * ddot - p_.beta * std::abs(ddot) * azn1 * z - p_.gamma * ddot * azn1 * az;
}

double BoucWenElement::dzdot_dddot(double ddot, double z) const noexcept {
  const double az = std::abs(z);
  const double azn1 = p_.n == 1.0 ? 1.0 : std::pow(az, p_.n - 1.0);
  const double sgn = ddot >= 0.0 ? 1.0 : -1.0;
  return p_.A - p_.beta * sgn * azn1 * z - p_.gamma * azn1 * az;
}

double BoucWenElement::dzdot_dz(double ddot, double z) const noexcept {
  const double az = std::abs(z);
  const double azn1 = p_.n == 1.0 ? 1.0 : std::pow(az, p_.n - 1.0);
  const double sgnz = z >= 0.0 ? 1.0 : -1.0;
  return -p_.n * azn1 * (p_.beta * std::abs(ddot) + p_.gamma * ddot * sgnz);
}

double BoucWenElement::z_ultimate() const noexcept {
  return std::pow(p_.A / (p_.beta + p_.gamma), 1.0 / p_.n);
}

void NonlinearElements::validate(Eigen::Index n) const {
  auto check = [n](const char* kind, std::size_t k, const DofPair& d) {
    if (d.i >= n || d.j >= n) {
      throw std::invalid_argument(std::string("NonlinearElements: ") + kind + "[" +
                                  std::to_string(k) + "] dofs (" + std::to_string(d.i) + ", " +
                                  std::to_string(d.j) + ") outside 0.." + std::to_string(n - 1));
    }
  };
  for (std::size_t k = 0; k < bilinear.size(); ++k) check("bilinear", k, bilinear[k].dofs());
  for (std::size_t k = 0; k < bouc_wen.size(); ++k) check("bouc_wen", k, bouc_wen[k].dofs());
}

}  // namespace marths::numsub
