#include "services/openfresco/protocol.hpp"

#include <bit>
#include <cmath>
#include <cstring>

#include <fmt/format.h>

namespace marths::openfresco {
namespace {

const char* const kRespNames[5] = {"disp", "vel", "accel", "force", "time"};

template <typename U>
U to_little(U v) noexcept {
  if constexpr (std::endian::native == std::endian::little) {
    return v;
  } else {
    U r = 0;
    for (std::size_t i = 0; i < sizeof(U); ++i) r |= ((v >> (8 * i)) & 0xFF) << (8 * (sizeof(U) - 1 - i));
    return r;
  }
}

std::vector<double> doubles(std::span<const std::uint8_t> bytes, std::size_t n, const char* what) {
  if (bytes.size() != 8 * n) {
    throw ProtocolError(kWrongSize, fmt::format("{}: {} bytes, expected {} ({} float64)", what, bytes.size(), 8 * n, n));
  }
  std::vector<double> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = read_f64(bytes.data() + 8 * i);
  return v;
}

void check_finite(const std::vector<double>& v, std::size_t from, std::size_t to, const char* what) {
  for (std::size_t i = from; i < to && i < v.size(); ++i) {
    if (!std::isfinite(v[i])) throw ProtocolError(kNonFinite, fmt::format("{}: value [{}] is {}", what, i, v[i]));
  }
}

// The action code in [0]: an integral, finite number.
int action_code(const std::vector<double>& v, const char* what) {
  if (!std::isfinite(v[0])) throw ProtocolError(kNonFinite, fmt::format("{}: the action code [0] is {}", what, v[0]));
  if (v[0] != std::floor(v[0]) || std::abs(v[0]) > 1e6) {
    throw ProtocolError(kUnknownAction, fmt::format("{}: action code {:g} is not an OpenFresco action", what, v[0]));
  }
  return static_cast<int>(v[0]);
}

}  // namespace

const char* action_name(Action a) noexcept {
  switch (a) {
    case Action::open: return "open";
    case Action::setup: return "setup";
    case Action::set_trial: return "setTrialResponse";
    case Action::execute: return "execute";
    case Action::commit: return "commitState";
    case Action::get_daq: return "getDaqResponse";
    case Action::get_disp: return "getDisp";
    case Action::get_vel: return "getVel";
    case Action::get_accel: return "getAccel";
    case Action::get_force: return "getForce";
    case Action::get_time: return "getTime";
    case Action::get_initial_stiff: return "getInitialStiff";
    case Action::get_tangent_stiff: return "getTangentStiff";
    case Action::get_damp: return "getDamp";
    case Action::get_mass: return "getMass";
    case Action::die: return "die";
  }
  return "?";
}

double read_f64(const std::uint8_t* p) noexcept {
  std::uint64_t u = 0;
  std::memcpy(&u, p, 8);
  return std::bit_cast<double>(to_little(u));
}
std::int32_t read_i32(const std::uint8_t* p) noexcept {
  std::uint32_t u = 0;
  std::memcpy(&u, p, 4);
  return static_cast<std::int32_t>(to_little(u));
}
void write_f64(std::uint8_t* p, double v) noexcept {
  const std::uint64_t u = to_little(std::bit_cast<std::uint64_t>(v));
  std::memcpy(p, &u, 8);
}
void write_i32(std::uint8_t* p, std::int32_t v) noexcept {
  const std::uint32_t u = to_little(static_cast<std::uint32_t>(v));
  std::memcpy(p, &u, 4);
}

bool supported_version(double v) noexcept { return std::abs(v - 2.7) < 1e-9 || std::abs(v - 2.8) < 1e-9; }

void check_sizes(const Sizes& s, Protocol p) {
  const char* who = p == Protocol::simapp ? "SimApp setup" : "actor setup";
  for (std::size_t i = 0; i < 5; ++i) {
    for (const auto& [arr, name] : {std::pair{&s.ctrl, "sizeCtrl"}, std::pair{&s.daq, "sizeDaq"}}) {
      const int v = (*arr)[i];
      if (v < 0 || v > kMaxVectorSize) {
        throw ProtocolError(kBadSetup, fmt::format("{}: {} {} = {} is outside [0, {}]", who, name, kRespNames[i], v,
                                                   kMaxVectorSize));
      }
    }
  }
  if (s.ctrl[Resp::time] > 1 || s.daq[Resp::time] > 1) {
    throw ProtocolError(kBadSetup, fmt::format("{}: time sizes {} (control) and {} (DAQ): at most 1", who,
                                               s.ctrl[Resp::time], s.daq[Resp::time]));
  }
  if (s.ctrl[Resp::disp] < 1) {
    throw ProtocolError(kBadSetup, fmt::format("{}: sizeCtrl disp = {}: a trial needs displacements", who,
                                               s.ctrl[Resp::disp]));
  }
  if (s.data_size < 1 || s.data_size > kMaxDataSize) {
    throw ProtocolError(kBadSetup, fmt::format("{}: dataSize = {} is outside [1, {}]", who, s.data_size, kMaxDataSize));
  }
  if (s.data_size < 1 + s.ctrl_total() || s.data_size < s.daq_total()) {
    throw ProtocolError(kBadSetup, fmt::format("{}: dataSize = {} cannot hold the trial (1 + {}) or the response ({})",
                                               who, s.data_size, s.ctrl_total(), s.daq_total()));
  }
  if (p == Protocol::simapp) {
    const long long n = s.ctrl[Resp::disp];
    if (s.data_size < n * n) {
      throw ProtocolError(kBadSetup, fmt::format("{}: dataSize = {} cannot hold a {} x {} matrix reply", who,
                                                 s.data_size, n, n));
    }
  }
}

void check_sizes_for_mapping(const Sizes& s, int n, Protocol p) {
  const char* who = p == Protocol::simapp ? "SimApp setup" : "actor setup";
  if (s.ctrl[Resp::disp] != n) {
    throw ProtocolError(kBadSetup, fmt::format("{}: the client's trial has {} displacements; numerical.dofs (or "
                                               "transformation) maps {} DOF(s)",
                                               who, s.ctrl[Resp::disp], n));
  }
  for (std::size_t i : {Resp::vel, Resp::accel}) {
    if (s.ctrl[i] != 0 && s.ctrl[i] != n) {
      throw ProtocolError(kBadSetup, fmt::format("{}: sizeCtrl {} = {}, expected 0 or {}", who,
                                                 i == Resp::vel ? "vel" : "accel", s.ctrl[i], n));
    }
  }
  if (s.ctrl[Resp::force] != 0) {
    throw ProtocolError(kBadSetup, fmt::format("{}: sizeCtrl force = {}: force control is not offered, the box "
                                               "follows displacements",
                                               who, s.ctrl[Resp::force]));
  }
  for (std::size_t i = 0; i < 4; ++i) {
    if (s.daq[i] != 0 && s.daq[i] != n) {
      static const char* names[4] = {"disp", "vel", "accel", "force"};
      throw ProtocolError(kBadSetup, fmt::format("{}: sizeDaq {} = {}, expected 0 or {}", who, names[i], s.daq[i], n));
    }
  }
}

Sizes decode_simapp_sizes(std::span<const std::uint8_t> bytes) {
  if (bytes.size() != 44) {
    throw ProtocolError(kWrongSize, fmt::format("SimApp setup: {} bytes, expected 44 (11 int32)", bytes.size()));
  }
  Sizes s;
  for (std::size_t i = 0; i < 5; ++i) {
    s.ctrl[i] = read_i32(bytes.data() + 4 * i);
    s.daq[i] = read_i32(bytes.data() + 4 * (5 + i));
  }
  s.data_size = read_i32(bytes.data() + 40);
  check_sizes(s, Protocol::simapp);
  return s;
}

std::vector<std::uint8_t> encode_simapp_sizes(const Sizes& s) {
  std::vector<std::uint8_t> b(44);
  for (std::size_t i = 0; i < 5; ++i) {
    write_i32(b.data() + 4 * i, s.ctrl[i]);
    write_i32(b.data() + 4 * (5 + i), s.daq[i]);
  }
  write_i32(b.data() + 40, s.data_size);
  return b;
}

void decode_handshake(std::span<const std::uint8_t> bytes) {
  if (bytes.size() != 4) {
    throw ProtocolError(kHandshake, fmt::format("endianness handshake: {} bytes, expected 4 (int32 1)", bytes.size()));
  }
  const std::int32_t v = read_i32(bytes.data());
  if (v != 1 && v != 0x01000000) {
    throw ProtocolError(kHandshake, fmt::format("endianness handshake: int32 {} (0x{:08x}), expected 1: not an "
                                                "OpenFresco ShadowSite",
                                                v, static_cast<std::uint32_t>(v)));
  }
}

std::vector<std::uint8_t> encode_handshake() {
  std::vector<std::uint8_t> b(4);
  write_i32(b.data(), 1);
  return b;
}

Message decode_actor_open(std::span<const std::uint8_t> bytes) {
  const std::vector<double> v = doubles(bytes, kActorOpenSize, "actor open");
  const int code = action_code(v, "actor open");
  if (code != static_cast<int>(Action::open)) {
    throw ProtocolError(kUnknownAction, fmt::format("actor open: action {} where open (1) was expected", code));
  }
  check_finite(v, 1, 3, "actor open");
  if (!supported_version(v[2])) {
    throw ProtocolError(kVersion, fmt::format("ShadowSite speaks OpenFresco version {:g}; this site speaks 2.7 and 2.8 "
                                              "(refused)",
                                              v[2]));
  }
  Message m;
  m.action = Action::open;
  m.tag = v[1];
  m.version = v[2];
  return m;
}

int decode_actor_setup(std::span<const std::uint8_t> bytes) {
  const std::vector<double> v = doubles(bytes, kActorOpenSize, "actor setup");
  const int code = action_code(v, "actor setup");
  if (code != static_cast<int>(Action::setup)) {
    throw ProtocolError(kUnknownAction, fmt::format("actor setup: action {} where setup (2) was expected", code));
  }
  check_finite(v, 1, 2, "actor setup");
  if (v[1] != std::floor(v[1]) || v[1] < 1 || v[1] > kMaxDataSize) {
    throw ProtocolError(kBadSetup, fmt::format("actor setup: dataSize = {:g} is not an integer in [1, {}]", v[1],
                                               kMaxDataSize));
  }
  return static_cast<int>(v[1]);
}

Sizes decode_actor_sizes(std::span<const std::uint8_t> bytes, int data_size) {
  if (bytes.size() != 40) {
    throw ProtocolError(kWrongSize, fmt::format("actor setup sizes: {} bytes, expected 40 (5 + 5 int32)", bytes.size()));
  }
  Sizes s;
  for (std::size_t i = 0; i < 5; ++i) {
    s.ctrl[i] = read_i32(bytes.data() + 4 * i);
    s.daq[i] = read_i32(bytes.data() + 4 * (5 + i));
  }
  s.data_size = data_size;
  check_sizes(s, Protocol::actor);
  return s;
}

std::vector<std::uint8_t> encode_actor_sizes(const Sizes& s) {
  std::vector<std::uint8_t> b(40);
  for (std::size_t i = 0; i < 5; ++i) {
    write_i32(b.data() + 4 * i, s.ctrl[i]);
    write_i32(b.data() + 4 * (5 + i), s.daq[i]);
  }
  return b;
}

Message decode_message(std::span<const std::uint8_t> bytes, const Sizes& s, Protocol p) {
  const char* who = p == Protocol::simapp ? "SimApp message" : "actor message";
  const std::vector<double> v = doubles(bytes, static_cast<std::size_t>(s.data_size), who);
  const int code = action_code(v, who);
  Message m;
  auto known = [&](std::initializer_list<int> codes) {
    for (int c : codes)
      if (c == code) return true;
    return false;
  };
  const bool ok = p == Protocol::simapp ? known({1, 2, 3, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 99})
                                        : known({3, 5, 6, 99});
  if (!ok) {
    const bool is_action = known({1, 2, 4, 7, 8, 9, 10, 11, 12, 13, 14, 15});
    throw ProtocolError(kUnknownAction,
                        is_action ? fmt::format("{}: action {} ({}) is not valid here", who, code,
                                                action_name(static_cast<Action>(code)))
                                  : fmt::format("{}: unknown action code {}", who, code));
  }
  m.action = static_cast<Action>(code);
  auto slice = [&](std::size_t from, int n) {
    return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(from),
                               v.begin() + static_cast<std::ptrdiff_t>(from) + n);
  };
  if (m.action == Action::set_trial) {
    const std::size_t end = 1 + static_cast<std::size_t>(s.ctrl_total());
    check_finite(v, 1, end, "setTrialResponse");
    std::size_t at = 1;
    std::vector<double>* parts[5] = {&m.disp, &m.vel, &m.accel, &m.force, &m.time};
    for (std::size_t i = 0; i < 5; ++i) {
      *parts[i] = slice(at, s.ctrl[i]);
      at += static_cast<std::size_t>(s.ctrl[i]);
    }
  } else if (m.action == Action::commit && s.ctrl[Resp::time] == 1) {
    const std::size_t at = 1 + static_cast<std::size_t>(s.ctrl_total() - 1);
    // The time of a commit is informative only: a non-finite one is refused
    // all the same, since only a broken client sends it.
    check_finite(v, at, at + 1, "commitState");
    m.time = slice(at, 1);
  } else if (m.action == Action::die && p == Protocol::actor) {
    m.tag = std::isfinite(v[1]) ? v[1] : 0.0;
  }
  return m;
}

std::vector<std::uint8_t> encode_doubles(std::span<const double> values, std::size_t n) {
  if (values.size() > n) {
    throw std::logic_error(fmt::format("encode_doubles: {} values do not fit in {}", values.size(), n));
  }
  std::vector<std::uint8_t> b(8 * n, 0);
  for (std::size_t i = 0; i < values.size(); ++i) write_f64(b.data() + 8 * i, values[i]);
  return b;
}

std::vector<std::uint8_t> encode_message(double action, std::span<const double> values, std::size_t n) {
  std::vector<double> all;
  all.reserve(values.size() + 1);
  all.push_back(action);
  all.insert(all.end(), values.begin(), values.end());
  return encode_doubles(all, n);
}

}  // namespace marths::openfresco
