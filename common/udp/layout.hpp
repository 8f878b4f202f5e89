// The datagrams exchanged with a real-time target (Speedgoat / Simulink
// Real-Time, dSPACE, xPC) through its UDP send and receive blocks: fixed
// layouts of numbers, no header. Pure code: no sockets, no DDS, no
// allocation in encode or decode.
//
// Default layout, little-endian IEEE-754 float64:
//   command (host -> target), 7 values, 56 bytes:
//     tick, stroke_cmd_0 .. stroke_cmd_5                       (m)
//   scan (target -> host), 20 values, 160 bytes:
//     command_tick, stroke_0..5 (m), force_0..5 (N), ext_0..5 (m), status
// command_tick echoes the last command the target applied; status 0 is ok,
// any other value is the target's own interlock.
//
// A layout may reorder the fields, use float32 instead of float64, big-endian
// instead of little-endian, and carry extra fields: any name that is not one
// of the above is an extra slot, written as 0 in a command and ignored in a
// scan. Every field above must appear exactly once.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace marths::udp {

enum class ValueType : std::uint8_t { float64, float32 };
enum class ByteOrder : std::uint8_t { little, big };

// Field ids. Command: tick, stroke_cmd_0..5. Scan: command_tick, stroke_0..5,
// force_0..5, ext_0..5, status.
inline constexpr std::int8_t kExtra = -1;
inline constexpr std::int8_t kTick = 0;         // command: tick; scan: command_tick
inline constexpr std::int8_t kStroke = 1;       // 1..6: stroke_cmd_i (command) or stroke_i (scan)
inline constexpr std::int8_t kForce = 7;        // 7..12: force_i
inline constexpr std::int8_t kExt = 13;         // 13..18: ext_i
inline constexpr std::int8_t kStatus = 19;
inline constexpr int kCommandFields = 7;
inline constexpr int kScanFields = 20;
inline constexpr int kMaxSlots = 64;  // at most this many values in a datagram

struct Layout {
  ValueType type = ValueType::float64;
  ByteOrder order = ByteOrder::little;
  int command_slots = 0, scan_slots = 0;
  std::array<std::int8_t, kMaxSlots> command{};  // per slot: a field id or kExtra
  std::array<std::int8_t, kMaxSlots> scan{};

  std::size_t value_bytes() const noexcept { return type == ValueType::float64 ? 8 : 4; }
  std::size_t command_bytes() const noexcept { return value_bytes() * static_cast<std::size_t>(command_slots); }
  std::size_t scan_bytes() const noexcept { return value_bytes() * static_cast<std::size_t>(scan_slots); }
};

// The default field lists, in order.
std::vector<std::string> default_command_fields();
std::vector<std::string> default_scan_fields();
// The default layout: the lists above, float64, little-endian.
Layout default_layout();

// Builds a layout from field names, "float64" | "float32" and "little" |
// "big". Throws std::invalid_argument naming the list ("command" or "scan"),
// the slot and the name: a field missing or given twice, more than kMaxSlots
// slots, an unknown type or byte order.
Layout make_layout(const std::vector<std::string>& command, const std::vector<std::string>& scan,
                   const std::string& type, const std::string& order);

// The layout's field names, for messages and docs.
std::string field_name(bool scan, std::int8_t id);

struct Command {
  std::uint64_t tick = 0;
  std::array<double, 6> stroke_cmd{};
};

struct Scan {
  std::uint64_t command_tick = 0;
  std::array<double, 6> stroke{}, force{}, ext{};
  double status = 0.0;
};

// Writes the command into out (capacity bytes); returns the datagram's size,
// or 0 when it does not fit. Real-time safe.
std::size_t encode_command(const Layout& layout, const Command& c, std::uint8_t* out, std::size_t capacity) noexcept;
// The same for a scan (the target's side: marths-rig, and tests).
std::size_t encode_scan(const Layout& layout, const Scan& s, std::uint8_t* out, std::size_t capacity) noexcept;

// Why a datagram is refused: never applied, counted and reported.
enum class Refusal : std::uint8_t {
  none,
  wrong_size,     // value: the datagram's size in bytes
  non_finite,     // slot: the first non-finite value's slot
  bad_tick,       // the tick is negative, not a whole number or too large; value: the tick
  tick_backwards, // value: the tick, below the last accepted one
  tick_ahead,     // scan: echoes a command never sent; value: the tick
  status,         // scan: nonzero status; value: the status
};
const char* to_string(Refusal r) noexcept;

struct Decoded {
  Refusal refusal = Refusal::none;
  int slot = -1;       // the offending slot, or -1
  double value = 0.0;  // the offending value (see Refusal)
};

// The scan decoder, the one entry point for bytes from a target: checks the
// size, every value's finiteness, command_tick (a whole number, not below
// last_tick, not above max_tick) and status, in that order, and writes
// `out` only when the scan is accepted. Pure and real-time safe: no
// allocation, no exception, any bytes of any size.
Decoded decode_scan(const Layout& layout, const std::uint8_t* data, std::size_t size, std::uint64_t last_tick,
                    std::uint64_t max_tick, Scan& out) noexcept;

// The command decoder (the target's side): size, finiteness, a whole tick
// not below last_tick. Pure and real-time safe.
Decoded decode_command(const Layout& layout, const std::uint8_t* data, std::size_t size, std::uint64_t last_tick,
                       Command& out) noexcept;

}  // namespace marths::udp
