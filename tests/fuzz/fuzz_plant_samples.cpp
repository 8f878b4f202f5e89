// The plant's handling of received ActuatorCommands (services/plant:
// check_command, then the emulated LBCB's step as the node applies it). The
// input is a sequence of commands with any bytes in their fields.
// Handled: a foreign or non-finite command is never applied (the last good
// one is held); what is applied either keeps the box's state finite or trips
// its interlock, and every DAQ scan is finite.
#include <cmath>

#include "services/plant/command_check.hpp"
#include "services/plant/lbcb_plant.hpp"
#include "tests/fuzz/fuzz_common.hpp"
#include "tests/fuzz/fuzz_samples.hpp"

namespace {

constexpr std::uint64_t kHash = 0x5eed5eed5eed5eedULL;

const marths::plant::LbcbPlant& pristine() {
  static const marths::plant::LbcbPlant p(
      marths::plant::LbcbPlantParams::small_lbcb(MARTHS_DATA_DIR "/lbcb/small_lbcb_pin_positions_in.txt"),
      1.0 / 4096.0);
  return p;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  using namespace marths::plant;
  FuzzedDataProvider in(data, size);
  LbcbPlant box = pristine();
  lbcb::Vec6 held{};
  std::uint64_t applied_tick = 0;
  for (int n = 0; n < 2000 && in.remaining_bytes() > 0; ++n) {
    const std::uint64_t hash = fuzz::any_hash(in, kHash);
    const std::uint64_t tick = fuzz::any_index(in, applied_tick + 1);
    double stroke[6];
    const bool jump = in.ConsumeBool();
    for (int i = 0; i < 6; ++i) {
      // Mostly small moves from the held command, so the box runs for a while.
      stroke[i] = jump ? fuzz::any_double(in, 0.06) : held[i] + in.ConsumeFloatingPointInRange<double>(-2e-5, 2e-5);
    }
    const CommandCheck c = check_command(hash, tick, stroke, kHash, applied_tick);
    if (hash != kHash) fuzz::require(c.verdict == CommandVerdict::foreign, "a foreign command was not refused");
    if (c.verdict == CommandVerdict::apply) {
      for (int i = 0; i < 6; ++i) {
        fuzz::require_finite(stroke[i], "an accepted stroke");
        held[i] = stroke[i];
      }
      applied_tick = tick;
    }
    for (int r = in.ConsumeIntegralInRange<int>(1, 8); r > 0; --r) {
      box.step(held);
      DaqReading scan;
      box.measure(scan);
      for (int i = 0; i < 6; ++i) {
        fuzz::require_finite(scan.stroke[i], "a scanned stroke");
        fuzz::require_finite(scan.force[i], "a scanned force");
        fuzz::require_finite(scan.ext[i], "a scanned string pot");
      }
      if (!box.interlock().tripped) {
        fuzz::require(box.state().allFinite(), "a non-finite state without an interlock");
      }
    }
  }
  return 0;
}
