#pragma once

#include <array>
#include <string>

namespace marths::launcher {

struct KinematicsOptions {
  std::string direction;           // ik | fk
  std::array<double, 6> values{};  // pose (m, rad) for ik; six readings (m) for fk
  std::string pins;                // pin file; empty: the small LBCB
  std::string sensors = "actuators";  // fk from: actuators | string-pots
  double string_pot_offset = 0.5;
  bool json = false;
};

// `marths kinematics ik|fk`: the LBCB transforms for an operator checking a
// set-up. Returns the exit code (1 when fk does not converge).
int kinematics(const KinematicsOptions& o);

}  // namespace marths::launcher
