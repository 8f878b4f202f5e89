// The controller's blocks from a test definition: the kinematics, the
// compensation and the tick's chain (ControllerLoop), as the controller node
// builds them and as `marths simulate` does for a run in one process. Also
// the interlock's message, so that both say a trip the same way.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "common/config.hpp"
#include "common/kinematics.hpp"
#include "common/mode.hpp"
#include "services/controller/controller_loop.hpp"

namespace marths::controller {

// plant.model axis: one actuator per DOF; else the LBCB's calibrated
// geometry (controller.calibration) or its nominal one (plant.lbcb.pins).
std::unique_ptr<kinematics::Kinematics> make_kinematics(const TestDefinition& t);

// The +adaptive modes' actuator-space layer (adaptive_stroke.hpp), from
// controller.adaptive; inactive for the other modes.
AdaptiveStroke make_adaptive(const TestDefinition& t);

// The loop's blocks. Throws ConfigError naming the file and the offending
// values.
ControllerLoop make_loop(const TestDefinition& t, Mode mode);

// The interlock's message for a halt on a limit (pose, stroke, non-finite
// command, velocity): the reason, the offending value and its limit. None
// for every other stop.
std::optional<std::string> interlock_reason(const TestDefinition& t, Stop why, const HaltSnapshot& h);

}  // namespace marths::controller
