#include "services/marths/kinematics_cmd.hpp"

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include <fmt/format.h>

#include "common/formats/json.hpp"
#include "common/lbcb_geometry.hpp"
#include "common/lbcb_kinematics.hpp"

namespace marths::launcher {
namespace {

std::string default_pins() {
  // Beside the binary when installed, else the source tree's copy.
  const auto here = std::filesystem::read_symlink("/proc/self/exe").parent_path();
  for (const auto& p : {here / "../share/marths/lbcb/small_lbcb_pin_positions_in.txt",
                        std::filesystem::path(MARTHS_DATA_DIR) / "lbcb/small_lbcb_pin_positions_in.txt"}) {
    if (std::filesystem::exists(p)) return p.lexically_normal().string();
  }
  throw std::runtime_error("no LBCB pin file found; give one with --pins");
}

std::string list(const std::array<double, 6>& v) {
  return fmt::format("{:.9g}, {:.9g}, {:.9g}, {:.9g}, {:.9g}, {:.9g}", v[0], v[1], v[2], v[3], v[4], v[5]);
}

}  // namespace

int kinematics(const KinematicsOptions& o) {
  const std::string pins = o.pins.empty() ? default_pins() : o.pins;
  const lbcb::Geometry g = lbcb::load_pin_file(pins);
  const lbcb::Geometry pots = lbcb::string_pots_along_axes(g, o.string_pot_offset);
  const lbcb::LbcbKinematics kin(g, pots);
  static const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};
  if (o.direction == "ik") {
    lbcb::Vec6 strokes{}, readings{};
    kin.inverse(o.values, strokes);
    kin.sensor_inverse(o.values, readings);
    if (o.json) {
      const formats::Json j = {{"pins", pins},
                               {"pose", formats::array6(o.values)},
                               {"strokes", formats::array6(strokes)},
                               {"string_pots", formats::array6(readings)}};
      fmt::print("{}\n", j.dump());
    } else {
      fmt::print("pose (m, rad): {}\n", list(o.values));
      for (int i = 0; i < 6; ++i) {
        fmt::print("  {}  stroke {:+.6f} m   string pot {:+.6f} m\n", lbcb::kLegNames[i], strokes[i], readings[i]);
      }
    }
    return 0;
  }
  lbcb::Vec6 pose{};
  const bool ok = o.sensors == "string-pots" ? kin.forward(o.values, pose) : kin.forward_actuators(o.values, pose);
  if (!ok) {
    fmt::print(stderr, "marths kinematics fk: no pose found for {} [{}] m (not converged or outside the workspace)\n",
               o.sensors, list(o.values));
    return 1;
  }
  lbcb::Vec6 check{};
  if (o.sensors == "string-pots") kin.sensor_inverse(pose, check);
  else kin.inverse(pose, check);
  double residual = 0.0;
  for (int i = 0; i < 6; ++i) residual = std::max(residual, std::abs(check[i] - o.values[i]));
  if (o.json) {
    // Doubles as nlohmann writes them: the shortest form that reads back exactly.
    const formats::Json j = {{"pins", pins},
                             {"sensors", o.sensors},
                             {"readings", formats::array6(o.values)},
                             {"pose", formats::array6(pose)},
                             {"residual_m", formats::number(residual)}};
    fmt::print("{}\n", j.dump());
  } else {
    fmt::print("{} (m): {}\n", o.sensors, list(o.values));
    for (int i = 0; i < 6; ++i) fmt::print("  {:<2} {:+.9f} {}\n", kDof[i], pose[i], i < 3 ? "m" : "rad");
    fmt::print("  residual {:.3g} m\n", residual);
  }
  return 0;
}

}  // namespace marths::launcher
