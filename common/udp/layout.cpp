#include "common/udp/layout.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace marths::udp {
namespace {

const char* const kDof[6] = {"0", "1", "2", "3", "4", "5"};

// The name of field `id` (command or scan list).
std::string name_of(bool scan, std::int8_t id) {
  if (id == kTick) return scan ? "command_tick" : "tick";
  if (id >= kStroke && id < kStroke + 6) return std::string(scan ? "stroke_" : "stroke_cmd_") + kDof[id - kStroke];
  if (scan && id >= kForce && id < kForce + 6) return std::string("force_") + kDof[id - kForce];
  if (scan && id >= kExt && id < kExt + 6) return std::string("ext_") + kDof[id - kExt];
  if (scan && id == kStatus) return "status";
  return "extra";
}

std::int8_t id_of(bool scan, const std::string& name) {
  const int n = scan ? kScanFields : kCommandFields;
  for (int id = 0; id < n; ++id)
    if (name_of(scan, static_cast<std::int8_t>(id)) == name) return static_cast<std::int8_t>(id);
  return kExtra;
}

int fill(bool scan, const std::vector<std::string>& names, std::array<std::int8_t, kMaxSlots>& slots) {
  const char* list = scan ? "scan" : "command";
  if (names.size() > static_cast<std::size_t>(kMaxSlots)) {
    throw std::invalid_argument(std::string(list) + ": " + std::to_string(names.size()) + " fields, at most " +
                                std::to_string(kMaxSlots));
  }
  const int n = scan ? kScanFields : kCommandFields;
  std::array<int, kScanFields> seen{};
  seen.fill(-1);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::int8_t id = id_of(scan, names[i]);
    slots[i] = id;
    if (id == kExtra) continue;
    if (seen[static_cast<std::size_t>(id)] >= 0) {
      throw std::invalid_argument(std::string(list) + "[" + std::to_string(i) + "]: '" + names[i] +
                                  "' is given twice (also at [" + std::to_string(seen[static_cast<std::size_t>(id)]) +
                                  "])");
    }
    seen[static_cast<std::size_t>(id)] = static_cast<int>(i);
  }
  for (int id = 0; id < n; ++id) {
    if (seen[static_cast<std::size_t>(id)] < 0) {
      throw std::invalid_argument(std::string(list) + ": field '" + name_of(scan, static_cast<std::int8_t>(id)) +
                                  "' is missing");
    }
  }
  return static_cast<int>(names.size());
}

constexpr bool host_little() noexcept { return std::endian::native == std::endian::little; }

double get(const Layout& l, const std::uint8_t* p) noexcept {
  const bool swap = (l.order == ByteOrder::little) != host_little();
  if (l.type == ValueType::float64) {
    std::uint64_t u;
    std::memcpy(&u, p, 8);
    if (swap) u = __builtin_bswap64(u);
    return std::bit_cast<double>(u);
  }
  std::uint32_t u;
  std::memcpy(&u, p, 4);
  if (swap) u = __builtin_bswap32(u);
  return static_cast<double>(std::bit_cast<float>(u));
}

void put(const Layout& l, double v, std::uint8_t* p) noexcept {
  const bool swap = (l.order == ByteOrder::little) != host_little();
  if (l.type == ValueType::float64) {
    std::uint64_t u = std::bit_cast<std::uint64_t>(v);
    if (swap) u = __builtin_bswap64(u);
    std::memcpy(p, &u, 8);
    return;
  }
  std::uint32_t u = std::bit_cast<std::uint32_t>(static_cast<float>(v));
  if (swap) u = __builtin_bswap32(u);
  std::memcpy(p, &u, 4);
}

// 2^53: every whole number up to it is exact in a double.
constexpr double kMaxTick = 9007199254740992.0;

// Checks a tick value; sets d and returns false when refused.
bool check_tick(double v, int slot, std::uint64_t last, Decoded& d, std::uint64_t& tick) noexcept {
  if (v < 0.0 || v > kMaxTick || v != std::floor(v)) {
    d = {Refusal::bad_tick, slot, v};
    return false;
  }
  tick = static_cast<std::uint64_t>(v);
  if (tick < last) {
    d = {Refusal::tick_backwards, slot, v};
    return false;
  }
  return true;
}

}  // namespace

std::vector<std::string> default_command_fields() {
  std::vector<std::string> f;
  for (int id = 0; id < kCommandFields; ++id) f.push_back(name_of(false, static_cast<std::int8_t>(id)));
  return f;
}

std::vector<std::string> default_scan_fields() {
  std::vector<std::string> f;
  for (int id = 0; id < kScanFields; ++id) f.push_back(name_of(true, static_cast<std::int8_t>(id)));
  return f;
}

Layout default_layout() { return make_layout(default_command_fields(), default_scan_fields(), "float64", "little"); }

Layout make_layout(const std::vector<std::string>& command, const std::vector<std::string>& scan,
                   const std::string& type, const std::string& order) {
  Layout l;
  if (type == "float64") l.type = ValueType::float64;
  else if (type == "float32") l.type = ValueType::float32;
  else throw std::invalid_argument("type: '" + type + "' is not float64 or float32");
  if (order == "little") l.order = ByteOrder::little;
  else if (order == "big") l.order = ByteOrder::big;
  else throw std::invalid_argument("byte_order: '" + order + "' is not little or big");
  l.command_slots = fill(false, command, l.command);
  l.scan_slots = fill(true, scan, l.scan);
  return l;
}

std::string field_name(bool scan, std::int8_t id) { return name_of(scan, id); }

std::size_t encode_command(const Layout& l, const Command& c, std::uint8_t* out, std::size_t capacity) noexcept {
  const std::size_t n = l.command_bytes();
  if (n > capacity) return 0;
  const std::size_t w = l.value_bytes();
  for (int i = 0; i < l.command_slots; ++i) {
    const std::int8_t id = l.command[static_cast<std::size_t>(i)];
    double v = 0.0;
    if (id == kTick) v = static_cast<double>(c.tick);
    else if (id >= kStroke && id < kStroke + 6) v = c.stroke_cmd[static_cast<std::size_t>(id - kStroke)];
    put(l, v, out + static_cast<std::size_t>(i) * w);
  }
  return n;
}

std::size_t encode_scan(const Layout& l, const Scan& s, std::uint8_t* out, std::size_t capacity) noexcept {
  const std::size_t n = l.scan_bytes();
  if (n > capacity) return 0;
  const std::size_t w = l.value_bytes();
  for (int i = 0; i < l.scan_slots; ++i) {
    const std::int8_t id = l.scan[static_cast<std::size_t>(i)];
    double v = 0.0;
    if (id == kTick) v = static_cast<double>(s.command_tick);
    else if (id >= kStroke && id < kStroke + 6) v = s.stroke[static_cast<std::size_t>(id - kStroke)];
    else if (id >= kForce && id < kForce + 6) v = s.force[static_cast<std::size_t>(id - kForce)];
    else if (id >= kExt && id < kExt + 6) v = s.ext[static_cast<std::size_t>(id - kExt)];
    else if (id == kStatus) v = s.status;
    put(l, v, out + static_cast<std::size_t>(i) * w);
  }
  return n;
}

const char* to_string(Refusal r) noexcept {
  switch (r) {
    case Refusal::none: return "accepted";
    case Refusal::wrong_size: return "wrong size";
    case Refusal::non_finite: return "non-finite value";
    case Refusal::bad_tick: return "tick not a whole number";
    case Refusal::tick_backwards: return "tick going backwards";
    case Refusal::tick_ahead: return "tick of a command never sent";
    case Refusal::status: return "nonzero status";
  }
  return "?";
}

Decoded decode_scan(const Layout& l, const std::uint8_t* data, std::size_t size, std::uint64_t last_tick,
                    std::uint64_t max_tick, Scan& out) noexcept {
  Decoded d;
  if (data == nullptr || size != l.scan_bytes() || l.scan_slots == 0) {
    d = {Refusal::wrong_size, -1, static_cast<double>(size)};
    return d;
  }
  const std::size_t w = l.value_bytes();
  std::array<double, kMaxSlots> v{};
  for (int i = 0; i < l.scan_slots; ++i) {
    v[static_cast<std::size_t>(i)] = get(l, data + static_cast<std::size_t>(i) * w);
    // Extra slots are ignored whatever they hold (a target may pad with
    // anything); every field that is read must be finite.
    if (l.scan[static_cast<std::size_t>(i)] != kExtra && !std::isfinite(v[static_cast<std::size_t>(i)])) {
      d = {Refusal::non_finite, i, v[static_cast<std::size_t>(i)]};
      return d;
    }
  }
  Scan s;
  double status = 0.0;
  int status_slot = -1;
  for (int i = 0; i < l.scan_slots; ++i) {
    const std::int8_t id = l.scan[static_cast<std::size_t>(i)];
    const double x = v[static_cast<std::size_t>(i)];
    if (id == kTick) {
      if (!check_tick(x, i, last_tick, d, s.command_tick)) return d;
      if (s.command_tick > max_tick) {
        d = {Refusal::tick_ahead, i, x};
        return d;
      }
    } else if (id >= kStroke && id < kStroke + 6) {
      s.stroke[static_cast<std::size_t>(id - kStroke)] = x;
    } else if (id >= kForce && id < kForce + 6) {
      s.force[static_cast<std::size_t>(id - kForce)] = x;
    } else if (id >= kExt && id < kExt + 6) {
      s.ext[static_cast<std::size_t>(id - kExt)] = x;
    } else if (id == kStatus) {
      status = x;
      status_slot = i;
    }
  }
  if (status != 0.0) {
    d = {Refusal::status, status_slot, status};
    return d;
  }
  s.status = status;
  out = s;
  return d;
}

Decoded decode_command(const Layout& l, const std::uint8_t* data, std::size_t size, std::uint64_t last_tick,
                       Command& out) noexcept {
  Decoded d;
  if (data == nullptr || size != l.command_bytes() || l.command_slots == 0) {
    d = {Refusal::wrong_size, -1, static_cast<double>(size)};
    return d;
  }
  const std::size_t w = l.value_bytes();
  Command c;
  for (int i = 0; i < l.command_slots; ++i) {
    const double x = get(l, data + static_cast<std::size_t>(i) * w);
    const std::int8_t id = l.command[static_cast<std::size_t>(i)];
    if (id == kExtra) continue;
    if (!std::isfinite(x)) {
      d = {Refusal::non_finite, i, x};
      return d;
    }
    if (id == kTick) {
      if (!check_tick(x, i, last_tick, d, c.tick)) return d;
    } else if (id >= kStroke && id < kStroke + 6) {
      c.stroke_cmd[static_cast<std::size_t>(id - kStroke)] = x;
    }
  }
  out = c;
  return d;
}

}  // namespace marths::udp
