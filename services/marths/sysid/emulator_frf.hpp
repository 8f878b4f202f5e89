// The loop's frequency response as the emulator's own equations give it:
// the linearisation at rest of the LBCB plant (LbcbPlant::linearize), its
// RK4 discretisation at the control rate exactly as the plant steps, the
// controller's linear interpolation between simulation steps, and the
// controller's kinematics Jacobians at rest (inverse kinematics for the
// commands, forward kinematics of the string pots for the measurement).
// Independent of any recorded data: the reference of the identified H.
//
// Timing (lockstep, controller_node.cpp): x_meas(k) is the DAQ scan after
// the command of tick kN, and the commands of the interval from step k to
// k + 1 are c(kN + j) = x_k + (j/N)(x_{k+1} − x_k), j = 1..N, each held
// over one control period. With Φ, Γ the plant's map over one period,
//   X(z) = (z I − Φ^N)⁻¹ Σ_j Φ^(N−j) Γ (1 + (j/N)(z − 1)),   z = e^{jωT},
//   H(z) = Jfk · Jsp_true · [I 0] · X(z) · Jik,
// T the simulation step. Noise and quantisation are left out (zero mean).
#pragma once

#include <vector>

#include <Eigen/Dense>

#include "common/config.hpp"

namespace marths::sysid {

// Throws ConfigError when plant.model is not lbcb (the axis emulator has no
// linearisation here).
std::vector<Eigen::MatrixXcd> emulator_frf(const TestDefinition& t, const std::vector<double>& f_hz);

// The same equations per control tick, for the loop that closes at the
// control rate (the ff+fb feedback): x(i+1) = phi x(i) + gamma c(i), with
// c(i) the Cartesian command of tick i (through the controller's inverse
// kinematics Jacobian at rest), and y(i) = c x(i) the x_meas the controller
// reads at tick i (the scan after the command of tick i - 1). The state is
// balanced (the servo gain beside unit entries). Throws as emulator_frf.
struct EmulatorTickModel {
  double dt = 0;  // control period, s
  Eigen::MatrixXd phi, gamma, c;
};
EmulatorTickModel emulator_tick_model(const TestDefinition& t);

}  // namespace marths::sysid
