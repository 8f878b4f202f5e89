// Six values of the box: a Cartesian pose or force (x, y, z, rx, ry, rz;
// m, rad, N, N m) or one value per actuator. One type for every service.
#pragma once

#include <array>

namespace marths {

using Vec6 = std::array<double, 6>;

}  // namespace marths
