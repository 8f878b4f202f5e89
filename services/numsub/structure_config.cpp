#include "services/numsub/structure_config.hpp"

#include <stdexcept>

#include <fmt/format.h>

namespace marths::numsub {
namespace {

Structure base_structure(const TestDefinition::Structure& s) {
  if (s.type == "shear_building") return make_shear_building(s.masses, s.story_stiffness, s.direction);
  if (s.type == "frame2d") {
    Frame2dSpec f;
    f.bays = s.frame.bays;
    f.stories = s.frame.stories;
    f.bay_width = s.frame.bay_width;
    f.story_height = s.frame.story_height;
    f.E = s.frame.E;
    f.A_col = s.frame.A_col;
    f.I_col = s.frame.I_col;
    f.A_beam = s.frame.A_beam;
    f.I_beam = s.frame.I_beam;
    f.rho_A = s.frame.rho_A;
    f.floor_mass = s.frame.floor_mass;
    return make_frame2d(f);
  }
  if (s.type == "frame3d") {
    Frame3dSpec f;
    f.bays = s.frame.bays;
    f.bays_y = s.frame.bays_y;
    f.stories = s.frame.stories;
    f.bay_width = s.frame.bay_width;
    f.bay_width_y = s.frame.bay_width_y;
    f.story_height = s.frame.story_height;
    f.E = s.frame.E;
    f.G = s.frame.G;
    f.A_col = s.frame.A_col;
    f.I_col = s.frame.I_col;
    f.J_col = s.frame.J_col;
    f.A_beam = s.frame.A_beam;
    f.I_beam = s.frame.I_beam;
    f.J_beam = s.frame.J_beam;
    f.rho_A = s.frame.rho_A;
    f.floor_mass = s.frame.floor_mass;
    return make_frame3d(f);
  }
  if (s.type == "matrix_market") {
    Structure m;
    m.M = read_matrix_market(s.mass_file.string());
    m.K = read_matrix_market(s.stiffness_file.string());
    m.C = s.damping_file.empty() ? SparseMat(m.M.rows(), m.M.cols()) : read_matrix_market(s.damping_file.string());
    m.iota = Eigen::MatrixXd::Zero(m.M.rows(), 3);
    for (int d = 0; d < 3; ++d) {
      const auto& v = s.influence[static_cast<std::size_t>(d)];
      for (std::size_t i = 0; i < v.size(); ++i) m.iota(static_cast<Eigen::Index>(i), d) = v[i];
    }
    return m;
  }
  throw std::invalid_argument("model_from_definition: structure.type " + s.type + " is not a general model");
}

}  // namespace

ModelFromDefinition model_from_definition(const TestDefinition& t) {
  const TestDefinition::Structure& s = t.structure;
  const std::string where = t.file.string() + ": structure";
  ModelFromDefinition out;
  try {
    out.structure = base_structure(s);
    if (out.structure.dofs() != s.dofs) {
      throw std::runtime_error(fmt::format("the model has {} DOFs, the definition was checked for {}",
                                           out.structure.dofs(), s.dofs));
    }
    const auto& d = s.damping;
    if (d.type == "rayleigh") {
      double f1 = d.frequencies_hz[0], f2 = d.frequencies_hz[1];
      if (d.modes[0] > 0) {
        const Modes m = modal_analysis(out.structure);
        f1 = m.omega(d.modes[0] - 1) / (2.0 * M_PI);
        f2 = m.omega(d.modes[1] - 1) / (2.0 * M_PI);
      }
      apply_rayleigh(out.structure, f1, d.ratios[0], f2, d.ratios[1]);
    } else if (d.type == "modal") {
      apply_modal_damping(out.structure, d.ratios);
    }
    out.structure.interfaces.clear();
    for (const auto& i : s.interfaces) {
      Interface b;
      b.name = fmt::format("site {}", i.site);
      const auto nb = static_cast<Eigen::Index>(i.dofs.size());
      for (int dof : i.dofs) b.dofs.push_back(dof);
      b.T = Eigen::MatrixXd::Zero(6, nb);
      for (Eigen::Index r = 0; r < 6; ++r)
        for (Eigen::Index c = 0; c < nb; ++c) b.T(r, c) = i.T[static_cast<std::size_t>(r * nb + c)];
      out.structure.interfaces.push_back(std::move(b));
      out.sites.push_back(i.site);
    }
    out.structure.validate();
    for (const auto& e : s.elements) {
      const DofPair p{e.i, e.j};
      if (e.type == "bilinear") {
        out.elements.bilinear.emplace_back(p, BilinearParams{e.k0, e.fy, e.alpha});
      } else {
        out.elements.bouc_wen.emplace_back(p, BoucWenParams{e.k0, e.alpha, e.A, e.beta, e.gamma, e.n});
      }
    }
    out.elements.validate(out.structure.dofs());
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", where, e.what()));
  }
  const auto& in = s.integrator;
  out.options.method = in.method == "erk4"      ? Method::erk4
                       : in.method == "sdirk2"  ? Method::sdirk2
                       : in.method == "esdirk3" ? Method::esdirk3
                                                : Method::newmark;
  out.options.linear_solver = in.linear_solver == "dense" ? LinearSolverKind::dense
                              : in.linear_solver == "klu" ? LinearSolverKind::klu
                                                          : LinearSolverKind::schur;
  out.options.newton_iterations = in.newton_iterations;
  out.cvode = in.method == "cvode";
  out.cvode_options.rtol = in.rtol;
  out.cvode_options.atol_u = in.atol;
  out.cvode_options.atol_z = in.atol;
  out.cvode_options.atol_v = in.atol_velocity;
  out.cvode_options.linear_solver = out.options.linear_solver;
  std::string how;
  if (in.method == "sdirk2" || in.method == "esdirk3") {
    how = fmt::format(" ({}, {} Newton iterations)", in.linear_solver, in.newton_iterations);
  } else if (in.method == "newmark") {
    how = fmt::format(" (average acceleration, sparse LDL^T, {} Newton iterations)", in.newton_iterations);
  } else if (in.method == "cvode") {
    how = fmt::format(" (offline reference: BDF, {}, rtol {:g}, atol {:g}, atol_velocity {:g})", in.linear_solver,
                      in.rtol, in.atol, in.atol_velocity);
  }
  out.description = fmt::format("{} with {} DOFs, {} damping, {} bilinear and {} Bouc-Wen elements, {} interface(s); {}{}",
                                s.type, out.structure.dofs(), s.damping.type, out.elements.bilinear.size(),
                                out.elements.bouc_wen.size(), out.sites.size(), in.method, how);
  return out;
}

}  // namespace marths::numsub
