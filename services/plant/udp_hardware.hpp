// A real-time target (Speedgoat, dSPACE, xPC, or marths-rig) behind the
// hardware interface: one command datagram per control tick to the target,
// scans back, in the layout of plant.udp.layout (common/udp/layout.hpp).
//
//   configure  binds plant.udp.local_port; resolves plant.udp.target
//   activate   waits for the target's first scan (plant.udp.start_timeout,
//              default qos.start_timeout), refuses a start farther than
//              plant.udp.start_tolerance from rest, and sends the reported
//              strokes as command tick 0: the target is told to stay where
//              it is, and the controller's path starts from rest
//   write      sends the command (tick 0, before the controller's first: the
//              start position again, never a jump to zero)
//   read       lockstep: waits for the scan that echoes the last command;
//              realtime: the newest scan that has come, never waiting
//
// Every datagram is checked before use: one from any address but the
// target's is refused and counted, each sender apart (Event `intruder`: the
// first at once, then at most one a second per sender with the count since
// the last; report() runs every lockstep tick, and a flood must not become
// a flood of Events); a scan of the wrong
// size, with a non-finite value, or a command_tick going backwards or ahead
// of the commands sent is refused and counted (Event `scan_refused`); a
// nonzero status is the target's own interlock and stops the test (Event
// `target_interlock`). Nothing refused is ever applied or published.
// Watchdog: no accepted scan for plant.udp.timeout is a lost target (Event
// `watchdog`). On either fault the component holds the last command, then
// ramps to rest (controller.ramp_hold, ramp_velocity, ramp_acceleration),
// sending that to the target whatever it is given; read() has no scan.
#pragma once

#include <atomic>
#include <memory>

#include "common/clock.hpp"
#include "common/config.hpp"
#include "common/udp/layout.hpp"
#include "common/udp/socket.hpp"
#include "services/plant/hardware_interface.hpp"
#include "services/plant/hold_ramp.hpp"

namespace marths::plant {

class UdpHardware final : public HardwareInterface {
 public:
  // Checks plant.udp (throws std::invalid_argument naming the field).
  UdpHardware(const TestDefinition& t, bool lockstep);
  ~UdpHardware() override;

  std::string describe() const override;
  void configure() override;
  void activate() override;
  void deactivate() noexcept override;

  HardwareResult write(const HardwareCommand& c) noexcept override;
  HardwareResult read(HardwareScan& out) noexcept override;
  bool faulted() const noexcept override { return fault_.load(std::memory_order_acquire) != Fault::none; }
  bool at_rest() const noexcept override { return at_rest_flag_.load(std::memory_order_acquire); }
  bool scans_after_fault() const noexcept override { return false; }
  void report(const EventSink& sink) override { report(sink, monotonic_ns(), false); }
  void report_final(const EventSink& sink) override { report(sink, monotonic_ns(), true); }
  // The same on a given clock (monotonic ns; the rate limit's, for tests);
  // `final`: nothing held back.
  void report(const EventSink& sink, std::int64_t now_ns, bool final);

  // Counters, for tests and the log.
  std::uint64_t refused() const noexcept;
  std::uint64_t intruders() const noexcept { return intruders_.load(std::memory_order_relaxed); }
  // Foreign senders told apart; datagrams from more are counted together.
  static constexpr std::size_t kSenders = 8;
  static constexpr std::int64_t kIntruderEventGapNs = 1'000'000'000;

 private:
  enum class Fault : std::uint8_t { none, watchdog, status };
  // One datagram from the socket: refused and counted, or accepted into scan_.
  bool take_one() noexcept;  // false when no datagram was waiting
  void set_fault(Fault f) noexcept;
  bool send(std::uint64_t tick, const Vec6& strokes) noexcept;

  const TestDefinition& t_;
  bool lockstep_;
  udp::Layout layout_;
  udp::Endpoint target_{};
  std::unique_ptr<udp::Socket> socket_;
  std::int64_t timeout_ns_ = 0, start_timeout_ns_ = 0;
  double dt_ = 0.0;

  std::uint8_t rx_[2048]{};
  std::uint8_t tx_[1024]{};
  udp::Scan scan_{};          // the last accepted
  bool have_scan_ = false;
  std::uint64_t last_sent_tick_ = 0;
  Vec6 last_sent_{};          // the last strokes sent
  Vec6 start_{};              // the strokes the target reported at activate
  std::int64_t last_accepted_ns_ = 0;
  HoldRamp ramp_;
  std::uint64_t ramp_tick_ = 0;

  std::atomic<Fault> fault_{Fault::none};
  std::atomic<bool> at_rest_flag_{false};
  std::atomic<double> fault_status_{0.0};
  std::atomic<std::uint64_t> fault_tick_{0};
  std::atomic<std::int64_t> fault_silence_ns_{0};
  // Refusals by kind (index: udp::Refusal), each kind's last slot and value.
  std::array<std::atomic<std::uint64_t>, 7> refused_{};
  std::array<std::atomic<int>, 7> last_slot_{};
  std::array<std::atomic<double>, 7> last_value_{};
  std::atomic<int> last_refusal_{0};
  std::atomic<std::uint64_t> intruders_{0};
  std::atomic<std::uint32_t> intruder_ip_{0};  // the last of the senders beyond kSenders
  std::atomic<std::uint16_t> intruder_port_{0};
  // Per foreign sender (address << 16 | port; slot kSenders: all the others),
  // claimed by the loop's thread, read by report().
  std::array<std::atomic<std::uint64_t>, kSenders + 1> sender_key_{};
  std::array<std::atomic<std::uint64_t>, kSenders + 1> sender_count_{};
  std::size_t senders_ = 0;  // the loop's thread only
  // Non-real-time side: what report() has published.
  std::array<std::uint64_t, 7> reported_refused_{};
  struct SenderReported {
    std::uint64_t count = 0;
    std::int64_t at_ns = 0;
    bool any = false;
  };
  std::array<SenderReported, kSenders + 1> reported_senders_{};
  bool reported_fault_ = false, reported_rest_ = false;
};

}  // namespace marths::plant
