// The `structure` and `ground_motion` sections: general models, damping,
// elements, integrator, interfaces, three ground-motion components, and
// errors that name the file:line, the field and the value.
#include "common/config.hpp"
#include "common/mode.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include <unistd.h>

namespace marths {
namespace {

const std::filesystem::path kSrc = MARTHS_SOURCE_DIR;
const std::string kAt2 = std::string(MARTHS_DATA_DIR) + "/ground_motions/I-ELC180.AT2";

class TempYaml {
 public:
  explicit TempYaml(const std::string& text) {
    dir_ = std::filesystem::temp_directory_path() / ("marths_cfgs_" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    path_ = dir_ / "t.yaml";
    std::ofstream(path_) << text;
  }
  ~TempYaml() { std::filesystem::remove_all(dir_); }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path file(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }

 private:
  std::filesystem::path dir_, path_;
};

std::string gm() { return "ground_motion: {file: " + kAt2 + ", scale: 0.03}\nplant: {model: axis}\n"; }

std::string error_of(const std::filesystem::path& p, const std::vector<std::string>& sets = {}) {
  try {
    load_test(p, sets);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(ConfigStructure, BenchmarkExample) {
  const TestDefinition t = load_test(kSrc / "deploy/examples/benchmark-3dof.yaml");
  const auto& s = t.structure;
  EXPECT_EQ(s.type, "matrix_market");
  EXPECT_EQ(s.dofs, 3);
  EXPECT_EQ(s.damping.type, "modal");
  ASSERT_EQ(s.damping.ratios.size(), 1u);
  EXPECT_DOUBLE_EQ(s.damping.ratios[0], 0.05);
  EXPECT_EQ(s.influence[0], (std::vector<double>{1, 1, 1}));
  EXPECT_TRUE(s.influence[1].empty());
  EXPECT_EQ(s.integrator.method, "erk4");
  ASSERT_EQ(s.interfaces.size(), 1u);
  EXPECT_EQ(s.interfaces[0].dofs, std::vector<int>{0});
  EXPECT_EQ(s.interfaces[0].T, (std::vector<double>{1, 0, 0, 0, 0, 0}));
  EXPECT_TRUE(s.mass_file.is_absolute());
  // The canonical form carries the resolved paths, so the services (loading
  // the launcher's copy elsewhere) find the same files.
  EXPECT_NE(t.canonical_yaml.find(s.stiffness_file.string()), std::string::npos);
}

TEST(ConfigStructure, SdofKeepsItsSingleInterface) {
  const TestDefinition t = load_test(kSrc / "deploy/examples/paper-sdof.yaml");
  ASSERT_EQ(t.structure.interfaces.size(), 1u);
  EXPECT_EQ(t.structure.interfaces[0].site, 0);
  EXPECT_EQ(t.ground_motions.size(), 1u);
  EXPECT_EQ(t.ground_motion.direction, 0);
}

TEST(ConfigStructure, SiteIsNotPartOfTheHash) {
  const auto p = kSrc / "deploy/examples/benchmark-3dof.yaml";
  const std::string two =
      "structure.interfaces=[{site: 0, dofs: [0], cartesian: [x]}, {site: 1, dofs: [0, 1], "
      "transformation: [[-1, 1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]}]";
  const TestDefinition a = load_test(p, {two});
  const TestDefinition b = load_test(p, {two, "test.site=1"});
  EXPECT_EQ(a.hash, b.hash);
  EXPECT_EQ(b.site, 1);
  ASSERT_EQ(b.structure.interfaces.size(), 2u);
  EXPECT_EQ(b.structure.interface_of_site(1)->T, (std::vector<double>{-1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_NE(load_test(p, {two, "test.duration=3"}).hash, a.hash);
  // A site without an interface is refused.
  EXPECT_NE(error_of(p, {"test.site=2"}).find("test.site: 2 is not the site of any of structure.interfaces (sites: 0)"),
            std::string::npos);
}

TEST(ConfigStructure, ShearBuildingElementsIntegrator) {
  TempYaml y("test: {name: t1}\n" + gm() +
             "structure:\n"
             "  type: shear_building\n"
             "  stories: 4\n"
             "  masses: 2 t\n"
             "  story_stiffness: [40 kN/mm, 30 kN/mm, 20 kN/mm, 10 kN/mm]\n"
             "  damping: {type: rayleigh, modes: [1, 3], ratio: [2 %, 5 %]}\n"
             "  elements:\n"
             "    - {type: bilinear, dofs: [0], k0: 40 kN/mm, fy: 50 kN, alpha: 0.05}\n"
             "    - {type: bouc_wen, dofs: [1, 0], k0: 30 kN/mm, alpha: 0.1, beta: 100, gamma: 100}\n"
             "  integrator: {method: sdirk2, linear_solver: klu, newton_iterations: 4}\n"
             "  interfaces:\n"
             "    - {site: 0, dofs: [0], cartesian: [x]}\n");
  const TestDefinition t = load_test(y.path());
  const auto& s = t.structure;
  EXPECT_EQ(s.dofs, 4);
  EXPECT_EQ(s.masses, (std::vector<double>{2000, 2000, 2000, 2000}));
  EXPECT_DOUBLE_EQ(s.story_stiffness[3], 1e7);
  EXPECT_EQ(s.damping.modes[0], 1);
  EXPECT_EQ(s.damping.modes[1], 3);
  EXPECT_DOUBLE_EQ(s.damping.ratios[1], 0.05);
  ASSERT_EQ(s.elements.size(), 2u);
  EXPECT_EQ(s.elements[0].j, -1);
  EXPECT_DOUBLE_EQ(s.elements[0].fy, 5e4);
  EXPECT_EQ(s.elements[1].i, 1);
  EXPECT_EQ(s.elements[1].j, 0);
  EXPECT_EQ(s.integrator.newton_iterations, 4);
}

TEST(ConfigStructure, NewmarkAndCvodeIntegrators) {
  const std::string head = "test: {name: t1}\n" + gm() +
                           "structure:\n  type: shear_building\n  masses: [1 t, 1 t]\n  story_stiffness: 1 kN/mm\n"
                           "  interfaces: [{site: 0, dofs: [0], cartesian: [x]}]\n";
  {
    TempYaml y(head + "  integrator: {method: newmark, newton_iterations: 6}\n");
    const TestDefinition t = load_test(y.path());
    EXPECT_EQ(t.structure.integrator.method, "newmark");
    EXPECT_EQ(t.structure.integrator.newton_iterations, 6);
  }
  {
    TempYaml y(head + "  integrator: {method: cvode, linear_solver: dense, rtol: 1e-9, atol: 1e-12, "
                      "atol_velocity: 1e-11}\n");
    const TestDefinition t = load_test(y.path());
    EXPECT_EQ(t.structure.integrator.method, "cvode");
    EXPECT_EQ(t.structure.integrator.linear_solver, "dense");
    EXPECT_DOUBLE_EQ(t.structure.integrator.rtol, 1e-9);
    EXPECT_DOUBLE_EQ(t.structure.integrator.atol, 1e-12);
    EXPECT_DOUBLE_EQ(t.structure.integrator.atol_velocity, 1e-11);
    // The offline reference is refused in realtime, naming the field.
    try {
      check_mode_allowed(t, Mode::realtime);
      ADD_FAILURE() << "cvode accepted in realtime";
    } catch (const ConfigError& e) {
      const std::string w = e.what();
      EXPECT_NE(w.find(y.path().string() + ": structure.integrator.method: cvode is the offline reference mode"),
                std::string::npos) << w;
      EXPECT_NE(w.find("--mode lockstep"), std::string::npos) << w;
    }
    EXPECT_NO_THROW(check_mode_allowed(t, Mode::lockstep));
  }
}

TEST(ConfigStructure, ThreeGroundMotionComponents) {
  TempYaml y("test: {name: t1}\n"
             "ground_motion:\n"
             "  x: {file: " + kAt2 + ", scale: 0.5}\n"
             "  z: {file: " + kAt2 + ", scale: 20 %}\n"
             "plant: {model: axis}\n"
             "structure: {type: frame2d, bays: 2, stories: 3,\n"
             "            interfaces: [{site: 0, dofs: [0, 1, 2], cartesian: [x, z, ry]}]}\n");
  const TestDefinition t = load_test(y.path());
  ASSERT_EQ(t.ground_motions.size(), 2u);
  EXPECT_EQ(t.ground_motions[0].direction, 0);
  EXPECT_DOUBLE_EQ(t.ground_motions[1].scale, 0.2);
  EXPECT_EQ(t.ground_motions[1].direction, 2);
  EXPECT_EQ(t.structure.dofs, 3 * 3 * 3);
  // A 2D frame in x-z has nothing in y.
  TempYaml bad("test: {name: t1}\n"
               "ground_motion:\n"
               "  y: {file: " + kAt2 + "}\n"
               "plant: {model: axis}\n"
               "structure: {type: frame2d, interfaces: [{site: 0, dofs: [0], cartesian: [x]}]}\n");
  EXPECT_NE(error_of(bad.path()).find("ground_motion.y: structure.type frame2d is not excited in y"), std::string::npos)
      << error_of(bad.path());
}

TEST(ConfigStructure, ErrorsNameFileLineFieldAndValue) {
  auto err = [](const std::string& structure) {
    TempYaml y("test: {name: t1}\n" + gm() + "structure:\n" + structure);
    return std::make_pair(error_of(y.path()), y.path().string());
  };
  const std::string base = "  type: shear_building\n  masses: [1 t, 1 t]\n  story_stiffness: 1 kN/mm\n";
  const std::string itf = "  interfaces: [{site: 0, dofs: [0], cartesian: [x]}]\n";
  {
    auto [e, f] = err(base + "  interfaces: [{site: 0, dofs: [2], cartesian: [x]}]\n");
    EXPECT_NE(e.find(f + ":8: structure.interfaces[0].dofs[0]: DOF 2 is outside [0, 1] (the model has 2 DOFs"),
              std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  interfaces: [{site: 0, dofs: [0], cartesian: [w]}]\n");
    EXPECT_NE(e.find(":8: structure.interfaces[0].cartesian[0]: 'w' is not one of x y z rx ry rz"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  interfaces: [{site: 0, dofs: [0, 1], transformation: [[1, 0], [0, 1]]}]\n");
    EXPECT_NE(e.find("structure.interfaces[0].transformation: must be 6 rows (x y z rx ry rz) of 2 numbers"),
              std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  elements:\n    - {type: bilinear, dofs: [0], k0: 1 kN/mm}\n" + itf);
    EXPECT_NE(e.find(":9: structure.elements[0].fy: is required (yield force)"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  elements:\n    - {type: bilinear, dofs: [0, 0], k0: 1 kN/mm, fy: 1 kN}\n" + itf);
    EXPECT_NE(e.find("structure.elements[0].dofs: connects DOF 0 to itself"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  elements:\n    - {type: bouc_wen, dofs: [1], k0: 1 kN/mm}\n" + itf);
    EXPECT_NE(e.find("beta + gamma = 0 must be > 0"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  elements:\n    - {type: bilinear, dofs: [0], k0: 1 kN/mm, fy: 1 kN}\n" +
                      "  integrator: {method: sdirk2, linear_solver: schur}\n" + itf);
    EXPECT_NE(e.find(":10: structure.integrator.linear_solver: schur condenses linear models only"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  integrator: {method: erk4, newton_iterations: 3}\n" + itf);
    EXPECT_NE(e.find("structure.integrator.method: erk4 is explicit"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  integrator: {method: rk45}\n" + itf);
    EXPECT_NE(e.find("structure.integrator.method: 'rk45' is not one of: erk4, sdirk2, esdirk3, newmark, cvode"),
              std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  integrator: {method: newmark, linear_solver: klu}\n" + itf);
    EXPECT_NE(e.find(":8: structure.integrator.linear_solver: newmark factors M 4/dt^2 + C 2/dt + K itself"),
              std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  integrator: {method: sdirk2, rtol: 1e-8}\n" + itf);
    EXPECT_NE(e.find("structure.integrator.rtol: sets CVODE's tolerances (method: cvode, the offline reference); "
                     "sdirk2 is fixed-step"),
              std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  integrator: {method: cvode, newton_iterations: 3}\n" + itf);
    EXPECT_NE(e.find("structure.integrator.newton_iterations: cvode chooses its own steps"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  integrator: {method: cvode, linear_solver: schur}\n" + itf);
    EXPECT_NE(e.find("structure.integrator.linear_solver: schur is for sdirk2 and esdirk3; cvode takes dense or klu"),
              std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  integrator: {method: cvode, rtol: 0}\n" + itf);
    EXPECT_NE(e.find("structure.integrator.rtol"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  integrator: {method: cvode, atol: -1e-9}\n" + itf);
    EXPECT_NE(e.find("structure.integrator.atol"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  damping: {type: rayleigh, ratio: 5 %}\n" + itf);
    EXPECT_NE(e.find("structure.damping.type: rayleigh needs exactly one of 'frequencies' or 'modes'"),
              std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  damping: {type: modal, ratio: [1 %, 2 %, 3 %]}\n" + itf);
    EXPECT_NE(e.find("structure.damping.ratio: modal damping takes 1 ratio or one per mode (2), got 3"),
              std::string::npos) << e;
  }
  {
    auto [e, f] = err("  type: shear_building\n  masses: [1 t, 1 t, 1 t]\n  story_stiffness: [1 kN/mm, 2 kN/mm]\n" + itf);
    EXPECT_NE(e.find(":7: structure.story_stiffness: has 2 values for 3 floors"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  frequency: 1 Hz\n" + itf);
    EXPECT_NE(e.find("structure.frequency: unknown key"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base + "  interfaces: [{site: 0, dofs: [0], cartesian: [x]}, {site: 0, dofs: [1], cartesian: [x]}]\n");
    EXPECT_NE(e.find("structure.interfaces[1].site: site 0 is given twice"), std::string::npos) << e;
  }
  {
    auto [e, f] = err(base);
    EXPECT_NE(e.find("structure.interfaces: is required"), std::string::npos) << e;
  }
}

TEST(ConfigStructure, MatrixMarketSizesAndInfluence) {
  TempYaml y("");
  const auto m3 = y.file("m3.mtx", "%%MatrixMarket matrix coordinate real symmetric\n3 3 3\n1 1 1\n2 2 1\n3 3 1\n");
  const auto k2 = y.file("k2.mtx", "%%MatrixMarket matrix coordinate real symmetric\n% two\n2 2 2\n1 1 1\n2 2 1\n");
  const auto junk = y.file("junk.mtx", "not a matrix\n");
  auto load = [&](const std::string& structure) {
    std::ofstream(y.path()) << "test: {name: t1}\n" + gm() + "structure:\n  type: matrix_market\n" + structure +
                                   "  interfaces: [{site: 0, dofs: [0], cartesian: [x]}]\n";
    return error_of(y.path());
  };
  EXPECT_NE(load("  mass: m3.mtx\n  stiffness: k2.mtx\n  ground_influence: {x: 1}\n")
                .find(":7: structure.stiffness: is 2 x 2, but structure.mass is 3 x 3"),
            std::string::npos);
  EXPECT_NE(load("  mass: junk.mtx\n  stiffness: k2.mtx\n  ground_influence: {x: 1}\n")
                .find("junk.mtx:1: not a Matrix Market coordinate file"),
            std::string::npos);
  EXPECT_NE(load("  mass: m3.mtx\n  stiffness: m3.mtx\n  ground_influence: {x: [1, 1]}\n")
                .find("structure.ground_influence.x: has 2 values for 3 DOFs"),
            std::string::npos);
  EXPECT_NE(load("  mass: m3.mtx\n  stiffness: m3.mtx\n  ground_influence: {y: 1}\n")
                .find("ground_motion.x: structure.type matrix_market is not excited in x (no structure.ground_influence"),
            std::string::npos);
  EXPECT_EQ(load("  mass: m3.mtx\n  stiffness: m3.mtx\n  ground_influence: {x: [1, 0.5, 0]}\n"), "");
}

}  // namespace
}  // namespace marths
