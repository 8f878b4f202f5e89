// The OpenFresco protocols' decoders (services/openfresco/protocol,
// marths_openfresco_protocol): the bytes an OpenFresco client sends the
// site. Handled: a decode returns checked values (sizes within the bounds,
// trial vectors of the announced sizes, every value finite, a supported
// version) or throws ProtocolError with a known Event code and a message;
// any other exception is a finding.
//
// Input: byte 0 picks the protocol (bit 0: actor) and the stage (bits 1-2:
// setup sizes, handshake, open or setup message, or a stepping message after
// a setup read from the first 44 bytes); the rest is what the client sent.
#include <set>
#include <span>
#include <string>

#include "services/openfresco/protocol.hpp"
#include "tests/fuzz/fuzz_common.hpp"

namespace {

using namespace marths::openfresco;

void check_error(const ProtocolError& e) {
  static const std::set<std::string> codes = {kUnknownAction, kWrongSize, kBadSetup, kNonFinite, kVersion, kHandshake};
  marths::fuzz::require(codes.count(e.code()) == 1, "a refusal with an unknown Event code: " + e.code());
  marths::fuzz::require(std::string(e.what()).size() > 0, "a refusal without a message");
}

void check_sizes_bounds(const Sizes& s) {
  for (int v : s.ctrl) marths::fuzz::require(v >= 0 && v <= kMaxVectorSize, "an accepted control size out of bounds");
  for (int v : s.daq) marths::fuzz::require(v >= 0 && v <= kMaxVectorSize, "an accepted DAQ size out of bounds");
  marths::fuzz::require(s.data_size > 0 && s.data_size <= kMaxDataSize, "an accepted data size out of bounds");
  marths::fuzz::require(s.data_size >= s.ctrl_total() + 1, "an accepted data size too small for the trial");
}

void check_message(const Message& m, const Sizes& s) {
  const std::vector<double>* parts[5] = {&m.disp, &m.vel, &m.accel, &m.force, &m.time};
  for (const std::vector<double>* p : parts)
    for (double v : *p) marths::fuzz::require_finite(v, "an accepted message's value");
  if (m.action == Action::set_trial) {
    for (int i = 0; i < 5; ++i)
      marths::fuzz::require(static_cast<int>(parts[i]->size()) == s.ctrl[static_cast<std::size_t>(i)],
                            "an accepted trial whose vector is not of its announced size");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const Protocol p = (data[0] & 1) ? Protocol::actor : Protocol::simapp;
  const int stage = (data[0] >> 1) & 3;
  const std::span<const std::uint8_t> rest(data + 1, size - 1);
  try {
    switch (stage) {
      case 0: check_sizes_bounds(decode_simapp_sizes(rest)); break;
      case 1:
        if (p == Protocol::actor) {
          decode_handshake(rest);
        } else {
          const int n = decode_actor_setup(rest);
          marths::fuzz::require(n > 0 && n <= kMaxDataSize, "an accepted actor data size out of bounds");
        }
        break;
      case 2: {
        const Message m = decode_actor_open(rest);
        marths::fuzz::require(supported_version(m.version), "an open of an unsupported version was accepted");
        break;
      }
      default: {
        if (rest.size() < 44) return 0;
        Sizes s;
        if (p == Protocol::simapp) {
          s = decode_simapp_sizes(rest.first(44));
        } else {
          const int n = static_cast<int>(read_i32(rest.data())) & 0xFFFF;
          s = decode_actor_sizes(rest.subspan(4, 40), n);
        }
        check_sizes_bounds(s);
        check_message(decode_message(rest.subspan(44), s, p), s);
        break;
      }
    }
  } catch (const ProtocolError& e) {
    check_error(e);
  }
  return 0;
}
