// The plant's hardware interface, after ros2_control's: one component per
// physical end of the loop, behind one lifecycle, so that the plant node
// cannot tell an emulator from a rig and the controller cannot either.
//
//   constructed  the description is parsed and checked (throws naming the
//                field); nothing communicates yet
//   configure()  communication is up; nothing moves (throws on failure)
//   activate()   the first scan is there (the rest or start position);
//                commands are accepted from now on (throws on failure)
//   read/write   the real-time loop: noexcept, allocation-free; they return
//                ok or error, and an error means fault() says why
//   deactivate() communication down; nothing is commanded any more
//
// Per tick the node writes the command (the newest, or the held one) and
// then reads the scan that answers it. After a fault the component brings
// the actuators to rest by itself, whatever write() is given (its own hold
// and ramp); the node keeps calling write() at the control rate until
// at_rest(). A component that faults in read() has no scan to publish.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "common/vec6.hpp"

namespace marths::plant {

struct HardwareCommand {
  std::uint64_t tick = 0;  // the controller's command tick (0: none yet)
  Vec6 stroke_cmd{};       // m (rad for the axis box's rotations)
};

struct HardwareScan {
  std::uint64_t command_tick = 0;  // the last command the hardware applied
  Vec6 stroke{}, force{}, ext{};
};

enum class HardwareResult { ok, error };

// What the non-real-time side publishes for the component: an Event with a
// severity (0 info .. 3 fatal, as marths_EventSeverity), a code and a message.
using EventSink = std::function<void(int severity, const std::string& code, const std::string& message)>;

class HardwareInterface {
 public:
  HardwareInterface() = default;
  HardwareInterface(const HardwareInterface&) = delete;  // one owner per piece of hardware
  HardwareInterface& operator=(const HardwareInterface&) = delete;
  virtual ~HardwareInterface() = default;

  virtual std::string describe() const = 0;  // for the log: what is behind the plant
  virtual void configure() = 0;
  virtual void activate() = 0;
  virtual void deactivate() noexcept = 0;

  // Real-time safe. write: apply the command for one control period.
  virtual HardwareResult write(const HardwareCommand& c) noexcept = 0;
  // Real-time safe. read: the scan after the last write (before any write:
  // the start position).
  virtual HardwareResult read(HardwareScan& out) noexcept = 0;

  // Real-time safe: a fault is latched (an interlock, a lost target).
  virtual bool faulted() const noexcept = 0;
  // Real-time safe: after a fault, the hold and ramp have reached rest.
  virtual bool at_rest() const noexcept = 0;
  // Whether read() still gives scans after a fault (the emulator measures
  // its own ramp; a target that is gone or in its own interlock does not).
  virtual bool scans_after_fault() const noexcept = 0;
  // Real-time safe: the platform's true pose (m, rad) after the last write,
  // where the component knows it (the emulated LBCB does: it is what its
  // emulated reference instrument measures; a real-time target does not).
  virtual bool true_pose(Vec6& out) const noexcept {
    (void)out;
    return false;
  }

  // Not real-time: publishes what happened since the last call (faults,
  // refusals, counts) as Events. Called from the status thread and at the end.
  virtual void report(const EventSink& sink) = 0;
  // The last report, at the end of the test: also what report() holds back
  // to keep its Events few (counts it publishes at most once a second).
  virtual void report_final(const EventSink& sink) { report(sink); }
};

}  // namespace marths::plant
