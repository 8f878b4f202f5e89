// The `structure` and `ground_motion` sections of a test definition: the
// numerical substructure's model, damping, hysteretic elements, integrator and
// experimental interfaces, and up to three ground-motion components. Checked
// here, where the file and line are known; the numsub service builds the
// matrices from these values (services/numsub/structure_config.cpp).
#include <fstream>
#include <sstream>

#include "common/config_fields.hpp"

namespace marths {

const TestDefinition::Structure::Interface* TestDefinition::Structure::interface_of_site(int site_id) const {
  for (const Interface& i : interfaces)
    if (i.site == site_id) return &i;
  return nullptr;
}

namespace config_detail {
namespace {

const char* const kDirection[3] = {"x", "y", "z"};
const char* const kCartesian[6] = {"x", "y", "z", "rx", "ry", "rz"};

int parse_direction(Fields& f, const std::string& key) {
  const YAML::Node n = f.raw(key);
  if (!n) return 0;
  const std::string v = n.IsScalar() ? n.as<std::string>() : "";
  if (v == "x" || v == "0") return 0;
  if (v == "y" || v == "1") return 1;
  if (v == "z" || v == "2") return 2;
  f.fail(f.field(key), fmt::format("'{}' is not a direction (x, y or z)", v), n);
}

// One value or a list; each entry checked like Fields::number.
std::vector<double> list(Fields& f, const std::string& key, const std::string& dimension, double lo, double hi,
                         bool lo_open = false) {
  const YAML::Node n = f.raw(key);
  if (!n) return {};
  auto one = [&](const YAML::Node& e, const std::string& field) {
    const double v = f.quantity(e, dimension, field);
    if (!std::isfinite(v) || (lo_open ? v <= lo : v < lo) || v > hi) {
      f.fail(field, fmt::format("{:g} is outside {}{:g}, {:g}] (SI units)", v, lo_open ? "(" : "[", lo, hi), e);
    }
    return v;
  };
  if (n.IsScalar()) return {one(n, f.field(key))};
  if (!n.IsSequence() || n.size() == 0) f.fail(f.field(key), "must be a value or a non-empty list of values", n);
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) out.push_back(one(n[i], fmt::format("{}[{}]", f.field(key), i)));
  return out;
}

int dof_index(const Fields& f, const YAML::Node& n, const std::string& field, int dofs, int lo) {
  const std::string s = n.IsScalar() ? n.as<std::string>() : std::string();
  int v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size()) {
    f.fail(field, fmt::format("'{}' is not a DOF index (an integer)", s), n);
  }
  if (v < lo || v >= dofs) {
    f.fail(field, fmt::format("DOF {} is outside [{}, {}] (the model has {} DOFs, numbered from 0)", v, lo,
                              dofs - 1, dofs),
           n);
  }
  return v;
}

// The size from a Matrix Market header ("%%MatrixMarket matrix coordinate
// real general|symmetric", then "rows cols nnz"); the entries are read by
// numsub. Names the field and the file's line on a bad header.
int matrix_market_size(Fields& f, const std::string& key, const std::filesystem::path& p) {
  std::ifstream in(p);
  std::string line;
  int lineno = 0;
  if (!in || !std::getline(in, line)) f.fail(f.field(key), fmt::format("cannot read '{}'", p.string()), f.raw(key));
  ++lineno;
  if (line.rfind("%%MatrixMarket matrix coordinate", 0) != 0) {
    f.fail(f.field(key), fmt::format("{}:1: not a Matrix Market coordinate file (header '{}')", p.string(), line),
           f.raw(key));
  }
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '%') continue;
    std::istringstream ls(line);
    long rows = 0, cols = 0, nnz = 0;
    if (!(ls >> rows >> cols >> nnz) || rows <= 0 || rows != cols || rows > 10000000) {
      f.fail(f.field(key), fmt::format("{}:{}: '{}' is not the size line of a square matrix (rows cols nnz)",
                                       p.string(), lineno, line),
             f.raw(key));
    }
    return static_cast<int>(rows);
  }
  f.fail(f.field(key), fmt::format("{}: no size line", p.string()), f.raw(key));
}

using Structure = TestDefinition::Structure;

void parse_frame(Fields& f, Structure& s, bool three_d) {
  Structure::Frame& fr = s.frame;
  fr.bays = static_cast<int>(f.integer("bays", 1, 1, 1000));
  if (three_d) fr.bays_y = static_cast<int>(f.integer("bays_y", 1, 1, 1000));
  fr.stories = static_cast<int>(f.integer("stories", 1, 1, 1000));
  fr.bay_width = f.number("bay_width", fr.bay_width, "length", 0.0, 1000.0, true);
  if (three_d) fr.bay_width_y = f.number("bay_width_y", fr.bay_width_y, "length", 0.0, 1000.0, true);
  fr.story_height = f.number("story_height", fr.story_height, "length", 0.0, 1000.0, true);
  fr.E = f.number("E", fr.E, "number", 0.0, 1e13, true);
  if (three_d) fr.G = f.number("G", fr.G, "number", 0.0, 1e13, true);
  fr.A_col = f.number("A_col", fr.A_col, "number", 0.0, 100.0, true);
  fr.I_col = f.number("I_col", fr.I_col, "number", 0.0, 100.0, true);
  fr.A_beam = f.number("A_beam", fr.A_beam, "number", 0.0, 100.0, true);
  fr.I_beam = f.number("I_beam", fr.I_beam, "number", 0.0, 100.0, true);
  if (three_d) {
    fr.J_col = f.number("J_col", fr.J_col, "number", 0.0, 100.0, true);
    fr.J_beam = f.number("J_beam", fr.J_beam, "number", 0.0, 100.0, true);
  }
  fr.rho_A = f.number("rho_A", fr.rho_A, "number", 0.0, 1e6, true);
  fr.floor_mass = f.number("floor_mass", fr.floor_mass, "mass", 0.0, 1e9);
  const long long nodes = static_cast<long long>(fr.stories) * (fr.bays + 1) * (three_d ? fr.bays_y + 1 : 1);
  const long long dofs = nodes * (three_d ? 6 : 3);
  if (dofs > 2000000) f.fail(f.field("stories"), fmt::format("the frame would have {} DOFs (at most 2000000)", dofs));
  s.dofs = static_cast<int>(dofs);
}

void parse_damping(Fields& top, Structure& s) {
  if (!top.has("damping")) return;
  Fields f = top.sub("damping");
  Structure::Damping& d = s.damping;
  d.type = f.text("type", "none", {"none", "rayleigh", "modal"});
  if (d.type == "none") {
    f.finish();
    return;
  }
  if (!s.damping_file.empty()) {
    f.fail(f.field("type"), fmt::format("'{}' and a damping matrix file are both given; choose one", d.type),
           f.raw("type"));
  }
  if (!f.has("ratio")) f.fail(f.field("ratio"), "is required (one value, or one per mode)");
  d.ratios = list(f, "ratio", "ratio", 0.0, 0.99);
  if (d.type == "rayleigh") {
    if (d.ratios.size() == 1) d.ratios.push_back(d.ratios[0]);
    if (d.ratios.size() != 2) {
      f.fail(f.field("ratio"), fmt::format("Rayleigh damping takes 1 or 2 ratios, got {}", d.ratios.size()),
             f.raw("ratio"));
    }
    const bool by_freq = f.has("frequencies"), by_mode = f.has("modes");
    if (by_freq == by_mode) f.fail(f.field("type"), "rayleigh needs exactly one of 'frequencies' or 'modes'");
    if (by_freq) {
      const std::vector<double> fr = list(f, "frequencies", "frequency", 0.0, 1e6, true);
      if (fr.size() != 2 || fr[0] >= fr[1]) {
        f.fail(f.field("frequencies"), "must be two increasing frequencies [f1, f2]", f.raw("frequencies"));
      }
      d.frequencies_hz = {fr[0], fr[1]};
    } else {
      const YAML::Node n = f.raw("modes");
      if (!n.IsSequence() || n.size() != 2) f.fail(f.field("modes"), "must be two mode numbers [m1, m2]", n);
      for (std::size_t i = 0; i < 2; ++i) {
        d.modes[i] = dof_index(f, n[i], fmt::format("{}[{}]", f.field("modes"), i), s.dofs + 1, 1);
      }
      if (d.modes[0] >= d.modes[1]) f.fail(f.field("modes"), "must be two increasing mode numbers", n);
      if (s.dofs > 3000) {
        f.fail(f.field("modes"), fmt::format("needs a dense eigen-analysis, limited to 3000 DOFs (the model has {}); "
                                             "give 'frequencies'", s.dofs), n);
      }
    }
  } else {
    if (d.ratios.size() != 1 && d.ratios.size() != static_cast<std::size_t>(s.dofs)) {
      f.fail(f.field("ratio"), fmt::format("modal damping takes 1 ratio or one per mode ({}), got {}", s.dofs,
                                           d.ratios.size()), f.raw("ratio"));
    }
    if (s.dofs > 3000) {
      f.fail(f.field("type"), fmt::format("modal damping is dense, limited to 3000 DOFs (the model has {}); use "
                                          "rayleigh", s.dofs), f.raw("type"));
    }
  }
  f.finish();
}

void parse_elements(Fields& top, Structure& s) {
  const YAML::Node n = top.raw("elements");
  if (!n) return;
  if (!n.IsSequence()) top.fail(top.field("elements"), "must be a list of elements", n);
  for (std::size_t k = 0; k < n.size(); ++k) {
    Fields f(n[k], fmt::format("{}[{}]", top.field("elements"), k), top.file());
    Structure::Element e;
    e.type = f.text("type", "", {"bilinear", "bouc_wen"});
    if (e.type.empty()) f.fail(f.field("type"), "is required (bilinear or bouc_wen)", n[k]);
    const YAML::Node dofs = f.raw("dofs");
    if (!dofs) f.fail(f.field("dofs"), "is required: [i] (to the ground) or [i, j]", n[k]);
    if (!dofs.IsSequence() || dofs.size() < 1 || dofs.size() > 2) {
      f.fail(f.field("dofs"), "must be [i] (to the ground) or [i, j]", dofs);
    }
    e.i = dof_index(f, dofs[0], f.field("dofs") + "[0]", s.dofs, 0);
    if (dofs.size() == 2) {
      e.j = dof_index(f, dofs[1], f.field("dofs") + "[1]", s.dofs, 0);
      if (e.j == e.i) f.fail(f.field("dofs"), fmt::format("connects DOF {} to itself", e.i), dofs);
    }
    e.k0 = f.number("k0", 0.0, "stiffness", 0.0, 1e13, true);
    if (!f.has("k0")) f.fail(f.field("k0"), "is required (initial stiffness)", n[k]);
    e.alpha = f.number("alpha", 0.0, "number", 0.0, 0.999999);
    if (e.type == "bilinear") {
      if (!f.has("fy")) f.fail(f.field("fy"), "is required (yield force)", n[k]);
      e.fy = f.number("fy", 0.0, "force", 0.0, 1e12, true);
    } else {
      e.A = f.number("A", 1.0, "number", 0.0, 1e6, true);
      e.beta = f.number("beta", 0.0, "number", -1e12, 1e12);
      e.gamma = f.number("gamma", 0.0, "number", -1e12, 1e12);
      e.n = f.number("n", 1.0, "number", 1.0, 100.0);
      if (e.beta + e.gamma <= 0.0) {
        f.fail(f.field("beta"), fmt::format("beta + gamma = {:g} must be > 0 for a bounded hysteresis", e.beta + e.gamma),
               n[k]);
      }
    }
    f.finish();
    s.elements.push_back(e);
  }
}

void parse_integrator(Fields& top, Structure& s) {
  Fields f = top.sub("integrator");
  Structure::Integrator& in = s.integrator;
  in.method = f.text("method", "erk4", {"erk4", "sdirk2", "esdirk3", "newmark", "cvode"});
  const bool rk_implicit = in.method == "sdirk2" || in.method == "esdirk3";
  in.linear_solver = f.text("linear_solver", "klu", {"dense", "klu", "schur"});
  in.newton_iterations = static_cast<int>(f.integer("newton_iterations", 3, 1, 50));
  in.rtol = f.number("rtol", in.rtol, "number", 1e-14, 1e-3);
  in.atol = f.number("atol", in.atol, "number", 0.0, 1.0, true);
  in.atol_velocity = f.number("atol_velocity", in.atol_velocity, "number", 0.0, 1.0, true);
  if (in.method == "erk4" && (f.has("linear_solver") || f.has("newton_iterations"))) {
    f.fail(f.field("method"), "erk4 is explicit: linear_solver and newton_iterations apply to sdirk2 and esdirk3",
           f.raw("method"));
  }
  if (in.method == "newmark" && f.has("linear_solver")) {
    f.fail(f.field("linear_solver"),
           "newmark factors M 4/dt^2 + C 2/dt + K itself (sparse LDL^T); linear_solver applies to sdirk2, esdirk3 "
           "and cvode",
           f.raw("linear_solver"));
  }
  if (in.method == "cvode" && f.has("newton_iterations")) {
    f.fail(f.field("newton_iterations"),
           "cvode chooses its own steps and iterations from rtol and atol; newton_iterations applies to the "
           "fixed-step methods",
           f.raw("newton_iterations"));
  }
  for (const char* key : {"rtol", "atol", "atol_velocity"}) {
    if (in.method != "cvode" && f.has(key)) {
      f.fail(f.field(key),
             fmt::format("sets CVODE's tolerances (method: cvode, the offline reference); {} is fixed-step", in.method),
             f.raw(key));
    }
  }
  if (in.method == "cvode" && in.linear_solver == "schur") {
    f.fail(f.field("linear_solver"), "schur is for sdirk2 and esdirk3; cvode takes dense or klu",
           f.raw("linear_solver"));
  }
  if (in.linear_solver == "schur" && !s.elements.empty()) {
    f.fail(f.field("linear_solver"), "schur condenses linear models only; with elements use dense or klu",
           f.raw("linear_solver"));
  }
  if (in.linear_solver == "dense" && (rk_implicit || in.method == "cvode") && 2 * s.dofs > 4000) {
    f.fail(f.field("linear_solver"), fmt::format("dense is limited to 4000 states ({} DOFs give {}); use klu{}",
                                                 s.dofs, 2 * s.dofs, rk_implicit ? " or schur" : ""),
           f.raw("linear_solver"));
  }
  f.finish();
}

void parse_interfaces(Fields& top, Structure& s, int test_site) {
  const YAML::Node n = top.raw("interfaces");
  if (!n || !n.IsSequence() || n.size() == 0) {
    top.fail(top.field("interfaces"), "is required: a list of experimental interfaces (site, dofs, cartesian or "
             "transformation)", n);
  }
  for (std::size_t k = 0; k < n.size(); ++k) {
    Fields f(n[k], fmt::format("{}[{}]", top.field("interfaces"), k), top.file());
    Structure::Interface i;
    if (!f.has("site")) f.fail(f.field("site"), "is required (the site key of its Target/Restoring)", n[k]);
    i.site = static_cast<int>(f.integer("site", 0, 0, 1000000));
    if (s.interface_of_site(i.site)) f.fail(f.field("site"), fmt::format("site {} is given twice", i.site), f.raw("site"));
    const YAML::Node dofs = f.raw("dofs");
    if (!dofs || !dofs.IsSequence() || dofs.size() == 0 || dofs.size() > 6) {
      f.fail(f.field("dofs"), "is required: a list of 1 to 6 model DOFs (0-based)", dofs ? dofs : n[k]);
    }
    for (std::size_t b = 0; b < dofs.size(); ++b) {
      const int d = dof_index(f, dofs[b], fmt::format("{}[{}]", f.field("dofs"), b), s.dofs, 0);
      if (std::find(i.dofs.begin(), i.dofs.end(), d) != i.dofs.end()) {
        f.fail(f.field("dofs"), fmt::format("DOF {} is listed twice", d), dofs[b]);
      }
      i.dofs.push_back(d);
    }
    const std::size_t nb = i.dofs.size();
    i.T.assign(6 * nb, 0.0);
    const bool cart = f.has("cartesian"), tr = f.has("transformation");
    if (cart == tr) f.fail(f.field("dofs"), "give exactly one of 'cartesian' (one name per DOF) or 'transformation' (6 rows)", n[k]);
    if (cart) {
      // T is a selection: model DOF b drives Cartesian DOF c.
      const YAML::Node c = f.raw("cartesian");
      if (!c.IsSequence() || c.size() != nb) {
        f.fail(f.field("cartesian"), fmt::format("must list one of x y z rx ry rz per DOF ({})", nb), c);
      }
      std::set<int> seen;
      for (std::size_t b = 0; b < nb; ++b) {
        const std::string name = c[b].IsScalar() ? c[b].as<std::string>() : "";
        const auto it = std::find_if(std::begin(kCartesian), std::end(kCartesian),
                                     [&](const char* x) { return name == x; });
        if (it == std::end(kCartesian)) {
          f.fail(fmt::format("{}[{}]", f.field("cartesian"), b), fmt::format("'{}' is not one of x y z rx ry rz", name), c[b]);
        }
        const int row = static_cast<int>(it - std::begin(kCartesian));
        if (!seen.insert(row).second) f.fail(f.field("cartesian"), fmt::format("'{}' is given twice", name), c[b]);
        i.T[static_cast<std::size_t>(row) * nb + b] = 1.0;
      }
    } else {
      // x_cart = T u_b: six rows (x y z rx ry rz) of one coefficient per DOF.
      const YAML::Node T = f.raw("transformation");
      if (!T.IsSequence() || T.size() != 6) {
        f.fail(f.field("transformation"), fmt::format("must be 6 rows (x y z rx ry rz) of {} numbers", nb), T);
      }
      double norm = 0.0;
      for (std::size_t r = 0; r < 6; ++r) {
        if (!T[r].IsSequence() || T[r].size() != nb) {
          f.fail(fmt::format("{}[{}]", f.field("transformation"), r), fmt::format("must have {} numbers (one per DOF)", nb), T[r]);
        }
        for (std::size_t b = 0; b < nb; ++b) {
          const std::string field = fmt::format("{}[{}][{}]", f.field("transformation"), r, b);
          const double v = f.quantity(T[r][b], "number", field);
          if (!std::isfinite(v) || std::abs(v) > 1e6) f.fail(field, fmt::format("{:g} is not a finite coefficient", v), T[r][b]);
          i.T[r * nb + b] = v;
          norm += v * v;
        }
      }
      if (norm == 0.0) f.fail(f.field("transformation"), "is all zero: the interface would move nothing", T);
    }
    f.finish();
    s.interfaces.push_back(std::move(i));
  }
  if (!s.interface_of_site(test_site)) {
    std::vector<int> sites;
    for (const auto& i : s.interfaces) sites.push_back(i.site);
    top.fail("test.site", fmt::format("{} is not the site of any of structure.interfaces (sites: {})", test_site,
                                      fmt::join(sites, ", ")));
  }
}

}  // namespace

void parse_ground_motion(Fields& top, TestDefinition& t, const std::filesystem::path& base) {
  Fields f = top.sub("ground_motion");
  const bool per_direction = f.has("x") || f.has("y") || f.has("z");
  if (!per_direction) {
    TestDefinition::GroundMotionDef g;
    g.file = f.path("file", base, "a PEER AT2 or csv record", true);
    g.scale = f.number("scale", 1.0, "ratio", -100.0, 100.0);
    g.direction = parse_direction(f, "direction");
    t.ground_motions = {g};
  } else {
    if (f.has("file") || f.has("scale") || f.has("direction")) {
      f.fail(f.field("file"), "give either file/scale/direction (one component) or x/y/z sections, not both");
    }
    t.ground_motions.clear();
    for (int d = 0; d < 3; ++d) {
      if (!f.has(kDirection[d])) continue;
      Fields g = f.sub(kDirection[d]);
      TestDefinition::GroundMotionDef c;
      c.file = g.path("file", base, "a PEER AT2 or csv record", true);
      c.scale = g.number("scale", 1.0, "ratio", -100.0, 100.0);
      c.direction = d;
      g.finish();
      t.ground_motions.push_back(c);
    }
  }
  f.finish();
  t.ground_motion = t.ground_motions.front();
}

void store_resolved_paths(YAML::Node root, const TestDefinition& t) {
  const YAML::Node& r = root;
  const bool single = r["ground_motion"] && r["ground_motion"]["file"];
  if (single) {
    root["ground_motion"]["file"] = t.ground_motion.file.string();
  } else {
    for (const auto& g : t.ground_motions) root["ground_motion"][kDirection[g.direction]]["file"] = g.file.string();
  }
  const Structure& s = t.structure;
  if (!s.mass_file.empty()) root["structure"]["mass"] = s.mass_file.string();
  if (!s.stiffness_file.empty()) root["structure"]["stiffness"] = s.stiffness_file.string();
  if (!s.damping_file.empty()) root["structure"]["damping_matrix"] = s.damping_file.string();
}

void parse_structure(Fields& top, TestDefinition& t, const std::filesystem::path& base) {
  Fields f = top.sub("structure");
  Structure& s = t.structure;
  s.type = f.text("type", "sdof", {"sdof", "shear_building", "frame2d", "frame3d", "matrix_market"});
  if (s.type == "sdof") {
    s.frequency_hz = f.number("frequency", 1.0, "frequency", 0.0, 1000.0, true);
    s.damping_ratio = f.number("damping_ratio", 0.05, "ratio", 0.0, 0.99);
    s.stiffness = f.number("stiffness", 19902.6, "stiffness", 0.0, 1e12, true);
    s.physical_stiffness = f.number("physical_stiffness", s.stiffness, "stiffness", 0.0, 1e12);
    f.finish();
    if (t.ground_motions.size() != 1) {
      top.fail("ground_motion", "structure.type sdof takes one ground-motion component (file, scale, direction)");
    }
    s.dofs = 1;
    TestDefinition::Structure::Interface i;
    i.site = t.site;
    i.dofs = {0};
    i.T.assign(6, 0.0);
    i.T[static_cast<std::size_t>(t.ground_motion.direction)] = 1.0;
    s.interfaces = {i};
    return;
  }
  if (s.type == "shear_building") {
    const int stories = static_cast<int>(f.integer("stories", 0, 1, 1000000));
    if (!f.has("masses")) f.fail(f.field("masses"), "is required (kg per floor: one value or a list)");
    if (!f.has("story_stiffness")) f.fail(f.field("story_stiffness"), "is required (N/m per story: one value or a list)");
    s.masses = list(f, "masses", "mass", 0.0, 1e9, true);
    s.story_stiffness = list(f, "story_stiffness", "stiffness", 0.0, 1e13, true);
    const std::size_t n = stories > 0 ? static_cast<std::size_t>(stories)
                                      : std::max(s.masses.size(), s.story_stiffness.size());
    for (auto [key, v] : {std::pair<const char*, std::vector<double>*>{"masses", &s.masses},
                           std::pair<const char*, std::vector<double>*>{"story_stiffness", &s.story_stiffness}}) {
      if (v->size() == 1) v->assign(n, v->front());
      if (v->size() != n) {
        f.fail(f.field(key), fmt::format("has {} values for {} floors (give one value or one per floor)", v->size(), n),
               f.raw(key));
      }
    }
    s.direction = parse_direction(f, "direction");
    s.dofs = static_cast<int>(n);
    s.influence[static_cast<std::size_t>(s.direction)].assign(n, 1.0);
  } else if (s.type == "frame2d" || s.type == "frame3d") {
    parse_frame(f, s, s.type == "frame3d");
  } else {
    s.mass_file = f.path("mass", base, "Matrix Market file of M", true);
    s.stiffness_file = f.path("stiffness", base, "Matrix Market file of K", true);
    s.damping_file = f.path("damping_matrix", base, "", false);
    s.dofs = matrix_market_size(f, "mass", s.mass_file);
    for (const char* key : {"stiffness", "damping_matrix"}) {
      const std::filesystem::path& p = std::string(key) == "stiffness" ? s.stiffness_file : s.damping_file;
      if (p.empty()) continue;
      if (const int m = matrix_market_size(f, key, p); m != s.dofs) {
        f.fail(f.field(key), fmt::format("is {} x {}, but structure.mass is {} x {}", m, m, s.dofs, s.dofs), f.raw(key));
      }
    }
    // iota: per direction, 1 (every DOF) or one coefficient per DOF.
    if (!f.has("ground_influence")) {
      f.fail(f.field("ground_influence"), "is required: per direction x/y/z, 1 (all DOFs) or one value per DOF");
    }
    Fields g = f.sub("ground_influence");
    for (int d = 0; d < 3; ++d) {
      if (!g.has(kDirection[d])) continue;
      std::vector<double> v = list(g, kDirection[d], "number", -1e6, 1e6);
      if (v.size() == 1) v.assign(static_cast<std::size_t>(s.dofs), v.front());
      if (v.size() != static_cast<std::size_t>(s.dofs)) {
        g.fail(g.field(kDirection[d]), fmt::format("has {} values for {} DOFs", v.size(), s.dofs), g.raw(kDirection[d]));
      }
      s.influence[static_cast<std::size_t>(d)] = std::move(v);
    }
    g.finish();
  }
  for (const auto& gm : t.ground_motions) {
    // A 2D frame lies in the x-z plane; the generators build their own iota.
    const bool excited = s.type == "frame3d"   ? true
                         : s.type == "frame2d" ? gm.direction != 1
                                             : !s.influence[static_cast<std::size_t>(gm.direction)].empty();
    if (!excited) {
      top.fail(fmt::format("ground_motion.{}", kDirection[gm.direction]),
               fmt::format("structure.type {} is not excited in {}{}", s.type, kDirection[gm.direction],
                           s.type == "matrix_market" ? " (no structure.ground_influence for it)" : ""));
    }
  }
  parse_damping(f, s);
  parse_elements(f, s);
  parse_integrator(f, s);
  parse_interfaces(f, s, t.site);
  f.finish();
}

}  // namespace config_detail
}  // namespace marths
