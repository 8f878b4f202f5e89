// The loop's model step without DDS: its targets are the integrators' own,
// bit for bit, and every status path leaves the model where it was.
#include "services/numsub/numsub_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <unistd.h>

#include "common/config.hpp"
#include "services/numsub/integrators.hpp"
#include "services/numsub/structure_config.hpp"

namespace marths::numsub {
namespace {

constexpr double kColumn = 19902.6;

// One second of a 2 Hz ground acceleration sampled at 100 Hz.
GroundMotion sine_record() {
  GroundMotion g;
  g.dt = 0.01;
  g.source = "sine";
  for (int i = 0; i <= 100; ++i) g.accel.push_back(2.0 * std::sin(2.0 * std::numbers::pi * 2.0 * i * g.dt));
  return g;
}

TestDefinition sdof_definition() {
  TestDefinition t;
  t.site = 3;
  t.sim_rate_hz = 1024.0;
  t.structure.type = "sdof";
  t.structure.stiffness = kColumn;
  t.structure.physical_stiffness = kColumn;
  t.ground_motion.direction = 0;
  t.ground_motions = {t.ground_motion};
  return t;
}

Vec6 force(double t) { return {-kColumn * 1e-3 * std::sin(7.0 * t), 0, 0, 0, 0, 0}; }

TEST(NumsubStep, SdofTargetsAreTheIntegrators) {
  const TestDefinition t = sdof_definition();
  const GroundMotion g = sine_record();
  SubstructureModel model(t, {g});
  ASSERT_EQ(model.interfaces(), 1u);
  EXPECT_EQ(model.sites(), std::vector<int>{3});
  EXPECT_EQ(model.last_step(), 1024u);
  EXPECT_NE(model.description().find("SDOF m = "), std::string::npos);

  const double dt = 1.0 / 1024.0;
  Integrator ref(make_sdof(kColumn, kColumn, 1.0, 0.05, 0), dt);
  std::vector<BoundaryState> out(1);
  ASSERT_EQ(model.targets(out), StepCode::ok);
  Vec6 x{}, v{}, a{};
  ref.boundary({g.at(0.0), 0, 0}, Vec6{}, x, v, a);
  EXPECT_EQ(out[0].a, a);
  for (std::uint64_t k = 0; k < 300; ++k) {
    const double tk = static_cast<double>(k) * dt;
    const std::vector<Vec6> r{force(tk)};
    ASSERT_EQ(model.step(r, out), StepCode::ok) << "step " << k;
    ASSERT_EQ(model.step_index(), k + 1);
    ref.step({g.at(tk), 0, 0}, {g.at(tk + dt), 0, 0}, r[0]);
    ref.boundary({g.at(static_cast<double>(k + 1) * dt), 0, 0}, r[0], x, v, a);
    ASSERT_EQ(out[0].x, x) << "step " << k;
    ASSERT_EQ(out[0].v, v) << "step " << k;
    ASSERT_EQ(out[0].a, a) << "step " << k;
  }
}

TEST(NumsubStep, EndOfRecordIntegratesNothing) {
  TestDefinition t = sdof_definition();
  t.duration_s = 10.0 / 1024.0;  // shorter than the record: it sets the end
  SubstructureModel model(t, {sine_record()});
  ASSERT_EQ(model.last_step(), 10u);
  std::vector<BoundaryState> out(1);
  const std::vector<Vec6> r{Vec6{}};
  for (int k = 0; k < 10; ++k) ASSERT_EQ(model.step(r, out), StepCode::ok);
  const BoundaryState last = out[0];
  EXPECT_EQ(model.step(r, out), StepCode::end_of_record);
  EXPECT_EQ(model.step_index(), 10u);
  EXPECT_EQ(out[0].x, last.x);
  EXPECT_EQ(out[0].a, last.a);
}

TEST(NumsubStep, NonFiniteRestoringForceRefused) {
  const TestDefinition t = sdof_definition();
  SubstructureModel model(t, {sine_record()}), twin(t, {sine_record()});
  std::vector<BoundaryState> out(1), twin_out(1);
  const std::vector<Vec6> r{force(0.0)};
  ASSERT_EQ(model.step(r, out), StepCode::ok);
  ASSERT_EQ(twin.step(r, twin_out), StepCode::ok);
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    std::vector<Vec6> nan{force(1.0 / 1024.0)};
    nan[0][4] = bad;
    EXPECT_EQ(model.step(nan, out), StepCode::non_finite_restoring);
    EXPECT_EQ(model.refused_interface(), 0u);
    EXPECT_EQ(model.step_index(), 1u);
  }
  // Refused means untouched: the next finite step is the twin's.
  const std::vector<Vec6> next{force(1.0 / 1024.0)};
  ASSERT_EQ(model.step(next, out), StepCode::ok);
  ASSERT_EQ(twin.step(next, twin_out), StepCode::ok);
  EXPECT_EQ(out[0].x, twin_out[0].x);
  EXPECT_EQ(out[0].a, twin_out[0].a);
}

TEST(NumsubStep, SizeMismatchFailsWithItsReason) {
  SubstructureModel model(sdof_definition(), {sine_record()});
  std::vector<BoundaryState> out(1), two(2);
  const std::vector<Vec6> r2(2, Vec6{});
  EXPECT_EQ(model.step(r2, out), StepCode::failed);
  EXPECT_NE(std::string(model.failure()).find("r_e has 2 entries"), std::string::npos) << model.failure();
  EXPECT_EQ(model.targets(two), StepCode::failed);
  EXPECT_EQ(model.step_index(), 0u);
}

TEST(NumsubStep, RecordsMustMatchTheComponents) {
  EXPECT_THROW(SubstructureModel(sdof_definition(), {}), std::invalid_argument);
}

// A general structure: the targets are StructuralIntegrator's for the same
// definition, and a second interface gets its own site.
TEST(NumsubStep, GeneralModelTargetsAreTheIntegrators) {
  const auto dir = std::filesystem::temp_directory_path() / ("marths_nss_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "t.yaml") << "test: {name: t1}\n"
                                   "ground_motion:\n"
                                   "  x: {file: " MARTHS_DATA_DIR "/ground_motions/I-ELC180.AT2, scale: 0.5}\n"
                                   "plant: {model: axis}\n"
                                   "structure:\n"
                                   "  type: frame3d\n"
                                   "  bays: 1\n  bays_y: 1\n  stories: 2\n"
                                   "  damping: {type: rayleigh, modes: [1, 4], ratio: 5 %}\n"
                                   "  elements: [{type: bilinear, dofs: [0], k0: 1e6, fy: 1e3, alpha: 0.1}]\n"
                                   "  integrator: {method: sdirk2, linear_solver: klu, newton_iterations: 4}\n"
                                   "  interfaces:\n"
                                   "    - {site: 0, dofs: [24], transformation: [[1], [0], [0], [0], [0], [0]]}\n"
                                   "    - {site: 1, dofs: [25], transformation: [[0], [1], [0], [0], [0], [0]]}\n";
  const TestDefinition t = load_test(dir / "t.yaml");
  std::filesystem::remove_all(dir);
  std::vector<GroundMotion> records;
  for (const auto& g : t.ground_motions) records.push_back(load_ground_motion(g.file, g.scale));
  SubstructureModel model(t, records);
  ASSERT_EQ(model.interfaces(), 2u);
  EXPECT_EQ(model.sites(), (std::vector<int>{0, 1}));

  const ModelFromDefinition m = model_from_definition(t);
  StructuralIntegrator ref(m.structure, m.elements, model.dt(), m.options);
  const double dt = model.dt();
  auto ground = [&](double tk) { return Vec3{records[0].at(tk), 0.0, 0.0}; };
  std::vector<BoundaryState> out(2);
  std::vector<Vec6> r(2, Vec6{});
  Vec6 x{}, v{}, a{};
  for (std::uint64_t k = 0; k < 200; ++k) {
    const double tk = static_cast<double>(k) * dt;
    r[0] = force(tk);
    r[1][1] = 0.5 * r[0][0];
    ASSERT_EQ(model.step(r, out), StepCode::ok) << "step " << k;
    ASSERT_EQ(ref.step(ground(tk), ground(tk + dt), r), StepStatus::ok);
    for (std::size_t i = 0; i < 2; ++i) {
      ref.boundary(i, ground(static_cast<double>(k + 1) * dt), r, x, v, a);
      ASSERT_EQ(out[i].x, x) << "step " << k << " interface " << i;
      ASSERT_EQ(out[i].v, v) << "step " << k << " interface " << i;
      ASSERT_EQ(out[i].a, a) << "step " << k << " interface " << i;
    }
  }
}

}  // namespace
}  // namespace marths::numsub
