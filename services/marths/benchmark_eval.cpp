#include "services/marths/benchmark_eval.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include <Eigen/SparseCholesky>
#include <fmt/format.h>

#include "common/ground_motion.hpp"
#include "services/numsub/cvode_reference.hpp"
#include "services/numsub/structure_config.hpp"

namespace marths::launcher {
namespace {

using numsub::SparseMat;

// Adds T^T diag(d) T at the interface's DOFs of a.
void add_at_interface(SparseMat& a, const numsub::Interface& itf, const Vec6& d) {
  const Eigen::MatrixXd add = itf.T.transpose() * Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(d.data(), 6)).asDiagonal() * itf.T;
  for (Eigen::Index r = 0; r < add.rows(); ++r)
    for (Eigen::Index c = 0; c < add.cols(); ++c)
      if (add(r, c) != 0.0) a.coeffRef(itf.dofs[static_cast<std::size_t>(r)], itf.dofs[static_cast<std::size_t>(c)]) += add(r, c);
}

}  // namespace

BenchmarkEvaluation evaluate_benchmark(const TestDefinition& t, std::span<const std::array<double, 6>> x_target,
                                       std::span<const std::array<double, 6>> x_meas,
                                       std::span<const std::array<double, 6>> r_meas) {
  const std::string file = t.file.string();
  if (t.structure.type == "sdof")
    throw std::runtime_error(fmt::format("{}: evaluation.benchmark_j needs the benchmark's 3-DOF structure, not sdof", file));
  if (t.plant.model != "axis")
    throw std::runtime_error(fmt::format("{}: evaluation.benchmark_j needs plant.model axis (its specimen is the "
                                         "benchmark's physical substructure)", file));
  const std::size_t n = x_target.size();
  if (x_meas.size() != n || r_meas.size() != n)
    throw std::runtime_error("evaluation.benchmark_j: the recorded signals differ in length");
  if (n < 3) throw std::runtime_error(fmt::format("evaluation.benchmark_j: {} completed steps, too few", n));

  numsub::ModelFromDefinition m = numsub::model_from_definition(t);
  numsub::Structure& s = m.structure;
  if (s.dofs() != 3)
    throw std::runtime_error(fmt::format("{}: evaluation.benchmark_j needs 3 DOFs (floors 1..3), the structure has {}",
                                         file, s.dofs()));
  if (s.interfaces.size() != 1 || s.interfaces[0].dofs.size() != 1 || s.interfaces[0].dofs[0] != 0)
    throw std::runtime_error(fmt::format("{}: evaluation.benchmark_j needs one interface of one DOF, floor 1 (DOF 0)", file));
  const numsub::Interface& itf = s.interfaces[0];
  // The Cartesian DOF the interface drives (its T's one non-zero row).
  int cart = -1;
  for (int d = 0; d < 6; ++d)
    if (itf.T(d, 0) != 0.0) {
      if (cart >= 0) throw std::runtime_error(fmt::format("{}: evaluation.benchmark_j needs the interface on one Cartesian DOF", file));
      cart = d;
    }
  if (cart < 0) throw std::runtime_error(fmt::format("{}: the interface drives no Cartesian DOF", file));

  const double dt = 1.0 / t.sim_rate_hz;
  std::vector<GroundMotion> records;
  std::vector<int> directions;
  for (const auto& g : t.ground_motions) {
    records.push_back(load_ground_motion(g.file, g.scale));
    directions.push_back(g.direction);
  }
  auto ground = [&](double time) {
    numsub::Vec3 ag{0.0, 0.0, 0.0};
    for (std::size_t c = 0; c < records.size(); ++c) ag[static_cast<std::size_t>(directions[c])] = records[c].at(time);
    return ag;
  };

  // The whole structure: the specimen's m, c, k put back where numsub's
  // model has them taken out, under the same ground forcing
  // (M_whole iota_whole = M_N iota_N: the lab floor does not shake the
  // specimen, the benchmark's -M iota a_g with the whole M).
  numsub::Structure whole = s;
  Vec6 mass{}, damping{}, stiffness{};
  for (int d = 0; d < 6; ++d) {
    mass[d] = t.plant.mass[d];
    damping[d] = t.plant.damping[d];
    stiffness[d] = t.plant.stiffness[d];
  }
  add_at_interface(whole.M, itf, mass);
  add_at_interface(whole.C, itf, damping);
  add_at_interface(whole.K, itf, stiffness);
  const Eigen::MatrixXd forcing = s.M * s.iota;
  Eigen::SimplicialLDLT<SparseMat> ldlt(whole.M);
  if (ldlt.info() != Eigen::Success) throw std::runtime_error("evaluation.benchmark_j: the whole structure's M is singular");
  whole.iota = ldlt.solve(forcing);
  whole.interfaces.clear();

  numsub::CvodeOptions o = m.cvode_options;
  numsub::CvodeReference rebuilt(s, m.elements, dt, o);
  numsub::CvodeReference reference(whole, m.elements, dt, o);
  std::vector<double> xt(n), xm(n), f1(n), f2(n), f3(n), r1(n), r2(n), r3(n);
  double tmax = 0.0, emax = 0.0;
  std::vector<Vec6> r_e(1), none;
  for (std::size_t k = 0; k < n; ++k) {
    xt[k] = x_target[k][static_cast<std::size_t>(cart)];
    xm[k] = x_meas[k][static_cast<std::size_t>(cart)];
    const auto u = rebuilt.displacement();
    const auto ur = reference.displacement();
    f1[k] = xt[k];  // the hybrid result's floor 1: what numsub sent
    f2[k] = u(1);
    f3[k] = u(2);
    r1[k] = ur(0);
    r2[k] = ur(1);
    r3[k] = ur(2);
    tmax = std::max(tmax, std::abs(xt[k]));
    emax = std::max(emax, std::abs(xt[k] - itf.T(cart, 0) * u(0)));
    if (k + 1 < n) {
      const double tk = static_cast<double>(k) * dt;
      r_e[0] = r_meas[k];
      rebuilt.step(ground(tk), ground(tk + dt), r_e);
      reference.step(ground(tk), ground(tk + dt), none);
    }
  }
  BenchmarkEvaluation e;
  e.steps = n;
  e.reconstruction_error = tmax > 0.0 ? emax / tmax : 0.0;
  for (double v : r1) e.reference_peak_m = std::max(e.reference_peak_m, std::abs(v));
  e.j = metrics::benchmark_j(xm, xt, {f1, f2, f3}, {r1, r2, r3}, dt);
  e.reference = fmt::format("the whole structure (numsub's model + the specimen's m {:g} kg, c {:g} N s/m, k {:g} N/m "
                            "at DOF 0), CVODE BDF rtol {:g}, {} steps of {:g} s",
                            mass[cart], damping[cart], stiffness[cart], o.rtol, n, dt);
  return e;
}

}  // namespace marths::launcher
