// What an accepted test definition must satisfy (the fuzz targets of the
// YAML text and of --set): the bounds config.hpp documents, an interface for
// the service's site, and a canonical form (a run's test.yaml, which every
// service of the run loads) that loads again to the same hash.
#pragma once

#include "common/config.hpp"
#include "tests/fuzz/fuzz_common.hpp"

namespace marths::fuzz {

inline void check_definition(const TestDefinition& t) {
  require(!t.name.empty() && t.name.size() <= 31, "test.name '" + t.name + "'");
  require(t.sim_rate_hz >= 1.0 && t.sim_rate_hz <= 1e5, "rates.simulation");
  require(t.control_rate_hz >= t.sim_rate_hz && t.control_rate_hz <= 1e5, "rates.control");
  require(t.time_scale >= 1.0 && t.time_scale <= 1e4, "rates.time_scale");
  require(t.ticks_per_step() >= 1, "ticks_per_step " + std::to_string(t.ticks_per_step()));
  require(std::isfinite(t.duration_s) && t.duration_s >= 0.0, "test.duration");
  require(!t.ground_motions.empty() && t.ground_motions.size() <= 3, "ground_motions");
  for (const auto& g : t.ground_motions) {
    require(std::isfinite(g.scale) && g.direction >= 0 && g.direction <= 2, "ground_motion");
    require(g.file.is_absolute(), "ground_motion.file is not absolute");
  }
  const auto& s = t.structure;
  require(s.dofs >= 1, "structure.dofs " + std::to_string(s.dofs));
  require(s.interface_of_site(t.site) != nullptr, "no interface for test.site");
  for (const auto& i : s.interfaces) {
    require(!i.dofs.empty() && i.dofs.size() <= 6 && i.T.size() == 6 * i.dofs.size(), "interface size");
    for (int d : i.dofs) require(d >= 0 && d < s.dofs, "interface DOF " + std::to_string(d));
    for (double v : i.T) require_finite(v, "interface T");
  }
  for (const auto& e : s.elements) {
    require(e.i >= 0 && e.i < s.dofs && e.j < s.dofs && e.j != e.i, "element DOFs");
  }
  for (double v : t.controller.stroke_limit) require(std::isfinite(v) && v > 0.0, "controller.stroke_limit");
  for (double v : t.controller.pose_limit) require(std::isfinite(v) && v > 0.0, "controller.pose_limit");
  require(std::isfinite(t.controller.velocity_limit) && t.controller.velocity_limit > 0.0, "controller.velocity_limit");
  require(std::isfinite(t.controller.slow_down_time_s) && t.controller.slow_down_time_s > 0.0,
          "controller.slow_down_time");
  for (const auto* c : {&t.plant.stroke, &t.plant.force, &t.plant.ext}) {
    require(c->bits >= 2 && c->bits <= 24, "plant sensor bits");
    for (int k = 0; k < 6; ++k) {
      require(std::isfinite(c->range[k]) && c->range[k] > 0.0, "plant sensor range");
      require(std::isfinite(c->noise_std[k]) && c->noise_std[k] >= 0.0, "plant sensor noise");
    }
  }
  require(!t.canonical_yaml.empty(), "no canonical YAML");

  // The run writes the canonical form; every service loads it.
  const std::filesystem::path resolved = work_dir() / "resolved.yaml";
  {
    std::ofstream out(resolved, std::ios::trunc);
    out << t.canonical_yaml << '\n';
  }
  TestDefinition again;
  try {
    again = load_test(resolved);
  } catch (const ConfigError& e) {
    fail(std::string("the canonical form of an accepted definition does not load: ") + e.what() + "\n---\n" +
         t.canonical_yaml);
  }
  require(again.hash == t.hash, "the canonical form loads to another hash\n---\n" + t.canonical_yaml);
}

// The files a definition refers to, relative to it (the corpora's names).
inline void definition_fixtures() {
  // A short record (2 s of a 2 Hz sine at 0.01 s): the definition hashes
  // every file it names, and a whole record would be most of each run.
  if (!std::filesystem::exists(work_dir() / "record.AT2")) {
    std::ofstream out(work_dir() / "record.AT2");
    out << "PEER NGA STRONG MOTION DATABASE RECORD\nfuzz fixture\nACCELERATION TIME SERIES IN UNITS OF G\n"
           "NPTS=    200, DT=   .0100 SEC\n";
    for (int i = 0; i < 200; ++i) out << 0.1 * std::sin(0.04 * M_PI * i) << (i % 5 == 4 ? "\n" : " ");
  }
  fixture("ground_motions/elcentro_chopra_0p02s.csv", "record.csv");
  fixture("lbcb/small_lbcb_pin_positions_in.txt", "pins.txt");
  fixture("lbcb/small_lbcb_calibration.yaml", "calibration.yaml");
  fixture("models/paper-sdof-model.json", "model.json");
  fixture("structures/benchmark_3dof_M_case1.mtx", "M.mtx");
  fixture("structures/benchmark_3dof_K.mtx", "K.mtx");
  fixture("structures/multiaxial_slab_M.mtx", "slab_M.mtx");
  fixture("structures/multiaxial_slab_K.mtx", "slab_K.mtx");
}

}  // namespace marths::fuzz
