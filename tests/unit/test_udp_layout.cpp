// The datagram layouts of a real-time target (common/udp/layout.hpp) against
// bytes written out by hand: both byte orders, float64 and float32, field
// order, extra fields, and every refusal of the scan decoder.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "common/udp/layout.hpp"

namespace marths::udp {
namespace {

using Bytes = std::vector<std::uint8_t>;

// IEEE-754 encodings written by hand (not by the code under test):
//   1.0    float64 3ff0000000000000  float32 3f800000
//   2.0    float64 4000000000000000  float32 40000000
//   -0.5   float64 bfe0000000000000  float32 bf000000
//   0.25   float64 3fd0000000000000  float32 3e800000
//   3.0    float64 4008000000000000  float32 40400000
//   0.0    all zero
//   NaN    float64 7ff8000000000000  float32 7fc00000
Bytes f64le(std::uint64_t bits) {
  Bytes b(8);
  for (int i = 0; i < 8; ++i) b[i] = static_cast<std::uint8_t>(bits >> (8 * i));
  return b;
}
Bytes f64be(std::uint64_t bits) {
  Bytes b = f64le(bits);
  return Bytes(b.rbegin(), b.rend());
}
Bytes f32le(std::uint32_t bits) {
  Bytes b(4);
  for (int i = 0; i < 4; ++i) b[i] = static_cast<std::uint8_t>(bits >> (8 * i));
  return b;
}
Bytes f32be(std::uint32_t bits) {
  Bytes b = f32le(bits);
  return Bytes(b.rbegin(), b.rend());
}
void append(Bytes& to, const Bytes& b) { to.insert(to.end(), b.begin(), b.end()); }

constexpr std::uint64_t k64One = 0x3ff0000000000000ULL, k64Two = 0x4000000000000000ULL,
                        k64MinusHalf = 0xbfe0000000000000ULL, k64Quarter = 0x3fd0000000000000ULL,
                        k64Three = 0x4008000000000000ULL, k64NaN = 0x7ff8000000000000ULL;
constexpr std::uint32_t k32One = 0x3f800000U, k32Two = 0x40000000U, k32MinusHalf = 0xbf000000U,
                        k32Quarter = 0x3e800000U, k32Three = 0x40400000U;

TEST(UdpLayout, DefaultSizes) {
  const Layout l = default_layout();
  EXPECT_EQ(l.command_bytes(), 56u);
  EXPECT_EQ(l.scan_bytes(), 160u);
  EXPECT_EQ(default_command_fields().front(), "tick");
  EXPECT_EQ(default_scan_fields().back(), "status");
}

TEST(UdpLayout, DefaultCommandBytesLittleEndianFloat64) {
  const Layout l = default_layout();
  Command c;
  c.tick = 2;
  c.stroke_cmd = {1.0, -0.5, 0.0, 0.25, 3.0, 2.0};
  std::uint8_t out[64];
  ASSERT_EQ(encode_command(l, c, out, sizeof out), 56u);
  Bytes want;
  for (std::uint64_t v : {k64Two, k64One, k64MinusHalf, std::uint64_t{0}, k64Quarter, k64Three, k64Two}) append(want, f64le(v));
  EXPECT_EQ(Bytes(out, out + 56), want);
  // Too small a buffer: nothing written.
  EXPECT_EQ(encode_command(l, c, out, 55), 0u);
}

TEST(UdpLayout, CommandBigEndianFloat32) {
  const Layout l = make_layout(default_command_fields(), default_scan_fields(), "float32", "big");
  EXPECT_EQ(l.command_bytes(), 28u);
  EXPECT_EQ(l.scan_bytes(), 80u);
  Command c;
  c.tick = 3;
  c.stroke_cmd = {0.25, 1.0, 2.0, -0.5, 0.0, 1.0};
  std::uint8_t out[64];
  ASSERT_EQ(encode_command(l, c, out, sizeof out), 28u);
  Bytes want;
  for (std::uint32_t v : {k32Three, k32Quarter, k32One, k32Two, k32MinusHalf, 0U, k32One}) append(want, f32be(v));
  EXPECT_EQ(Bytes(out, out + 28), want);
}

// The default scan, by hand: command_tick 3, strokes 0.25, forces 2, ext -0.5, status 0.
Bytes default_scan64(bool big, std::uint64_t status = 0, std::uint64_t tick = k64Three) {
  Bytes b;
  auto add = [&](std::uint64_t v) { append(b, big ? f64be(v) : f64le(v)); };
  add(tick);
  for (int i = 0; i < 6; ++i) add(k64Quarter);
  for (int i = 0; i < 6; ++i) add(k64Two);
  for (int i = 0; i < 6; ++i) add(k64MinusHalf);
  add(status);
  return b;
}

void expect_default_values(const Scan& s) {
  EXPECT_EQ(s.command_tick, 3u);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(s.stroke[i], 0.25);
    EXPECT_EQ(s.force[i], 2.0);
    EXPECT_EQ(s.ext[i], -0.5);
  }
  EXPECT_EQ(s.status, 0.0);
}

TEST(UdpLayout, ScanBothByteOrdersFloat64) {
  for (bool big : {false, true}) {
    const Layout l = make_layout(default_command_fields(), default_scan_fields(), "float64", big ? "big" : "little");
    const Bytes b = default_scan64(big);
    ASSERT_EQ(b.size(), 160u);
    Scan s;
    const Decoded d = decode_scan(l, b.data(), b.size(), 0, 10, s);
    EXPECT_EQ(d.refusal, Refusal::none) << to_string(d.refusal);
    expect_default_values(s);
    // Read with the other byte order, the same bytes are refused, not misread
    // as plausible values: 3.0's bytes reversed are a tiny denormal tick.
    const Layout other =
        make_layout(default_command_fields(), default_scan_fields(), "float64", big ? "little" : "big");
    Scan s2;
    EXPECT_NE(decode_scan(other, b.data(), b.size(), 0, 10, s2).refusal, Refusal::none);
  }
}

TEST(UdpLayout, ScanBothByteOrdersFloat32) {
  for (bool big : {false, true}) {
    const Layout l = make_layout(default_command_fields(), default_scan_fields(), "float32", big ? "big" : "little");
    Bytes b;
    auto add = [&](std::uint32_t v) { append(b, big ? f32be(v) : f32le(v)); };
    add(k32Three);
    for (int i = 0; i < 6; ++i) add(k32Quarter);
    for (int i = 0; i < 6; ++i) add(k32Two);
    for (int i = 0; i < 6; ++i) add(k32MinusHalf);
    add(0U);
    ASSERT_EQ(b.size(), 80u);
    Scan s;
    EXPECT_EQ(decode_scan(l, b.data(), b.size(), 0, 10, s).refusal, Refusal::none);
    expect_default_values(s);
  }
}

TEST(UdpLayout, FieldOrderAndExtraFieldsIgnored) {
  // A target that sends status first, then ext, a spare slot holding NaN,
  // force and stroke interleaved, command_tick last; the command carries a
  // spare slot too.
  std::vector<std::string> scan{"status"};
  for (int i = 0; i < 6; ++i) scan.push_back("ext_" + std::to_string(i));
  scan.push_back("spare");
  for (int i = 0; i < 6; ++i) {
    scan.push_back("force_" + std::to_string(i));
    scan.push_back("stroke_" + std::to_string(i));
  }
  scan.push_back("command_tick");
  std::vector<std::string> command{"spare", "stroke_cmd_5", "stroke_cmd_4", "stroke_cmd_3", "stroke_cmd_2",
                                   "stroke_cmd_1", "stroke_cmd_0", "tick"};
  const Layout l = make_layout(command, scan, "float64", "little");
  EXPECT_EQ(l.scan_bytes(), 21u * 8u);
  EXPECT_EQ(l.command_bytes(), 8u * 8u);

  Bytes b;
  append(b, f64le(0));
  for (int i = 0; i < 6; ++i) append(b, f64le(k64MinusHalf));
  append(b, f64le(k64NaN));  // the spare slot: ignored whatever it holds
  for (int i = 0; i < 6; ++i) {
    append(b, f64le(k64Two));
    append(b, f64le(k64Quarter));
  }
  append(b, f64le(k64Three));
  Scan s;
  const Decoded d = decode_scan(l, b.data(), b.size(), 0, 10, s);
  EXPECT_EQ(d.refusal, Refusal::none) << to_string(d.refusal) << " slot " << d.slot;
  expect_default_values(s);

  Command c;
  c.tick = 1;
  c.stroke_cmd = {1.0, 2.0, 3.0, 0.25, -0.5, 0.0};
  std::uint8_t out[64];
  ASSERT_EQ(encode_command(l, c, out, sizeof out), 64u);
  Bytes want;
  for (std::uint64_t v : {std::uint64_t{0}, std::uint64_t{0}, k64MinusHalf, k64Quarter, k64Three, k64Two, k64One, k64One}) append(want, f64le(v));
  EXPECT_EQ(Bytes(out, out + 64), want);
  Command back;
  EXPECT_EQ(decode_command(l, out, 64, 0, back).refusal, Refusal::none);
  EXPECT_EQ(back.tick, 1u);
  EXPECT_EQ(back.stroke_cmd, c.stroke_cmd);
}

TEST(UdpLayout, ScanRoundTripThroughEncoder) {
  const Layout l = make_layout(default_command_fields(), default_scan_fields(), "float64", "big");
  Scan s;
  s.command_tick = 3;
  s.stroke.fill(0.25);
  s.force.fill(2.0);
  s.ext.fill(-0.5);
  std::uint8_t out[256];
  ASSERT_EQ(encode_scan(l, s, out, sizeof out), 160u);
  EXPECT_EQ(Bytes(out, out + 160), default_scan64(true));
}

TEST(UdpLayout, RefusesWrongSize) {
  const Layout l = default_layout();
  Bytes b = default_scan64(false);
  Scan s;
  s.command_tick = 77;  // untouched on refusal
  for (std::size_t n : {std::size_t{0}, std::size_t{152}, std::size_t{159}, std::size_t{161}, std::size_t{168}}) {
    Bytes c = b;
    c.resize(n, 0);
    const Decoded d = decode_scan(l, c.data(), c.size(), 0, 10, s);
    EXPECT_EQ(d.refusal, Refusal::wrong_size) << n;
    EXPECT_EQ(d.value, static_cast<double>(n));
  }
  EXPECT_EQ(decode_scan(l, nullptr, 160, 0, 10, s).refusal, Refusal::wrong_size);
  EXPECT_EQ(s.command_tick, 77u);
  // A float32 scan is 80 bytes: the float64 one is refused by size.
  const Layout l32 = make_layout(default_command_fields(), default_scan_fields(), "float32", "little");
  EXPECT_EQ(decode_scan(l32, b.data(), b.size(), 0, 10, s).refusal, Refusal::wrong_size);
}

TEST(UdpLayout, RefusesNonFiniteNamingTheSlot) {
  const Layout l = default_layout();
  for (std::uint64_t bad : {k64NaN, std::uint64_t{0x7ff0000000000000ULL}, std::uint64_t{0xfff0000000000000ULL}}) {
    Bytes b = default_scan64(false);
    const Bytes nan = f64le(bad);
    std::copy(nan.begin(), nan.end(), b.begin() + 8 * 9);  // slot 9: force_2
    Scan s;
    const Decoded d = decode_scan(l, b.data(), b.size(), 0, 10, s);
    EXPECT_EQ(d.refusal, Refusal::non_finite);
    EXPECT_EQ(d.slot, 9);
    EXPECT_EQ(field_name(true, l.scan[9]), "force_2");
  }
  // float32 NaN, big-endian, in stroke_0.
  const Layout l32 = make_layout(default_command_fields(), default_scan_fields(), "float32", "big");
  Bytes b;
  append(b, f32be(k32Three));
  append(b, f32be(0x7fc00000U));
  for (int i = 0; i < 18; ++i) append(b, f32be(0U));
  Scan s;
  const Decoded d = decode_scan(l32, b.data(), b.size(), 0, 10, s);
  EXPECT_EQ(d.refusal, Refusal::non_finite);
  EXPECT_EQ(d.slot, 1);
}

TEST(UdpLayout, RefusesBadTicks) {
  const Layout l = default_layout();
  Scan s;
  // Backwards: command_tick 3 after 4 was accepted.
  Bytes b = default_scan64(false);
  Decoded d = decode_scan(l, b.data(), b.size(), 4, 10, s);
  EXPECT_EQ(d.refusal, Refusal::tick_backwards);
  EXPECT_EQ(d.value, 3.0);
  // The same tick again is no step back (a held command's scan).
  EXPECT_EQ(decode_scan(l, b.data(), b.size(), 3, 10, s).refusal, Refusal::none);
  // Ahead: only 2 commands were sent.
  d = decode_scan(l, b.data(), b.size(), 0, 2, s);
  EXPECT_EQ(d.refusal, Refusal::tick_ahead);
  // Not a whole number (0.25), negative (-0.5).
  b = default_scan64(false, 0, k64Quarter);
  EXPECT_EQ(decode_scan(l, b.data(), b.size(), 0, 10, s).refusal, Refusal::bad_tick);
  b = default_scan64(false, 0, k64MinusHalf);
  EXPECT_EQ(decode_scan(l, b.data(), b.size(), 0, 10, s).refusal, Refusal::bad_tick);
  // A command with a tick going backwards, at the target's side.
  Command c;
  c.tick = 5;
  std::uint8_t out[64];
  const std::size_t n = encode_command(l, c, out, sizeof out);
  Command back;
  EXPECT_EQ(decode_command(l, out, n, 6, back).refusal, Refusal::tick_backwards);
  EXPECT_EQ(decode_command(l, out, n - 1, 0, back).refusal, Refusal::wrong_size);
}

TEST(UdpLayout, RefusesNonzeroStatus) {
  const Layout l = default_layout();
  for (std::uint64_t st : {k64One, k64Three, k64MinusHalf}) {
    const Bytes b = default_scan64(false, st);
    Scan s;
    const Decoded d = decode_scan(l, b.data(), b.size(), 0, 10, s);
    EXPECT_EQ(d.refusal, Refusal::status);
    EXPECT_EQ(d.slot, 19);
    EXPECT_NE(d.value, 0.0);
    EXPECT_EQ(s.command_tick, 0u) << "a refused scan is never written out";
  }
  EXPECT_STREQ(to_string(Refusal::status), "nonzero status");
}

TEST(UdpLayout, LayoutErrorsNameTheField) {
  auto message = [](const std::vector<std::string>& c, const std::vector<std::string>& s, const std::string& type,
                    const std::string& order) {
    try {
      (void)make_layout(c, s, type, order);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::vector<std::string> missing = default_scan_fields();
  missing.erase(missing.begin() + 8);  // force_1
  EXPECT_EQ(message(default_command_fields(), missing, "float64", "little"), "scan: field 'force_1' is missing");
  std::vector<std::string> twice = default_command_fields();
  twice.push_back("tick");
  EXPECT_EQ(message(twice, default_scan_fields(), "float64", "little"),
            "command[7]: 'tick' is given twice (also at [0])");
  EXPECT_EQ(message(default_command_fields(), default_scan_fields(), "float16", "little"),
            "type: 'float16' is not float64 or float32");
  EXPECT_EQ(message(default_command_fields(), default_scan_fields(), "float64", "middle"),
            "byte_order: 'middle' is not little or big");
  std::vector<std::string> huge = default_scan_fields();
  huge.resize(65, "spare");
  EXPECT_NE(message(default_command_fields(), huge, "float64", "little").find("at most 64"), std::string::npos);
}

}  // namespace
}  // namespace marths::udp
