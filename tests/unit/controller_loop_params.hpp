// The loop parameters the controller-block tests share: 4096 Hz control,
// 1024 Hz simulation, a small box's limits and a short ramp to rest.
#pragma once

#include <cstdint>

#include <gtest/gtest.h>

#include "services/controller/controller_loop.hpp"

namespace marths::controller::test_fixtures {

inline LoopParams small_box_loop_params(std::uint64_t test_hash, bool lockstep) {
  LoopParams p;
  p.ticks_per_step = 4;
  p.control_rate_hz = 4096.0;
  p.sim_rate_hz = 1024.0;
  p.test_hash = test_hash;
  p.pose_limit = {0.1, 0.1, 0.1, 0.2, 0.2, 0.2};
  p.stroke_limit = {0.1, 0.1, 0.1, 0.2, 0.2, 0.2};
  p.velocity_limit = 0.5;
  p.ramp_hold_s = 0.01;
  p.ramp_velocity = 0.005;
  p.ramp_acceleration = 0.05;
  p.max_held_ticks = 410;
  p.lockstep = lockstep;
  return p;
}

// Peers ready, start, the first Target committed, the loop begun: where
// every loop test's first tick starts.
inline void start_loop(ControllerLoop& loop, const TargetSample& first) {
  ASSERT_TRUE(loop.apply(Input::peers_ready).accepted);
  ASSERT_TRUE(loop.apply(Input::start).accepted);
  ASSERT_EQ(loop.offer_target(first), Accept::ok);
  loop.commit_targets();
  loop.begin();
}

}  // namespace marths::controller::test_fixtures
