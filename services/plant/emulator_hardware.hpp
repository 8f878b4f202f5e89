// The emulator behind the hardware interface: the six-actuator LBCB
// (lbcb_plant.hpp) or the one-actuator-per-DOF box (plant_model.hpp), built
// from a test definition, stepped once per write and measured once per read,
// exactly as the plant node drove them before the interface existed. The
// LBCB's own interlock is the component's fault: it ramps to rest by itself
// and is measured meanwhile. marths-rig runs the same component behind UDP.
#pragma once

#include <array>
#include <memory>

#include "common/config.hpp"
#include "services/plant/hardware_interface.hpp"
#include "services/plant/plant_model.hpp"
#include "services/plant/uncertainty.hpp"

namespace marths::plant {

// The uncertainty's sigmas of a definition: plant.uncertainty.stiffness_std
// (N/m, the RTHS benchmark's) relative to the specimen's nominal stiffness
// (the x DOF's on the axis model, the column's on the LBCB).
UncertaintySigma uncertainty_sigma_of(const TestDefinition& t);

// The actuators of plant.actuator before any uncertainty is drawn: what
// draw_uncertainty perturbs.
std::array<ActuatorParams, 6> nominal_actuators(const TestDefinition& t);

// The axis box's parameters from a test definition (with the drawn
// uncertainty, as lbcb_params_from does for the LBCB).
PlantParams axis_params_from(const TestDefinition& t);

// plant.model lbcb or axis (the geometry; the backend is not looked at).
// Throws std::invalid_argument on bad parameters (the models' checks).
std::unique_ptr<HardwareInterface> make_emulator(const TestDefinition& t);

}  // namespace marths::plant
