// The integrators' RT path allocates nothing: step() and boundary() of every
// method and linear solver, linear and hysteretic, after a warm-up, and the
// loop's model step (SubstructureModel::step) on top of them. The C heap
// is interposed (malloc, calloc, realloc, memalign family), not only operator
// new: SUNDIALS, KLU and Eigen allocate with malloc. Counted on this thread,
// inside the measured window only.
#include "services/numsub/integrators.hpp"
#include "services/numsub/numsub_model.hpp"
#include "services/numsub/structure_models.hpp"

#include <gtest/gtest.h>

#include "tests/unit/alloc_counter.hpp"

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "common/config.hpp"

// Counts every heap allocation of the thread while t_counting is set
// (tests/unit/alloc_counter.cpp replaces malloc and its kin).
using marths_test::t_allocations;
using marths_test::t_counting;

namespace marths::numsub {
namespace {

constexpr double kDt = 1.0 / 1024.0;

struct Case {
  std::string name;
  Method method;
  LinearSolverKind solver;
  bool hysteretic;
};

long allocations_in_steps(const Case& c) {
  Frame2dSpec p;
  p.bays = 2;
  p.stories = 4;
  Structure s = make_frame2d(p);
  apply_rayleigh(s, 1.0, 0.05, 20.0, 0.05);
  Interface a{"a", {frame2d_dof(p, 1, 0, 0)}, Eigen::MatrixXd::Zero(6, 1)};
  a.T(0, 0) = 1.0;
  Interface b{"b", {frame2d_dof(p, 4, 2, 0), frame2d_dof(p, 4, 2, 1)}, Eigen::MatrixXd::Zero(6, 2)};
  b.T(0, 0) = 1.0;
  b.T(2, 1) = 1.0;
  s.interfaces = {a, b};
  NonlinearElements el;
  if (c.hysteretic) {
    el.bilinear.emplace_back(DofPair{frame2d_dof(p, 1, 1, 0), -1}, BilinearParams{2e6, 2e3, 0.05});
    el.bouc_wen.emplace_back(DofPair{frame2d_dof(p, 2, 0, 0), frame2d_dof(p, 1, 0, 0)},
                             BoucWenParams{2e6, 0.1, 1.0, 50.0, 50.0, 1.0});
  }
  IntegratorOptions o;
  o.method = c.method;
  o.linear_solver = c.solver;
  o.newton_iterations = 5;
  StructuralIntegrator integ(s, std::move(el), kDt, o);
  std::vector<Vec6> r(2, Vec6{});
  Vec6 x{}, v{}, acc{};
  auto one = [&](int k) {
    // A ground pulse large enough to yield the elements (refactorisations).
    const double t0 = k * kDt, t1 = (k + 1) * kDt;
    const Vec3 ag0{3.0 * std::sin(20.0 * t0), 0, 0}, ag1{3.0 * std::sin(20.0 * t1), 0, 0};
    r[0][0] = 100.0 * std::sin(5.0 * t0);
    const StepStatus st = integ.step(ag0, ag1, r);
    for (std::size_t i = 0; i < 2; ++i) integ.boundary(i, ag1, r, x, v, acc);
    return st;
  };
  for (int k = 0; k < 50; ++k) EXPECT_EQ(one(k), StepStatus::ok) << c.name << " warm-up step " << k;
  t_allocations = 0;
  t_counting = true;
  bool ok = true;
  for (int k = 50; k < 550; ++k) ok = ok && one(k) == StepStatus::ok;
  t_counting = false;
  EXPECT_TRUE(ok) << c.name;
  return t_allocations;
}

TEST(NumsubAlloc, StepAndBoundaryAllocateNothing) {
  const std::vector<Case> cases{
      {"erk4 linear", Method::erk4, LinearSolverKind::dense, false},
      {"erk4 hysteretic", Method::erk4, LinearSolverKind::dense, true},
      {"sdirk2 dense linear", Method::sdirk2, LinearSolverKind::dense, false},
      {"sdirk2 klu linear", Method::sdirk2, LinearSolverKind::klu, false},
      {"sdirk2 schur linear", Method::sdirk2, LinearSolverKind::schur, false},
      {"esdirk3 schur linear", Method::esdirk3, LinearSolverKind::schur, false},
      {"sdirk2 dense hysteretic", Method::sdirk2, LinearSolverKind::dense, true},
      {"sdirk2 klu hysteretic", Method::sdirk2, LinearSolverKind::klu, true},
      {"esdirk3 klu hysteretic", Method::esdirk3, LinearSolverKind::klu, true},
      {"newmark linear", Method::newmark, LinearSolverKind::klu, false},
      {"newmark hysteretic", Method::newmark, LinearSolverKind::klu, true},
  };
  for (const Case& c : cases) {
    const long n = allocations_in_steps(c);
    RecordProperty("allocations " + c.name, std::to_string(n));
    EXPECT_EQ(n, 0) << c.name << ": heap allocations in 500 steps";
  }
}

long allocations_in_model_steps(const TestDefinition& t) {
  std::vector<GroundMotion> records;
  for (const auto& g : t.ground_motions) records.push_back(load_ground_motion(g.file, g.scale));
  SubstructureModel model(t, records);
  std::vector<BoundaryState> out(model.interfaces());
  std::vector<Vec6> r(model.interfaces(), Vec6{});
  auto one = [&](int k) {
    r[0][0] = 100.0 * std::sin(5.0 * k * model.dt());
    return model.step(r, out);
  };
  EXPECT_EQ(model.targets(out), StepCode::ok);
  for (int k = 0; k < 50; ++k) EXPECT_EQ(one(k), StepCode::ok) << t.structure.type << " warm-up step " << k;
  t_allocations = 0;
  t_counting = true;
  bool ok = true;
  for (int k = 50; k < 550; ++k) ok = ok && one(k) == StepCode::ok;
  t_counting = false;
  EXPECT_TRUE(ok) << t.structure.type;
  return t_allocations;
}

TEST(NumsubAlloc, ModelStepAllocatesNothing) {
  const auto dir = std::filesystem::temp_directory_path() / ("marths_nsa_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string ground = "ground_motion:\n  x: {file: " MARTHS_DATA_DIR "/ground_motions/I-ELC180.AT2, scale: 0.5}\n"
                             "plant: {model: axis}\n";
  std::ofstream(dir / "sdof.yaml") << "test: {name: t1}\n" << ground
                                   << "structure: {type: sdof, frequency: 1 Hz, damping_ratio: 5 %, "
                                      "stiffness: 19902.6 N/m, physical_stiffness: 19902.6 N/m}\n";
  std::ofstream(dir / "frame.yaml") << "test: {name: t1}\n" << ground
                                    << "structure:\n"
                                       "  type: frame3d\n"
                                       "  bays: 1\n  bays_y: 1\n  stories: 2\n"
                                       "  damping: {type: rayleigh, modes: [1, 4], ratio: 5 %}\n"
                                       "  elements: [{type: bilinear, dofs: [0], k0: 1e6, fy: 1e3, alpha: 0.1}]\n"
                                       "  integrator: {method: sdirk2, linear_solver: klu, newton_iterations: 5}\n"
                                       "  interfaces:\n"
                                       "    - {site: 0, dofs: [24], transformation: [[1], [0], [0], [0], [0], [0]]}\n";
  const TestDefinition sdof = load_test(dir / "sdof.yaml");
  const TestDefinition frame = load_test(dir / "frame.yaml");
  std::filesystem::remove_all(dir);
  for (const TestDefinition* t : {&sdof, &frame}) {
    const long n = allocations_in_model_steps(*t);
    RecordProperty("allocations model step " + t->structure.type, std::to_string(n));
    EXPECT_EQ(n, 0) << t->structure.type << ": heap allocations in 500 model steps";
  }
}

}  // namespace
}  // namespace marths::numsub
