#include "common/config.hpp"
#include "common/udp/layout.hpp"
#include "common/udp/socket.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include <arpa/inet.h>
#include <netinet/in.h>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "common/config_fields.hpp"

namespace marths {
namespace {

using config_detail::Fields;
using config_detail::override_keys;

struct Unit {
  const char* name;
  double factor;
};

// Units accepted per dimension; the first is the SI unit named in messages.
const std::map<std::string, std::vector<Unit>>& unit_table() {
  static const std::map<std::string, std::vector<Unit>> table = {
      {"length", {{"m", 1.0}, {"mm", 1e-3}, {"cm", 1e-2}, {"in", 0.0254}}},
      {"stiffness",
       {{"N/m", 1.0}, {"N/mm", 1e3}, {"kN/m", 1e3}, {"kN/mm", 1e6}, {"kip/in", 175126.8}}},
      {"frequency", {{"Hz", 1.0}, {"kHz", 1e3}}},
      {"force", {{"N", 1.0}, {"kN", 1e3}, {"kip", 4448.222}}},
      {"mass", {{"kg", 1.0}, {"t", 1e3}}},
      {"damping", {{"N*s/m", 1.0}, {"N s/m", 1.0}, {"Ns/m", 1.0}, {"kN*s/m", 1e3}, {"N*s/mm", 1e3}}},
      {"time", {{"s", 1.0}, {"ms", 1e-3}}},
      {"velocity", {{"m/s", 1.0}, {"mm/s", 1e-3}}},
      {"acceleration", {{"m/s^2", 1.0}, {"mm/s^2", 1e-3}}},
      {"ratio", {{"%", 0.01}}},
      {"angle", {{"rad", 1.0}, {"deg", M_PI / 180.0}}},
      {"rot_stiffness", {{"N*m/rad", 1.0}, {"kN*m/rad", 1e3}}},
      {"inertia", {{"kg*m^2", 1.0}}},
      {"rot_damping", {{"N*m*s/rad", 1.0}}},
      {"moment", {{"N*m", 1.0}, {"N m", 1.0}, {"Nm", 1.0}, {"kN*m", 1e3}, {"kN m", 1e3}}},
      {"level", {{"dB", 1.0}}},
      {"number", {}},
  };
  return table;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

}  // namespace

double noise_std_from_snr(double range, double snr_db) {
  return range / std::sqrt(2.0) * std::pow(10.0, -snr_db / 20.0);
}

namespace {

// Fields and override_keys() live in common/config_fields.hpp (shared with the
// structure and ground-motion readers in config_structure.cpp).

void apply_override(YAML::Node root, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw ConfigError(fmt::format("--set '{}': expected key.path=value", assignment));
  }
  const std::string key = trim(assignment.substr(0, eq));
  const std::string value = assignment.substr(eq + 1);
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) {
    if (p.empty()) throw ConfigError(fmt::format("--set '{}': empty key component", assignment));
    parts.push_back(p);
  }
  if (parts.empty()) throw ConfigError(fmt::format("--set '{}': expected key.path=value", assignment));
  // Walk down with fresh handles: YAML::Node assignment would alias nodes.
  std::vector<YAML::Node> chain{root};
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node next = chain.back()[parts[i]];
    if (next && !next.IsMap()) {
      throw ConfigError(fmt::format("--set '{}': '{}' is a value, not a section", assignment, parts[i]));
    }
    chain.push_back(next);
  }
  YAML::Node parsed;
  try {
    parsed = YAML::Load(value);
  } catch (const YAML::Exception& e) {
    throw ConfigError(fmt::format("--set '{}': value is not valid YAML: {}", assignment, e.msg));
  }
  chain.back()[parts.back()] = parsed;
  // Keys that say one thing two ways: setting one drops the other, so the
  // resolved definition (a run's test.yaml) holds only what was set.
  static const std::vector<std::pair<std::string, std::string>> kAlternatives = {{"noise_std", "snr"},
                                                                                 {"snr", "noise_std"}};
  for (const auto& [set, other] : kAlternatives) {
    if (parts.back() == set && parts.size() > 1 && chain.back()[other]) chain.back().remove(other);
  }
  override_keys().insert(key);
}

// Paper Table 1: x +-50.8 mm, y and z +-25.4 mm, rotations +-16/12/12 deg.
const Array6 kTable1Pose{0.0508, 0.0254, 0.0254, 16.0 * M_PI / 180.0, 12.0 * M_PI / 180.0, 12.0 * M_PI / 180.0};

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

std::uint64_t file_hash(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw ConfigError(fmt::format("{}: cannot read it to hash the test definition", p.string()));
  std::stringstream ss;
  ss << in.rdbuf();
  return fnv1a(ss.str());
}

// The hash of what a test means, not of where its files are: hosts hold the
// same record and pin file under different folders, and must still agree.
// Every value as written (after --set), with each referenced file replaced by
// a hash of its bytes, so a different record under the same name disagrees.
// test.site is left out: it names which interface a service serves, not the
// test, and the services of every site (--set test.site=N) must agree.
std::uint64_t content_hash(const YAML::Node& root, const TestDefinition& t) {
  std::map<std::string, std::string> by_content;  // absolute path -> hash of its bytes
  auto add = [&](const std::filesystem::path& p) {
    if (!p.empty()) by_content.emplace(p.string(), fmt::format("fnv1a:{:016x}", file_hash(p)));
  };
  add(t.ground_motion.file);
  for (const auto& g : t.ground_motions) add(g.file);
  add(t.plant.lbcb.pins);
  add(t.controller.calibration);
  add(t.controller.model);
  add(t.instrument.log);
  add(t.structure.mass_file);
  add(t.structure.stiffness_file);
  add(t.structure.damping_file);
  YAML::Node c = YAML::Clone(root);
  if (c["test"] && c["test"].IsMap()) c["test"].remove("site");
  // Every scalar that names a referenced file, wherever the schema puts it.
  std::function<void(YAML::Node)> replace = [&](YAML::Node n) {
    if (n.IsScalar()) {
      const auto it = by_content.find(n.Scalar());
      if (it != by_content.end()) n = it->second;
    } else if (n.IsMap()) {
      for (auto kv : n) replace(kv.second);
    } else if (n.IsSequence()) {
      for (auto e : n) replace(e);
    }
  };
  replace(c);
  YAML::Emitter out;
  out << c;
  return fnv1a(out.c_str());
}

}  // namespace

int TestDefinition::ticks_per_step() const {
  return static_cast<int>(std::lround(control_rate_hz / sim_rate_hz * time_scale));
}

double parse_quantity(const std::string& text, const std::string& dimension,
                      const std::string& field) {
  const auto& table = unit_table();
  const auto dim = table.find(dimension);
  if (dim == table.end()) throw std::logic_error("parse_quantity: unknown dimension " + dimension);
  const std::string s = trim(text);
  double v = 0.0;
  const char* begin = s.data();
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(begin, end, v);
  if (r.ec != std::errc() || s.empty()) {
    throw ConfigError(fmt::format("'{}' is not a number", text));
  }
  const std::string unit = trim(std::string(r.ptr, end));
  if (!std::isfinite(v)) throw ConfigError(fmt::format("'{}' is not finite", text));
  if (unit.empty()) return v;
  for (const Unit& u : dim->second) {
    if (unit == u.name) return v * u.factor;
  }
  std::vector<std::string> names;
  for (const Unit& u : dim->second) names.emplace_back(u.name);
  if (names.empty()) {
    throw ConfigError(fmt::format("'{}': a plain number is expected here, not a unit '{}'", text, unit));
  }
  (void)field;
  throw ConfigError(fmt::format("'{}': unit '{}' is not a {} unit (use {})", text, unit, dimension,
                                fmt::join(names, ", ")));
}

namespace {

bool is_ipv4(const std::string& a) {
  in_addr addr{};
  return inet_pton(AF_INET, a.c_str(), &addr) == 1;
}

// numerical: where the Target comes from (numsub, or an OpenFresco client).
void parse_numerical(Fields& top, TestDefinition& t) {
  Fields f = top.sub("numerical");
  auto& n = t.numerical;
  n.source = f.text("source", "numsub", {"numsub", "openfresco"});
  if (n.source == "numsub") {
    f.finish();
    return;
  }
  n.protocol = f.text("protocol", "simapp", {"simapp", "actor"});
  n.port = static_cast<int>(f.integer("port", 8090, 1, 65535));
  n.bind = f.text("bind", "127.0.0.1");
  if (!is_ipv4(n.bind)) f.fail(f.field("bind"), fmt::format("'{}' is not an IPv4 address", n.bind), f.raw("bind"));
  {
    const YAML::Node a = f.raw("allow");
    if (a) {
      if (!a.IsSequence()) f.fail(f.field("allow"), "must be a list of IPv4 addresses", a);
      for (std::size_t i = 0; i < a.size(); ++i) {
        const std::string v = a[i].IsScalar() ? a[i].as<std::string>() : std::string();
        if (!is_ipv4(v)) f.fail(fmt::format("{}[{}]", f.field("allow"), i), fmt::format("'{}' is not an IPv4 address", v), a[i]);
        n.allow.push_back(v);
      }
    }
  }
  {
    Fields u = f.sub("units");
    n.length_unit = u.text("length", "m", {"m", "mm", "cm", "in"});
    n.force_unit = u.text("force", "N", {"N", "kN", "kip"});
    n.length_factor = parse_quantity("1 " + n.length_unit, "length", u.field("length"));
    n.force_factor = parse_quantity("1 " + n.force_unit, "force", u.field("force"));
    u.finish();
  }
  n.timeout_s = f.number("timeout", 4.0, "time", 0.0, 86400.0, true);
  // The controller waits qos.step_timeout for the next Target: the site must
  // call its client lost first, or the Event would blame the site.
  if (n.timeout_s >= t.qos.step_timeout_s) {
    f.fail(f.field("timeout"), fmt::format("{:g} s must be shorter than qos.step_timeout ({:g} s), the controller's "
                                           "wait for the next Target",
                                           n.timeout_s, t.qos.step_timeout_s),
           f.raw("timeout"));
  }
  n.connect_timeout_s = f.number("connect_timeout", 300.0, "time", 0.0, 86400.0, true);
  n.max_steps = static_cast<std::uint64_t>(f.integer("max_steps", 10000000, 1, 100000000));
  // The client's DOFs: by name (each one Cartesian DOF) or a transformation.
  static const char* kDofNames[6] = {"x", "y", "z", "rx", "ry", "rz"};
  if (f.has("dofs") && f.has("transformation")) {
    f.fail(f.field("dofs"), "give dofs or transformation, not both", f.raw("dofs"));
  }
  if (f.has("transformation")) {
    const YAML::Node m = f.raw("transformation");
    const std::string fld = f.field("transformation");
    if (!m.IsSequence() || m.size() != 6) {
      f.fail(fld, "must be 6 rows (x y z rx ry rz), each a list of one entry per client DOF", m);
    }
    n.n_dofs = 0;
    for (std::size_t i = 0; i < 6; ++i) {
      if (!m[i].IsSequence() || m[i].size() < 1 || m[i].size() > 64) {
        f.fail(fmt::format("{}[{}]", fld, i), "must be a list of 1 to 64 numbers (one per client DOF)", m[i]);
      }
      if (i == 0) n.n_dofs = static_cast<int>(m[0].size());
      if (static_cast<int>(m[i].size()) != n.n_dofs) {
        f.fail(fmt::format("{}[{}]", fld, i), fmt::format("has {} entries, row 0 has {}", m[i].size(), n.n_dofs), m[i]);
      }
    }
    n.T.assign(static_cast<std::size_t>(6 * n.n_dofs), 0.0);
    for (std::size_t i = 0; i < 6; ++i) {
      for (std::size_t j = 0; j < static_cast<std::size_t>(n.n_dofs); ++j) {
        const std::string e = fmt::format("{}[{}][{}]", fld, i, j);
        const double v = f.quantity(m[i][j], "number", e);
        if (!std::isfinite(v) || std::abs(v) > 1e6) f.fail(e, fmt::format("{:g} is not a plausible factor", v), m[i][j]);
        n.T[i * static_cast<std::size_t>(n.n_dofs) + j] = v;
      }
    }
  } else {
    const YAML::Node d = f.raw("dofs");
    std::vector<std::string> names{"x"};
    if (d) {
      if (!d.IsSequence() || d.size() < 1 || d.size() > 6) f.fail(f.field("dofs"), "must be a list of 1 to 6 of x, y, z, rx, ry, rz", d);
      names.clear();
      for (std::size_t i = 0; i < d.size(); ++i) names.push_back(d[i].IsScalar() ? d[i].as<std::string>() : "");
    }
    n.n_dofs = static_cast<int>(names.size());
    n.T.assign(static_cast<std::size_t>(6 * n.n_dofs), 0.0);
    std::set<int> seen;
    for (std::size_t j = 0; j < names.size(); ++j) {
      int c = -1;
      for (int k = 0; k < 6; ++k)
        if (names[j] == kDofNames[k]) c = k;
      const std::string e = fmt::format("{}[{}]", f.field("dofs"), j);
      if (c < 0) f.fail(e, fmt::format("'{}' is not one of x, y, z, rx, ry, rz", names[j]), d ? d[j] : YAML::Node());
      if (!seen.insert(c).second) f.fail(e, fmt::format("'{}' is given twice", names[j]), d[j]);
      n.T[static_cast<std::size_t>(c) * names.size() + j] = 1.0;
    }
  }
  // The matrices the client may ask for, n x n in the client's units.
  const auto nd = static_cast<std::size_t>(n.n_dofs);
  auto matrix = [&](const std::string& key) {
    const YAML::Node m = f.raw(key);
    std::vector<double> out(nd * nd, 0.0);
    if (!m) return out;
    const std::string fld = f.field(key);
    if (nd == 1 && m.IsScalar()) {
      out[0] = f.quantity(m, "number", fld);
      if (!std::isfinite(out[0])) f.fail(fld, "is not finite", m);
      return out;
    }
    if (!m.IsSequence() || m.size() != nd) f.fail(fld, fmt::format("must be {} rows of {} numbers (client units)", nd, nd), m);
    for (std::size_t i = 0; i < nd; ++i) {
      if (!m[i].IsSequence() || m[i].size() != nd) f.fail(fmt::format("{}[{}]", fld, i), fmt::format("must be a list of {} numbers", nd), m[i]);
      for (std::size_t j = 0; j < nd; ++j) {
        const std::string e = fmt::format("{}[{}][{}]", fld, i, j);
        out[i * nd + j] = f.quantity(m[i][j], "number", e);
        if (!std::isfinite(out[i * nd + j])) f.fail(e, "is not finite", m[i][j]);
      }
    }
    return out;
  };
  n.initial_stiffness = matrix("initial_stiffness");
  n.tangent_stiffness = f.has("tangent_stiffness") ? matrix("tangent_stiffness") : n.initial_stiffness;
  n.damping = matrix("damping");
  n.mass = matrix("mass");
  f.finish();
}

}  // namespace

TestDefinition load_test(const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  const std::string fname = file.string();
  std::ifstream in(file);
  if (!in) throw ConfigError(fmt::format("{}: cannot open test definition", fname));
  YAML::Node root;
  try {
    root = YAML::Load(in);
  } catch (const YAML::Exception& e) {
    throw ConfigError(fmt::format("{}:{}: malformed YAML: {}", fname, e.mark.line + 1, e.msg));
  }
  if (!root || !root.IsMap()) throw ConfigError(fmt::format("{}: the test definition must be a YAML mapping", fname));
  override_keys().clear();
  for (const std::string& o : overrides) apply_override(root, o);

  TestDefinition t;
  t.file = std::filesystem::absolute(file);
  const std::filesystem::path base = t.file.parent_path();
  Fields top(root, "", fname);

  {
    Fields f = top.sub("test");
    t.name = f.text("name", "");
    if (t.name.empty() || t.name.size() > 31 ||
        t.name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_") !=
            std::string::npos) {
      f.fail(f.field("name"), fmt::format("'{}' must be 1-31 letters, digits, '-' or '_'", t.name));
    }
    t.domain_id = static_cast<int>(f.integer("domain_id", 0, 0, 230));
    t.site = static_cast<int>(f.integer("site", 0, 0, 1000000));
    t.duration_s = f.number("duration", 0.0, "time", 0.0, 1e6);
    f.finish();
  }
  {
    Fields f = top.sub("rates");
    t.sim_rate_hz = f.number("simulation", 1024.0, "frequency", 1.0, 100000.0);
    t.control_rate_hz = f.number("control", 4096.0, "frequency", 1.0, 100000.0);
    t.time_scale = f.number("time_scale", 1.0, "number", 1.0, 10000.0);
    const double ratio = t.control_rate_hz / t.sim_rate_hz;
    if (ratio < 1.0 || std::abs(ratio - std::round(ratio)) > 1e-9) {
      f.fail(f.field("control"), fmt::format("{:g} Hz must be an integer multiple of the simulation rate {:g} Hz",
                                             t.control_rate_hz, t.sim_rate_hz));
    }
    const double ticks = ratio * t.time_scale;
    if (std::abs(ticks - std::round(ticks)) > 1e-9) {
      f.fail(f.field("time_scale"), fmt::format("{:g} gives {:g} control ticks per simulation step; it must "
                                                "make a whole number", t.time_scale, ticks));
    }
    f.finish();
  }
  // structure, ground_motion: common/config_structure.cpp.
  config_detail::parse_ground_motion(top, t, base);
  config_detail::parse_structure(top, t, base);
  // The plant model decides what the six strokes are; read it first.
  const std::string model = [&] {
    const YAML::Node& r = root;
    const YAML::Node p = r["plant"];
    std::string m =
        (p && p.IsMap() && p["model"] && p["model"].IsScalar()) ? p["model"].as<std::string>() : std::string("lbcb");
    // A real-time target: its geometry is the box marths-rig emulates and
    // the controller commands.
    if (m == "udp") {
      const YAML::Node u = p["udp"];
      m = (u && u.IsMap() && u["kinematics"] && u["kinematics"].IsScalar()) ? u["kinematics"].as<std::string>()
                                                                              : std::string("lbcb");
      if (m != "axis") m = "lbcb";  // a wrong one is named where plant.udp is read

    }
    return m;
  }();
  const bool lbcb = model == "lbcb";
  bool reference_given = false;  // plant.reference.enabled written (else: on with a calibration pass)
  {
    Fields f = top.sub("controller");
    // none: x_cmd = x_target; feedforward: the inverse model of
    // controller.model (marths design's file, or marths sysid's model.json);
    // ff+fb: that feedforward plus the LQG feedback of marths design --weights;
    // extrapolation: the classical baseline, the target extrapolated over
    // the model's delay (services/controller/baseline_compensator.hpp).
    // benchmark_sample: the RTHS benchmark's sample controller (phase lead
    // and PI, services/controller/benchmark_sample.hpp); needs no model.
    t.controller.compensation =
        f.text("compensation", "none",
               {"none", "feedforward", "ff+fb", "ff+adaptive", "ff+fb+adaptive", "extrapolation", "benchmark_sample"});
    t.controller.derivative_lowpass_hz = f.number("derivative_lowpass", 0.0, "frequency", 0.0, 1e4);
    t.controller.feedforward = f.boolean("feedforward", true);
    t.controller.feedback_gain_scale = f.number("feedback_gain_scale", 1.0, "number", 0.0, 1.0);
    t.controller.feedback_authority = f.number("feedback_authority", 1.0, "number", 0.0, 1.0);
    t.controller.model = f.path("model", base, "", false);
    if (t.controller.compensation != "none" && t.controller.compensation != "benchmark_sample" &&
        t.controller.model.empty()) {
      f.fail(f.field("compensation"),
             fmt::format("'{}' needs controller.model (marths design's output or marths sysid's model.json)",
                         t.controller.compensation),
             f.raw("compensation"));
    }
    // ff+adaptive, ff+fb+adaptive: the feedforward (and the feedback) of
    // controller.model with, beneath it, each actuator's own correction
    // learned online (services/controller/adaptive_stroke.hpp).
    const bool adaptive = t.controller.compensation == "ff+adaptive" || t.controller.compensation == "ff+fb+adaptive";
    if (f.has("adaptive")) {
      Fields a = f.sub("adaptive");
      if (!adaptive) {
        a.fail(f.field("adaptive"), fmt::format("applies to controller.compensation ff+adaptive or ff+fb+adaptive, not '{}'",
                                                t.controller.compensation));
      }
      auto& ad = t.controller.adaptive;
      ad.forgetting_s = a.number("forgetting", ad.forgetting_s, "time", 0.0, 3600.0, true);
      ad.filter_hz = a.number("filter", ad.filter_hz, "frequency", 0.0, 1e4, true);
      ad.settle_s = a.number("settle", ad.settle_s, "time", 0.0, 60.0);
      ad.gain_limit = a.number("gain_limit", ad.gain_limit, "number", 0.0, 1.0);
      ad.lead_limit_s = a.number("lead_limit", ad.lead_limit_s, "time", 0.0, 0.2);
      ad.lead2_limit_s2 = a.number("lead2_limit", ad.lead2_limit_s2, "number", 0.0, 0.01);
      ad.gain_rate = a.number("gain_rate", ad.gain_rate, "number", 0.0, 100.0);
      ad.lead_rate = a.number("lead_rate", ad.lead_rate, "number", 0.0, 10.0);
      ad.lead2_rate = a.number("lead2_rate", ad.lead2_rate, "number", 0.0, 1.0);
      ad.min_excitation = a.number("min_excitation", ad.min_excitation, "length", 0.0, 1.0);
      ad.second_order = a.boolean("second_order", ad.second_order);
      if (ad.forgetting_s < 10.0 / t.control_rate_hz) {
        a.fail(a.field("forgetting"), fmt::format("{:g} s is shorter than 10 control ticks ({:g} s)", ad.forgetting_s,
                                                  10.0 / t.control_rate_hz), a.raw("forgetting"));
      }
      if (ad.filter_hz >= 0.45 * t.control_rate_hz) {
        a.fail(a.field("filter"), fmt::format("{:g} Hz must be below 0.45 of rates.control ({:g} Hz)", ad.filter_hz,
                                              0.45 * t.control_rate_hz), a.raw("filter"));
      }
      a.finish();
    }
    t.controller.calibration = f.path("calibration", base, "", false);
    // Paper 3.1: X actuators 101.6 mm (+-50.8), the others 50.8 mm (+-25.4).
    // With one actuator per DOF the "strokes" are the pose itself.
    t.controller.stroke_limit =
        lbcb ? f.array6("stroke_limit", {0.0508, 0.0508, 0.0254, 0.0254, 0.0254, 0.0254}, "length", 0.0, 10.0, true)
             : f.array6("stroke_limit", kTable1Pose, "pose", 0.0, 10.0, true);
    t.controller.pose_limit = f.array6("pose_limit", kTable1Pose, "pose", 0.0, 10.0, true);
    t.controller.velocity_limit = f.number("velocity_limit", 0.5, "velocity", 0.0, 10.0, true);
    t.controller.ramp_hold_s = f.number("ramp_hold", 0.25, "time", 0.0, 60.0);
    // Units: the strokes' (m, or rad for rotations with plant.model axis).
    t.controller.ramp_velocity = f.number("ramp_velocity", 0.005, "velocity", 0.0, 1.0, true);
    t.controller.ramp_acceleration = f.number("ramp_acceleration", 0.05, "acceleration", 0.0, 100.0, true);
    t.controller.target_late_hold_s = f.number("target_late_hold", 0.1, "time", 0.0, 3600.0, true);
    t.controller.slow_down = f.boolean("slow_down", true);
    t.controller.slow_down_at = f.number("slow_down_at", 1.0, "number", 0.0, 1.0, true);
    // By default the time of a rate change is tied to the step: a stop from
    // the nominal rate (0.917 of it, S-curve) then takes a quarter of the
    // interval's ticks, so a Target late by more than about 3/4 of its
    // interval slows the test, and one in time never does.
    t.controller.slow_down_time_s = f.has("slow_down_time")
                                        ? f.number("slow_down_time", 0.0, "time", 0.0, 10.0, true)
                                        : t.time_scale / t.sim_rate_hz / (2.0 * (1.0 / 1.5 + 0.25));
    f.finish();
  }
  {
    Fields f = top.sub("plant");
    const std::string written = f.text("model", "lbcb", {"lbcb", "axis", "udp"});
    if (written == "udp") {
      t.plant.backend = "udp";
      Fields u = f.sub("udp");
      t.plant.model = u.text("kinematics", "lbcb", {"lbcb", "axis"});
      t.plant.udp.target = u.text("target", "");
      if (t.plant.udp.target.empty()) u.fail(u.field("target"), "is required for plant.model udp (HOST:PORT of the real-time target)");
      try {
        (void)udp::parse_endpoint(t.plant.udp.target);
      } catch (const std::invalid_argument& e) {
        u.fail(u.field("target"), e.what(), u.raw("target"));
      }
      t.plant.udp.local_host = u.text("local_host", "0.0.0.0");
      try {
        if (t.plant.udp.local_host != "0.0.0.0") (void)udp::make_endpoint(t.plant.udp.local_host, 1);
      } catch (const std::invalid_argument& e) {
        u.fail(u.field("local_host"), e.what(), u.raw("local_host"));
      }
      t.plant.udp.local_port = static_cast<int>(u.integer("local_port", 0, 1, 65535));
      if (t.plant.udp.local_port == 0) u.fail(u.field("local_port"), "is required for plant.model udp (1..65535)");
      // A few control ticks: a lost target is noticed within them.
      t.plant.udp.timeout_s = u.number("timeout", 8.0 / t.control_rate_hz, "time", 0.0, 60.0, true);
      t.plant.udp.start_timeout_s = u.number("start_timeout", 0.0, "time", 0.0, 3600.0);
      t.plant.udp.start_rig = u.boolean("start_rig", false);
      t.plant.udp.rig_host = u.text("rig_host", "127.0.0.1");
      t.plant.udp.start_tolerance = u.number("start_tolerance", 1e-3, "length", 0.0, 1.0, true);
      {
        Fields l = u.sub("layout");
        auto names = [&](const std::string& key, std::vector<std::string> def) {
          const YAML::Node n = l.raw(key);
          if (!n) return def;
          if (!n.IsSequence()) l.fail(l.field(key), "must be a list of field names", n);
          std::vector<std::string> v;
          for (std::size_t i = 0; i < n.size(); ++i) {
            if (!n[i].IsScalar()) l.fail(fmt::format("{}[{}]", l.field(key), i), "must be a field name", n[i]);
            v.push_back(n[i].as<std::string>());
          }
          return v;
        };
        t.plant.udp.command_fields = names("command", udp::default_command_fields());
        t.plant.udp.scan_fields = names("scan", udp::default_scan_fields());
        t.plant.udp.value_type = l.text("type", "float64", {"float64", "float32"});
        t.plant.udp.byte_order = l.text("byte_order", "little", {"little", "big"});
        try {
          (void)udp::make_layout(t.plant.udp.command_fields, t.plant.udp.scan_fields, t.plant.udp.value_type,
                                 t.plant.udp.byte_order);
        } catch (const std::invalid_argument& e) {
          l.fail(l.field(std::string(e.what()).rfind("scan", 0) == 0 ? "scan" : "command"), e.what());
        }
        l.finish();
      }
      u.finish();
    } else {
      t.plant.model = written;
      if (f.has("udp")) f.fail(f.field("udp"), "applies to plant.model udp");
    }
    {
      Fields a = f.sub("actuator");
      ActuatorConfig d;
      const Array6 a1b0 = a.array6("a1b0", Array6{d.a1b0, d.a1b0, d.a1b0, d.a1b0, d.a1b0, d.a1b0}, "number", 0.0, 1e20, true);
      const Array6 a2 = a.array6("a2", Array6{d.a2, d.a2, d.a2, d.a2, d.a2, d.a2}, "number", 0.0, 1e15);
      const Array6 a3 = a.array6("a3", Array6{d.a3, d.a3, d.a3, d.a3, d.a3, d.a3}, "number", 0.0, 1e6);
      const Array6 b1 = a.array6("beta1", Array6{d.beta1, d.beta1, d.beta1, d.beta1, d.beta1, d.beta1}, "number", 0.0, 1e9);
      const Array6 b2 = a.array6("beta2", Array6{d.beta2, d.beta2, d.beta2, d.beta2, d.beta2, d.beta2}, "number", 0.0, 1e12, true);
      const Array6 kp = a.array6("kp", Array6{d.kp, d.kp, d.kp, d.kp, d.kp, d.kp}, "number", 0.0, 1000.0, true);
      // gain: x = gain T(s) x_cmd, the RTHS benchmark's transfer-system gain
      // (the closed loop's static gain is gain, not one); axis model only.
      const Array6 gain = a.array6("gain", Array6{1, 1, 1, 1, 1, 1}, "number", 0.0, 100.0, true);
      if (lbcb && a.has("gain")) a.fail(a.field("gain"), "applies to plant.model axis", a.raw("gain"));
      for (int i = 0; i < 6; ++i) t.plant.actuator[i] = {a1b0[i], a2[i], a3[i], b1[i], b2[i], kp[i], gain[i]};
      a.finish();
    }
    if (lbcb) {
      if (f.has("specimen")) f.fail(f.field("specimen"), "applies to plant.model axis; the lbcb model has plant.column");
      Fields g = f.sub("lbcb");
      t.plant.lbcb.pins = g.path("pins", base, "for plant.model lbcb: an LBCB pin file, inches", true);
      t.plant.lbcb.pin_error = g.number("pin_error", 0.003, "length", 0.0, 0.05);
      t.plant.lbcb.pin_seed = static_cast<std::uint64_t>(g.integer("pin_seed", 1, 0, (1LL << 62)));
      t.plant.lbcb.string_pot_offset = g.number("string_pot_offset", 0.5, "length", 0.0, 10.0, true);
      t.plant.lbcb.frame_stiffness = g.array6("frame_stiffness", {5e7, 5e7, 5e7, 5e7, 5e7, 5e7}, "stiffness", 0.0, 1e13, true);
      t.plant.lbcb.platform_mass = g.number("platform_mass", 15.0, "mass", 0.0, 1e5, true);
      g.finish();
      Fields c = f.sub("column");
      t.plant.column.lateral_stiffness = c.number("lateral_stiffness", 19902.6, "stiffness", 0.0, 1e12, true);
      t.plant.column.length = c.number("length", 0.3, "length", 0.0, 100.0, true);
      t.plant.column.diameter = c.number("diameter", 0.1, "length", 0.0, 100.0, true);
      t.plant.column.poisson = c.number("poisson", 0.49, "number", 0.0, 0.5);
      t.plant.column.lateral_damping = c.number("lateral_damping", 50.0, "damping", 0.0, 1e9);
      c.finish();
    } else {
      if (f.has("lbcb") || f.has("column")) f.fail(f.field("lbcb"), "plant.lbcb and plant.column apply to plant.model lbcb");
      Fields s = f.sub("specimen");
      t.plant.mass = s.array6("mass", Array6{29.13, 29.13, 29.13, 29.13, 29.13, 29.13}, "mass6", 0.0, 1e7, true);
      t.plant.damping = s.array6("damping", Array6{50, 50, 50, 50, 50, 50}, "damping6", 0.0, 1e9);
      // The rubber column: lateral 19.9026 N/mm; axial and rotational
      // entries are stiff enough that those DOFs stay near zero.
      t.plant.stiffness = s.array6("stiffness", Array6{19902.6, 19902.6, 2e5, 2e5, 2e5, 2e5}, "stiffness6", 0.0, 1e12);
      s.finish();
    }
    // A channel's noise is its std (noise_std) or its converter's
    // signal-to-noise ratio (snr): the rms of a full-scale sine over the rms
    // noise, as A/D data sheets give it. Without either, the LBCB's channels
    // take the paper rig's converter (its DS1103 board: 16 bit, SNR > 80 dB,
    // the lower of dSPACE's two figures for that board's revisions, i.e. at
    // most 3.6 um rms on a +-50.8 mm channel) and the axis model its own
    // defaults.
    auto sensor = [&](const std::string& key, const Array6& range, const Array6* noise) {
      Fields s = f.sub(key);
      SensorConfig c;
      // Per actuator with the LBCB, per Cartesian DOF with one actuator each.
      const std::string dim = key == "force" ? (lbcb ? "force" : "wrench") : (lbcb ? "length" : "pose");
      c.range = s.array6("range", range, dim, 0.0, 1e9, true);
      // One or the other (a --set of one drops the other: apply_override).
      if (s.has("snr") && s.has("noise_std")) {
        s.fail(s.field("snr"), "give noise_std or snr, not both", s.raw("snr"));
      }
      const bool by_snr = s.has("snr") || (noise == nullptr && !s.has("noise_std"));
      if (by_snr) {
        const Array6 snr = s.array6("snr", Array6{80, 80, 80, 80, 80, 80}, "level", 20.0, 200.0);
        for (std::size_t i = 0; i < 6; ++i) c.noise_std[i] = noise_std_from_snr(c.range[i], snr[i]);
      } else {
        // Here noise_std is given, or noise is: the LBCB's channels have no
        // default of their own (noise == nullptr), and their given value needs none.
        c.noise_std = s.array6("noise_std", noise ? *noise : Array6{}, dim, 0.0, 1e9);
      }
      c.bits = static_cast<int>(s.integer("bits", 16, 2, 24));
      s.finish();
      return c;
    };
    if (lbcb) {
      t.plant.stroke = sensor("stroke", {0.0508, 0.0508, 0.0254, 0.0254, 0.0254, 0.0254}, nullptr);
      t.plant.force = sensor("force", {8900, 8900, 8900, 8900, 8900, 8900}, nullptr);
      t.plant.ext = sensor("ext", {0.0508, 0.0508, 0.0508, 0.0508, 0.0508, 0.0508}, nullptr);
    } else {
      const Array6 pose_noise{5e-6, 5e-6, 5e-6, 1e-4, 1e-4, 1e-4};
      const Array6 wrench_noise{2.0, 2.0, 2.0, 0.5, 0.5, 0.5};
      t.plant.stroke = sensor("stroke", kTable1Pose, &pose_noise);
      t.plant.force = sensor("force", {8900, 4500, 12300, 1130, 2030, 1130}, &wrench_noise);
      t.plant.ext = sensor("ext", kTable1Pose, &pose_noise);
    }
    t.plant.seed = static_cast<std::uint64_t>(f.integer("seed", 1, 0, (1LL << 62)));
    {
      Fields u = f.sub("uncertainty");
      if (u.has("seed")) {
        t.plant.uncertainty = true;
        t.plant.uncertainty_seed = static_cast<std::uint64_t>(u.integer("seed", 0, 0, (1LL << 62)));
      }
      // The specimen stiffness's std in N/m (the benchmark's 50e3 N/m on its
      // k_e); absent: 20 % of the nominal (services/plant/uncertainty.hpp).
      t.plant.uncertainty_stiffness_std = u.number("stiffness_std", 0.0, "stiffness", 0.0, 1e12);
      u.finish();
    }
    if (f.has("reference") && (t.plant.backend != "emulator" || !lbcb)) {
      f.fail(f.field("reference"),
             t.plant.backend != "emulator"
                 ? "applies to the emulator: a real-time target has no true pose to publish (a rig's instrument log "
                   "is published by marths-instrument)"
                 : "applies to plant.model lbcb (the emulated box's platform pose)",
             f.raw("reference"));
    }
    {
      Fields r = f.sub("reference");
      reference_given = r.has("enabled");
      t.plant.reference.enabled = r.boolean("enabled", false);
      t.plant.reference.instrument = r.text("instrument", "k600-emulated");
      if (t.plant.reference.instrument.empty() || t.plant.reference.instrument.size() > 31) {
        r.fail(r.field("instrument"), "must be 1 to 31 characters", r.raw("instrument"));
      }
      t.plant.reference.rate_hz = r.number("rate", 100.0, "frequency", 0.0, t.control_rate_hz);
      if (!(t.plant.reference.rate_hz > 0.0)) r.fail(r.field("rate"), "must be > 0", r.raw("rate"));
      t.plant.reference.translation_accuracy =
          r.number("translation_accuracy", 0.02e-3, "length", 0.0, 0.01);
      t.plant.reference.rotation_accuracy = r.number("rotation_accuracy", 0.02e-3 / 0.15, "angle", 0.0, 0.1);
      t.plant.reference.seed = static_cast<std::uint64_t>(r.integer("seed", 7, 0, (1LL << 62)));
      r.finish();
    }
    f.finish();
  }
  {
    Fields f = top.sub("qos");
    t.qos.deadline_factor = f.number("deadline_factor", 4.0, "number", 0.0, 1e6);
    t.qos.lease_s = f.number("lease", 1.0, "time", 0.0, 3600.0, true);
    t.qos.start_timeout_s = f.number("start_timeout", 20.0, "time", 0.0, 3600.0, true);
    t.qos.step_timeout_s = f.number("step_timeout", 5.0, "time", 0.0, 3600.0, true);
    t.qos.flush_timeout_s = f.number("flush_timeout", 30.0, "time", 0.0, 3600.0, true);
    t.qos.link_latency_s = f.number("link_latency", 0.0, "time", 0.0, 10.0);
    f.finish();
  }
  {
    Fields f = top.sub("realtime");
    t.realtime.priority = static_cast<int>(f.integer("priority", 80, 0, 99));
    t.realtime.controller_cpu = static_cast<int>(f.integer("controller_cpu", 1, -1, 1023));
    t.realtime.plant_cpu = static_cast<int>(f.integer("plant_cpu", 1, -1, 1023));
    t.realtime.numsub_cpu = static_cast<int>(f.integer("numsub_cpu", -1, -1, 1023));
    t.realtime.lock_memory = f.boolean("lock_memory", true);
    t.realtime.keep_off_loop_cpus = f.boolean("keep_off_loop_cpus", true);
    f.finish();
  }
  {
    // marths sysid (services/marths/sysid): excitation and estimate.
    Fields f = top.sub("sysid");
    t.sysid.duration_s = f.number("duration", 60.0, "time", 0.0, 1e5, true);
    t.sysid.band_low_hz = f.number("band_low", 0.1, "frequency", 0.0, 1e5);
    t.sysid.band_high_hz = f.number("band_high", 25.0, "frequency", 0.0, 1e5, true);
    t.sysid.rms = f.array6("rms", t.sysid.rms, "pose", 0.0, 1.0);
    t.sysid.fade_s = f.number("fade", 1.0, "time", 0.0, 1e4);
    t.sysid.seed = static_cast<std::uint64_t>(f.integer("seed", 1, 0, (1LL << 62)));
    t.sysid.segment_s = f.number("segment", 2.0, "time", 0.0, 1e4, true);
    t.sysid.order = static_cast<int>(f.integer("order", 4, 1, 20));
    f.finish();
  }
  {
    // marths calibrate (services/marths/calibrate_cmd.cpp): the pattern marths-excite publishes.
    Fields f = top.sub("calibration");
    t.calibration.pass = f.text("pass", "none", {"none", "fit", "validation"});
    t.calibration.fit_poses = static_cast<int>(f.integer("fit_poses", 60, 1, 100000));
    t.calibration.validation_poses = static_cast<int>(f.integer("validation_poses", 30, 1, 100000));
    t.calibration.seed = static_cast<std::uint64_t>(f.integer("seed", 11, 0, (1LL << 62)));
    t.calibration.ramp_s = f.number("ramp", 0.5, "time", 0.0, 3600.0, true);
    t.calibration.settle_s = f.number("settle", 1.5, "time", 0.0, 3600.0);
    t.calibration.scans = static_cast<int>(f.integer("scans", 8, 1, 100000));
    if (t.calibration.settle_s * t.control_rate_hz < t.calibration.scans + 2) {
      f.fail(f.field("settle"),
             fmt::format("{:g} s holds {:.0f} control ticks: too short for calibration.scans {} (and a margin of 2)",
                         t.calibration.settle_s, t.calibration.settle_s * t.control_rate_hz, t.calibration.scans));
    }
    if (t.calibration.pass != "none" && t.plant.model != "lbcb") {
      f.fail(f.field("pass"), fmt::format("calibration is for the lbcb geometry; plant.model is {}", t.plant.model));
    }
    f.finish();
    // The emulated instrument is on for a calibration pass unless switched off.
    if (t.calibration.pass != "none" && t.plant.backend == "emulator" && !reference_given) t.plant.reference.enabled = true;
  }
  {
    Fields f = top.sub("instrument");
    t.instrument.log = f.path("log", base, "an instrument's log, csv: time, x, y, z, rx, ry, rz", false);
    t.instrument.id = f.text("id", "instrument");
    if (t.instrument.id.empty() || t.instrument.id.size() > 31) {
      f.fail(f.field("id"), "must be 1 to 31 characters", f.raw("id"));
    }
    // `auto`: estimated offline from a pass's record (NaN until then).
    if (const YAML::Node o = f.raw("time_offset"); o && o.IsScalar() && o.Scalar() == "auto") {
      t.instrument.time_offset_s = std::nan("");
    } else {
      t.instrument.time_offset_s = f.number("time_offset", 0.0, "time", -1e9, 1e9);
    }
    t.instrument.translation_accuracy = f.number("translation_accuracy", 0.02e-3, "length", 0.0, 0.01, true);
    t.instrument.rotation_accuracy = f.number("rotation_accuracy", 0.02e-3 / 0.15, "angle", 0.0, 0.1, true);
    f.finish();
  }
  parse_numerical(top, t);
  {
    Fields f = top.sub("evaluation");
    t.evaluation.benchmark_j = f.boolean("benchmark_j", false);
    f.finish();
  }
  top.finish();

  // File paths are stored absolute so that the canonical form, and with it
  // the hash, does not depend on the working directory.
  config_detail::store_resolved_paths(root, t);
  if (lbcb) root["plant"]["lbcb"]["pins"] = t.plant.lbcb.pins.string();
  if (!t.controller.calibration.empty()) root["controller"]["calibration"] = t.controller.calibration.string();
  if (!t.controller.model.empty()) root["controller"]["model"] = t.controller.model.string();
  YAML::Emitter out;
  out << root;
  t.canonical_yaml = out.c_str();
  t.hash = content_hash(root, t);
  return t;
}

}  // namespace marths
