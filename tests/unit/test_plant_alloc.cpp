// The plant's RT path allocates nothing: step() and measure() of the axis
// plant and of the emulated LBCB (RK4 substeps, sensor noise, quantisation,
// an interlock trip and its ramp), after a warm-up. The C heap is interposed
// (malloc, calloc, realloc, the memalign family), which operator new and
// Eigen go through too. Counted on this thread, inside the measured window.
#include "services/plant/lbcb_plant.hpp"
#include "services/plant/plant_model.hpp"

#include <gtest/gtest.h>

#include "tests/unit/alloc_counter.hpp"

#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <string>

// Counts every heap allocation of the thread while t_counting is set
// (tests/unit/alloc_counter.cpp replaces malloc and its kin).
using marths_test::t_allocations;
using marths_test::t_counting;

namespace marths::plant {
namespace {

constexpr double kDt = 1.0 / 4096.0;

template <class Plant>
long allocations_in_steps(Plant& plant, double amplitude, int ticks) {
  DaqReading r;
  Vec6 cmd{};
  const auto one = [&](int k) {
    const double s = amplitude * std::sin(2.0 * std::numbers::pi * 2.0 * k * kDt);
    cmd = {s, 0.5 * s, 0.2 * s, 0.1 * s, -0.1 * s, 0.3 * s};
    plant.step(cmd);
    plant.measure(r);
  };
  for (int k = 0; k < 200; ++k) one(k);
  t_allocations = 0;
  t_counting = true;
  for (int k = 200; k < 200 + ticks; ++k) one(k);
  t_counting = false;
  return t_allocations;
}

TEST(PlantAlloc, TheCountSeesAnAllocation) {
  t_allocations = 0;
  t_counting = true;
  std::array<double, 64>* volatile p = new std::array<double, 64>();  // volatile: not elided
  t_counting = false;
  delete p;
  EXPECT_GE(t_allocations, 1);
}

TEST(PlantAlloc, AxisPlantStepAndMeasureAllocateNothing) {
  PlantParams p;
  for (auto& s : p.stroke) s.noise_std = 1e-6;
  for (auto& s : p.force) s.noise_std = 0.5;
  for (auto& s : p.ext) s.noise_std = 1e-6;
  AxisPlant plant(p, kDt);
  const long n = allocations_in_steps(plant, 0.01, 4096);
  RecordProperty("allocations", std::to_string(n));
  EXPECT_EQ(n, 0) << "heap allocations in 4096 steps";
}

TEST(PlantAlloc, LbcbPlantStepMeasureAndInterlockAllocateNothing) {
  LbcbPlant plant(LbcbPlantParams::small_lbcb(std::string(MARTHS_DATA_DIR) + "/lbcb/small_lbcb_pin_positions_in.txt"),
                  kDt);
  long n = allocations_in_steps(plant, 0.005, 4096);
  EXPECT_FALSE(plant.interlock().tripped);
  // A command past the stroke capacity trips the plant's interlock: its
  // hold and ramp run on the same path.
  DaqReading r;
  t_allocations = 0;
  t_counting = true;
  Vec6 cmd{};
  cmd[2] = 1.0;
  for (int k = 0; k < 4096; ++k) {
    plant.step(cmd);
    plant.measure(r);
  }
  t_counting = false;
  n += t_allocations;
  EXPECT_TRUE(plant.interlock().tripped);
  RecordProperty("allocations", std::to_string(n));
  EXPECT_EQ(n, 0) << "heap allocations in the steps";
}

}  // namespace
}  // namespace marths::plant
