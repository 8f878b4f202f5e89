#include "common/formats/calibration.hpp"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include <yaml-cpp/yaml.h>

namespace marths::formats {
namespace {

using V3 = Eigen::Vector3d;

void write_geometry(std::ostream& os, const char* name, const lbcb::Geometry& g) {
  os << name << ":\n";
  for (int i = 0; i < lbcb::kLegs; ++i) {
    os << "  " << lbcb::kLegNames[i] << ":\n";
    os << "    fixed: [" << g.fixed[i].x() << ", " << g.fixed[i].y() << ", " << g.fixed[i].z()
       << "]\n";
    os << "    platform: [" << g.platform[i].x() << ", " << g.platform[i].y() << ", "
       << g.platform[i].z() << "]\n";
  }
}

[[noreturn]] void fail(const std::string& path, const YAML::Node& node, const std::string& what) {
  std::ostringstream os;
  os << path;
  const YAML::Mark m = node.Mark();
  if (m.line >= 0) os << ":" << (m.line + 1);
  os << ": " << what;
  throw std::runtime_error(os.str());
}

V3 read_vec3(const std::string& path, const YAML::Node& parent, const YAML::Node& node,
             const std::string& what) {
  if (!node) fail(path, parent, "missing '" + what + "'");
  if (!node.IsSequence() || node.size() != 3) {
    fail(path, node, "'" + what + "' must be a list of three numbers");
  }
  V3 v;
  for (int k = 0; k < 3; ++k) {
    const YAML::Node e = node[static_cast<std::size_t>(k)];
    double x = 0.0;
    if (!e.IsScalar() || !YAML::convert<double>::decode(e, x)) {
      fail(path, e, "'" + what + "'[" + std::to_string(k) + "] is not a number: '" +
                        (e.IsScalar() ? e.Scalar() : std::string("<non-scalar>")) + "'");
    }
    if (!std::isfinite(x)) {
      fail(path, e, "'" + what + "'[" + std::to_string(k) + "] is not finite");
    }
    v[k] = x;
  }
  return v;
}

lbcb::Geometry read_geometry(const std::string& path, const YAML::Node& root, const char* name) {
  const YAML::Node g = root[name];
  if (!g) fail(path, root, std::string("missing '") + name + "'");
  if (!g.IsMap()) fail(path, g, std::string("'") + name + "' must be a map of legs");
  if (g.size() != static_cast<std::size_t>(lbcb::kLegs)) {
    fail(path, g, std::string("'") + name + "' must have the six legs X1 X2 Y1 Z1 Z2 Z3, has " +
                      std::to_string(g.size()) + " entries");
  }
  lbcb::Geometry out;
  for (int i = 0; i < lbcb::kLegs; ++i) {
    const std::string leg(lbcb::kLegNames[i]);
    const YAML::Node l = g[leg];
    if (!l) fail(path, g, std::string("'") + name + "' has no leg " + leg);
    if (!l.IsMap()) fail(path, l, std::string(name) + "." + leg + " must be a map");
    const std::string base = std::string(name) + "." + leg;
    out.fixed[i] = read_vec3(path, l, l["fixed"], base + ".fixed");
    out.platform[i] = read_vec3(path, l, l["platform"], base + ".platform");
    const double d = (out.platform[i] - out.fixed[i]).norm();
    if (d < 1e-3) {
      fail(path, l, base + ": pins coincide (pin-to-pin distance " + std::to_string(d) +
                        " m, must be >= 0.001 m)");
    }
  }
  try {
    out.validate(name);
  } catch (const std::invalid_argument& e) {
    fail(path, g, e.what());
  }
  return out;
}

}  // namespace

void save_calibration(const std::string& path, const Calibration& cal) {
  std::ofstream os(path);
  if (!os) throw std::runtime_error(path + ": cannot open for writing");
  os.precision(17);
  os << "# marths LBCB calibration (fitted pin geometry), SI units (m)\n";
  os << "format: marths-lbcb-calibration\n";
  os << "version: 1\n";
  write_geometry(os, "actuators", cal.actuators);
  write_geometry(os, "string_pots", cal.string_pots);
  os.flush();
  if (!os) throw std::runtime_error(path + ": write failed");
}

Calibration load_calibration(const std::string& path) {
  {
    std::ifstream probe(path);
    if (!probe) throw std::runtime_error(path + ": cannot open calibration file");
  }
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    std::ostringstream os;
    os << path;
    if (e.mark.line >= 0) os << ":" << (e.mark.line + 1);
    os << ": invalid YAML: " << e.msg;
    throw std::runtime_error(os.str());
  }
  if (!root.IsMap()) fail(path, root, "top level must be a map");
  const YAML::Node fmt = root["format"];
  if (!fmt || !fmt.IsScalar() || fmt.Scalar() != "marths-lbcb-calibration") {
    fail(path, fmt ? fmt : root, "'format' must be 'marths-lbcb-calibration'");
  }
  const YAML::Node ver = root["version"];
  if (!ver || !ver.IsScalar() || ver.Scalar() != "1") {
    fail(path, ver ? ver : root, "unsupported or missing 'version' (expected 1)");
  }
  Calibration cal;
  cal.actuators = read_geometry(path, root, "actuators");
  cal.string_pots = read_geometry(path, root, "string_pots");
  return cal;
}

}  // namespace marths::formats
