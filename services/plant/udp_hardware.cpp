#include "services/plant/udp_hardware.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "common/clock.hpp"

namespace marths::plant {
namespace {

const char* const kLeg[6] = {"0", "1", "2", "3", "4", "5"};

}  // namespace

UdpHardware::UdpHardware(const TestDefinition& t, bool lockstep) : t_(t), lockstep_(lockstep) {
  const auto& u = t.plant.udp;
  try {
    layout_ = udp::make_layout(u.command_fields, u.scan_fields, u.value_type, u.byte_order);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("plant.udp.layout: {}", e.what()));
  }
  if (layout_.command_bytes() > sizeof tx_) {
    throw std::invalid_argument(fmt::format("plant.udp.layout: a command of {} bytes is longer than {}",
                                            layout_.command_bytes(), sizeof tx_));
  }
  timeout_ns_ = static_cast<std::int64_t>(u.timeout_s * 1e9);
  start_timeout_ns_ = static_cast<std::int64_t>((u.start_timeout_s > 0.0 ? u.start_timeout_s : t.qos.start_timeout_s) * 1e9);
  dt_ = 1.0 / t.control_rate_hz;
  for (auto& r : refused_) r.store(0);
  for (auto& v : last_slot_) v.store(-1);
  for (auto& v : last_value_) v.store(0.0);
  for (auto& v : sender_key_) v.store(0);
  for (auto& v : sender_count_) v.store(0);
}

UdpHardware::~UdpHardware() = default;

std::string UdpHardware::describe() const {
  return fmt::format("real-time target at {} over UDP (plant.model udp, kinematics {}), local port {}, {} {}-endian, "
                     "command {} B, scan {} B, watchdog {:g} s",
                     t_.plant.udp.target, t_.plant.model, t_.plant.udp.local_port, t_.plant.udp.value_type,
                     t_.plant.udp.byte_order, layout_.command_bytes(), layout_.scan_bytes(), t_.plant.udp.timeout_s);
}

void UdpHardware::configure() {
  try {
    target_ = udp::parse_endpoint(t_.plant.udp.target);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("plant.udp.target: {}", e.what()));
  }
  try {
    socket_ = std::make_unique<udp::Socket>(t_.plant.udp.local_host, t_.plant.udp.local_port);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("plant.udp.local_port: {}", e.what()));
  }
}

void UdpHardware::activate() {
  const std::int64_t deadline = monotonic_ns() + start_timeout_ns_;
  while (!have_scan_ && !faulted()) {
    const std::int64_t left = deadline - monotonic_ns();
    if (left <= 0) break;
    if (socket_->wait(std::min<std::int64_t>(left, 50'000'000)))
      while (take_one()) {
      }
  }
  if (faulted()) {
    throw std::runtime_error(fmt::format("the target {} reports status {:g} (its own interlock) before the start: "
                                         "nothing was commanded",
                                         t_.plant.udp.target, fault_status_.load()));
  }
  if (!have_scan_) {
    std::string seen;
    if (const std::uint64_t n = refused(); n > 0)
      seen += fmt::format("; {} scan(s) refused, the last for {}", n,
                          udp::to_string(static_cast<udp::Refusal>(last_refusal_.load())));
    if (const std::uint64_t n = intruders(); n > 0) seen += fmt::format("; {} datagram(s) from other addresses", n);
    throw std::runtime_error(fmt::format("no scan from the target {} within {:g} s (plant.udp.start_timeout): is it "
                                         "running and sending {}-byte scans to this host's port {}?{}",
                                         t_.plant.udp.target, static_cast<double>(start_timeout_ns_) / 1e9,
                                         layout_.scan_bytes(), t_.plant.udp.local_port, seen));
  }
  // The start without a jump: the controller's path begins at rest, so the
  // target must be there (within the tolerance) and is first told to stay
  // where it reports it is.
  for (int i = 0; i < 6; ++i) {
    if (std::abs(scan_.stroke[i]) > t_.plant.udp.start_tolerance) {
      throw std::runtime_error(fmt::format(
          "the target {} reports stroke_{} = {:.6g} m, farther from rest than plant.udp.start_tolerance {:g} m: "
          "bring it to rest first; nothing was commanded",
          t_.plant.udp.target, kLeg[i], scan_.stroke[i], t_.plant.udp.start_tolerance));
    }
    start_[i] = scan_.stroke[i];
  }
  (void)send(0, start_);
  last_accepted_ns_ = monotonic_ns();
}

void UdpHardware::deactivate() noexcept { socket_.reset(); }

bool UdpHardware::send(std::uint64_t tick, const Vec6& strokes) noexcept {
  udp::Command c;
  c.tick = tick;
  for (int i = 0; i < 6; ++i) c.stroke_cmd[i] = strokes[i];
  const std::size_t n = udp::encode_command(layout_, c, tx_, sizeof tx_);
  last_sent_tick_ = tick;
  last_sent_ = strokes;
  return n > 0 && socket_ && socket_->send(target_, tx_, n);
}

HardwareResult UdpHardware::write(const HardwareCommand& c) noexcept {
  if (faulted()) {
    Vec6 v{};
    ramp_.next(v);
    (void)send(++ramp_tick_, v);
    if (ramp_.at_rest()) at_rest_flag_.store(true, std::memory_order_release);
    return HardwareResult::ok;
  }
  // Before the controller's first command: where the target started.
  (void)send(c.tick, c.tick == 0 ? start_ : c.stroke_cmd);
  return HardwareResult::ok;
}

bool UdpHardware::take_one() noexcept {
  if (!socket_) return false;
  udp::Endpoint from;
  const long n = socket_->receive(rx_, sizeof rx_, from);
  if (n < 0) return false;
  if (!(from == target_)) {
    const std::uint64_t key = (static_cast<std::uint64_t>(from.addr.sin_addr.s_addr) << 16) | from.addr.sin_port;
    std::size_t k = 0;
    while (k < senders_ && sender_key_[k].load(std::memory_order_relaxed) != key) ++k;
    if (k == senders_) {
      if (senders_ < kSenders) {
        sender_key_[k].store(key, std::memory_order_relaxed);  // published by the count's release below
        ++senders_;
      } else {
        k = kSenders;
      }
    }
    if (k == kSenders) {
      intruder_ip_.store(from.addr.sin_addr.s_addr, std::memory_order_relaxed);
      intruder_port_.store(from.addr.sin_port, std::memory_order_relaxed);
    }
    sender_count_[k].fetch_add(1, std::memory_order_release);
    intruders_.fetch_add(1, std::memory_order_release);
    return true;
  }
  udp::Scan s;
  const udp::Decoded d = udp::decode_scan(layout_, rx_, static_cast<std::size_t>(n),
                                          have_scan_ ? scan_.command_tick : 0, last_sent_tick_, s);
  if (d.refusal != udp::Refusal::none) {
    const auto kind = static_cast<std::size_t>(d.refusal);
    last_slot_[kind].store(d.slot, std::memory_order_relaxed);
    last_value_[kind].store(d.value, std::memory_order_relaxed);
    last_refusal_.store(static_cast<int>(d.refusal), std::memory_order_relaxed);
    refused_[kind].fetch_add(1, std::memory_order_release);
    if (d.refusal == udp::Refusal::status) {
      fault_status_.store(d.value, std::memory_order_relaxed);
      set_fault(Fault::status);
    }
    return true;
  }
  scan_ = s;
  have_scan_ = true;
  last_accepted_ns_ = monotonic_ns();
  return true;
}

void UdpHardware::set_fault(Fault f) noexcept {
  if (faulted()) return;
  fault_tick_.store(last_sent_tick_, std::memory_order_relaxed);
  fault_silence_ns_.store(monotonic_ns() - last_accepted_ns_, std::memory_order_relaxed);
  ramp_.start(last_sent_, t_.controller.ramp_hold_s, t_.controller.ramp_velocity, t_.controller.ramp_acceleration,
              dt_);
  ramp_tick_ = last_sent_tick_;
  fault_.store(f, std::memory_order_release);
}

HardwareResult UdpHardware::read(HardwareScan& out) noexcept {
  if (faulted()) return HardwareResult::error;
  if (lockstep_) {
    // The scan that answers the last command, or the watchdog.
    const std::int64_t deadline = monotonic_ns() + timeout_ns_;
    for (;;) {
      while (take_one()) {
      }
      if (faulted()) return HardwareResult::error;
      if (have_scan_ && scan_.command_tick >= last_sent_tick_) break;
      const std::int64_t left = deadline - monotonic_ns();
      if (left <= 0) {
        set_fault(Fault::watchdog);
        return HardwareResult::error;
      }
      (void)socket_->wait(left);
    }
  } else {
    while (take_one()) {
    }
    if (faulted()) return HardwareResult::error;
    if (monotonic_ns() - last_accepted_ns_ > timeout_ns_) {
      set_fault(Fault::watchdog);
      return HardwareResult::error;
    }
  }
  out.command_tick = scan_.command_tick;
  for (int i = 0; i < 6; ++i) {
    out.stroke[i] = scan_.stroke[i];
    out.force[i] = scan_.force[i];
    out.ext[i] = scan_.ext[i];
  }
  return HardwareResult::ok;
}

std::uint64_t UdpHardware::refused() const noexcept {
  std::uint64_t n = 0;
  for (const auto& r : refused_) n += r.load(std::memory_order_relaxed);
  return n;
}

void UdpHardware::report(const EventSink& sink, std::int64_t now_ns, bool final) {
  for (std::size_t k = 0; k <= kSenders; ++k) {
    const std::uint64_t n = sender_count_[k].load(std::memory_order_acquire);
    SenderReported& r = reported_senders_[k];
    if (n == r.count) continue;
    if (r.any && !final && now_ns - r.at_ns < kIntruderEventGapNs) continue;  // held back, counted
    udp::Endpoint from;
    std::string who;
    if (k < kSenders) {
      const std::uint64_t key = sender_key_[k].load(std::memory_order_relaxed);
      from.addr.sin_addr.s_addr = static_cast<std::uint32_t>(key >> 16);
      from.addr.sin_port = static_cast<std::uint16_t>(key & 0xffff);
      who = from.text();
    } else {
      from.addr.sin_addr.s_addr = intruder_ip_.load(std::memory_order_relaxed);
      from.addr.sin_port = intruder_port_.load(std::memory_order_relaxed);
      who = fmt::format("addresses beyond the first {} (the last {})", kSenders, from.text());
    }
    const std::string rule = fmt::format("only the target {} may send to port {}; none was applied",
                                         t_.plant.udp.target, t_.plant.udp.local_port);
    sink(2, "intruder",
         r.any ? fmt::format("{} more datagram(s) refused from {} in the last {:.3g} s ({} from it in all): {}",
                             n - r.count, who, static_cast<double>(now_ns - r.at_ns) / 1e9, n, rule)
               : fmt::format("{} datagram(s) refused from {}: {} (more from it: at most one Event a second)", n, who,
                             rule));
    r.count = n;
    r.at_ns = now_ns;
    r.any = true;
  }
  for (std::size_t k = 1; k < refused_.size(); ++k) {
    const auto kind = static_cast<udp::Refusal>(k);
    if (kind == udp::Refusal::status) continue;  // the fault's own Event
    const std::uint64_t n = refused_[k].load(std::memory_order_acquire);
    if (n == reported_refused_[k]) continue;
    reported_refused_[k] = n;
    std::string detail;
    const int slot = last_slot_[k].load(std::memory_order_relaxed);
    const double value = last_value_[k].load(std::memory_order_relaxed);
    if (kind == udp::Refusal::wrong_size) {
      detail = fmt::format(": the last was {:g} bytes, the layout's scan is {}", value, layout_.scan_bytes());
    } else if (slot >= 0 && slot < layout_.scan_slots) {
      detail = fmt::format(": the last had {} = {:g} (slot {})",
                           udp::field_name(true, layout_.scan[static_cast<std::size_t>(slot)]), value, slot);
    }
    sink(2, "scan_refused",
         fmt::format("{} scan(s) from {} refused for {}{}; never applied", n, t_.plant.udp.target, udp::to_string(kind),
                     detail));
  }
  const Fault f = fault_.load(std::memory_order_acquire);
  if (f != Fault::none && !reported_fault_) {
    reported_fault_ = true;
    const std::uint64_t tick = fault_tick_.load(std::memory_order_relaxed);
    if (f == Fault::watchdog) {
      sink(2, "watchdog",
           fmt::format("no scan from the target {} for {:.3g} s (plant.udp.timeout {:g} s) after command {}: the "
                       "target is lost; holding the last command, then ramping to rest",
                       t_.plant.udp.target, static_cast<double>(fault_silence_ns_.load()) / 1e9,
                       t_.plant.udp.timeout_s, tick));
    } else {
      sink(3, "target_interlock",
           fmt::format("the target {} reports status {:g} (its own interlock) after command {}: the test stops; "
                       "the scan is refused, holding the last command, then ramping to rest",
                       t_.plant.udp.target, fault_status_.load(), tick));
    }
  }
  if (f != Fault::none && !reported_rest_ && at_rest_flag_.load(std::memory_order_acquire)) {
    reported_rest_ = true;
    sink(0, "rig_at_rest",
         fmt::format("the commands to the target came to rest after its fault (held {:g} s, then <= {:g} m/s and "
                     "{:g} m/s^2)",
                     t_.controller.ramp_hold_s, t_.controller.ramp_velocity, t_.controller.ramp_acceleration));
  }
}

}  // namespace marths::plant
