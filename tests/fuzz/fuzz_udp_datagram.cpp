// The UDP datagram codec (common/udp/layout, marths_udp_layout): the bytes a
// real-time target sends the plant (scans), and those the plant sends it
// (commands, as marths-rig decodes them). Handled: a datagram is accepted
// with finite values, its size the layout's, its tick within [last, max] and
// status 0 (scans), and it encodes back to the same values; or it is refused
// with a reason and `out` is left as it was. The decoders are noexcept: any
// exception is a finding.
//
// Input: byte 0 picks the layout (bit 0 float32, bit 1 big-endian, bit 2
// fields in reverse order, bits 3-4 extra fields), bytes 1-2 the last tick,
// byte 3 the ticks allowed ahead; the rest is the datagram.
#include <algorithm>
#include <cstring>

#include "common/udp/layout.hpp"
#include "tests/fuzz/fuzz_common.hpp"

namespace {

using namespace marths;

udp::Layout layout_of(std::uint8_t pick) {
  std::vector<std::string> command = udp::default_command_fields(), scan = udp::default_scan_fields();
  if (pick & 4) {
    std::reverse(command.begin(), command.end());
    std::reverse(scan.begin(), scan.end());
  }
  for (int i = 0; i < ((pick >> 3) & 3); ++i) {
    command.insert(command.begin() + 1, "extra");
    scan.push_back("extra");
  }
  return udp::make_layout(command, scan, (pick & 1) ? "float32" : "float64", (pick & 2) ? "big" : "little");
}

bool same(const udp::Scan& a, const udp::Scan& b) {
  return a.command_tick == b.command_tick && a.stroke == b.stroke && a.force == b.force && a.ext == b.ext &&
         a.status == b.status;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 4) return 0;
  const udp::Layout l = layout_of(data[0]);
  const std::uint64_t last = static_cast<std::uint64_t>(data[1]) | (static_cast<std::uint64_t>(data[2]) << 8);
  const std::uint64_t max = last + data[3];
  const std::uint8_t* d = data + 4;
  const std::size_t n = size - 4;

  udp::Scan sentinel;
  sentinel.command_tick = 424242;
  sentinel.status = -1.0;
  udp::Scan s = sentinel;
  const udp::Decoded ds = udp::decode_scan(l, d, n, last, max, s);
  if (ds.refusal == udp::Refusal::none) {
    fuzz::require(n == l.scan_bytes(), "a scan of the wrong size was accepted");
    fuzz::require(s.command_tick >= last && s.command_tick <= max, "a scan's tick outside [last, max] was accepted");
    fuzz::require(s.status == 0.0, "a scan with a nonzero status was accepted");
    for (int i = 0; i < 6; ++i) {
      fuzz::require_finite(s.stroke[i], "an accepted scan's stroke");
      fuzz::require_finite(s.force[i], "an accepted scan's force");
      fuzz::require_finite(s.ext[i], "an accepted scan's ext");
    }
    std::uint8_t buf[udp::kMaxSlots * 8];
    const std::size_t m = udp::encode_scan(l, s, buf, sizeof buf);
    fuzz::require(m == l.scan_bytes(), "an accepted scan does not encode back to the layout's size");
    udp::Scan back;
    fuzz::require(udp::decode_scan(l, buf, m, last, max, back).refusal == udp::Refusal::none && same(back, s),
                  "an accepted scan does not decode again to the same values");
  } else {
    fuzz::require(same(s, sentinel), std::string("a refused scan (") + udp::to_string(ds.refusal) + ") was written");
  }

  udp::Command c;
  c.tick = 777;
  const udp::Decoded dc = udp::decode_command(l, d, n, last, c);
  if (dc.refusal == udp::Refusal::none) {
    fuzz::require(n == l.command_bytes(), "a command of the wrong size was accepted");
    fuzz::require(c.tick >= last, "a command going backwards was accepted");
    for (double v : c.stroke_cmd) fuzz::require_finite(v, "an accepted command's stroke");
  } else {
    fuzz::require(c.tick == 777, std::string("a refused command (") + udp::to_string(dc.refusal) + ") was written");
  }
  return 0;
}
