// The emulated LBCB's parameters from a test definition: shared by the
// plant service and the offline calibration.
#pragma once

#include "common/config.hpp"
#include "services/plant/lbcb_plant.hpp"

namespace marths::plant {

// The as-built box: the nominal pin file perturbed by plant.lbcb.pin_error
// (seed pin_seed for the actuators, pin_seed + 1 for the string pots).
LbcbPlantParams lbcb_params_from(const TestDefinition& t);

}  // namespace marths::plant
