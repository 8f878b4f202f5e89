// The OpenFresco protocols' decoder and encoder against hand-written bytes,
// the client-to-Cartesian mapping, and the numerical section of a test
// definition. No sockets, no DDS.
#include <unistd.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "common/config.hpp"
#include "services/openfresco/protocol.hpp"
#include "services/openfresco/site_mapping.hpp"

namespace marths::openfresco {
namespace {

using Bytes = std::vector<std::uint8_t>;

// Little-endian bytes written out by hand, not by the encoder under test.
Bytes i32s(std::initializer_list<std::int32_t> v) {
  Bytes b;
  for (std::int32_t x : v) {
    const auto u = static_cast<std::uint32_t>(x);
    for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>((u >> (8 * i)) & 0xFF));
  }
  return b;
}
Bytes f64s(std::vector<double> v, std::size_t n) {
  v.resize(n, 0.0);
  Bytes b;
  for (double x : v) {
    std::uint64_t u = 0;
    std::memcpy(&u, &x, 8);
    for (int i = 0; i < 8; ++i) b.push_back(static_cast<std::uint8_t>((u >> (8 * i)) & 0xFF));
  }
  return b;
}

// What a ProtocolError says: its code and a substring of its text.
void expect_error(const std::function<void()>& f, const std::string& code, const std::string& text) {
  try {
    f();
    ADD_FAILURE() << "no ProtocolError, expected " << code << ": " << text;
  } catch (const ProtocolError& e) {
    EXPECT_EQ(e.code(), code) << e.what();
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

// OpenSees genericClient with one basic DOF: ctrl disp, vel, accel 1, time 1;
// DAQ force 1; dataSize 256.
const Bytes kGenericClientSizes = i32s({1, 1, 1, 0, 1, 0, 0, 0, 1, 0, 256});

TEST(OpenFrescoProtocol, DecodesGenericClientSizes) {
  const Sizes s = decode_simapp_sizes(kGenericClientSizes);
  EXPECT_EQ(s.ctrl, (std::array<int, 5>{1, 1, 1, 0, 1}));
  EXPECT_EQ(s.daq, (std::array<int, 5>{0, 0, 0, 1, 0}));
  EXPECT_EQ(s.data_size, 256);
  EXPECT_EQ(encode_simapp_sizes(s), kGenericClientSizes);
}

TEST(OpenFrescoProtocol, RefusesAbsurdSizes) {
  expect_error([] { decode_simapp_sizes(i32s({1, 1, 1, 0, 1, 0, 0, 0, 1, 0})); }, kWrongSize, "40 bytes, expected 44");
  expect_error([] { decode_simapp_sizes(i32s({-3, 1, 1, 0, 1, 0, 0, 0, 1, 0, 256})); }, kBadSetup, "sizeCtrl disp = -3");
  expect_error([] { decode_simapp_sizes(i32s({1, 1, 1, 0, 1, 0, 0, 0, 100000, 0, 256})); }, kBadSetup,
               "sizeDaq force = 100000");
  expect_error([] { decode_simapp_sizes(i32s({1, 1, 1, 0, 1, 0, 0, 0, 1, 0, 2000000000})); }, kBadSetup,
               "dataSize = 2000000000");
  expect_error([] { decode_simapp_sizes(i32s({1, 1, 1, 0, 1, 0, 0, 0, 1, 0, 3})); }, kBadSetup, "cannot hold the trial");
  expect_error([] { decode_simapp_sizes(i32s({0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 256})); }, kBadSetup,
               "a trial needs displacements");
  expect_error([] { decode_simapp_sizes(i32s({20, 0, 0, 0, 0, 0, 0, 0, 20, 0, 100})); }, kBadSetup, "20 x 20 matrix");
  expect_error([] { decode_simapp_sizes(i32s({1, 0, 0, 0, 2, 0, 0, 0, 1, 0, 256})); }, kBadSetup, "time sizes 2");
}

TEST(OpenFrescoProtocol, DecodesTrialAndRequests) {
  const Sizes s = decode_simapp_sizes(kGenericClientSizes);
  // [3, disp, vel, accel, time]
  const Message m = decode_message(f64s({3, 0.25, -1.5, 9.0, 0.125}, 256), s, Protocol::simapp);
  EXPECT_EQ(m.action, Action::set_trial);
  EXPECT_EQ(m.disp, std::vector<double>{0.25});
  EXPECT_EQ(m.vel, std::vector<double>{-1.5});
  EXPECT_EQ(m.accel, std::vector<double>{9.0});
  EXPECT_TRUE(m.force.empty());
  EXPECT_EQ(m.time, std::vector<double>{0.125});
  for (int code : {5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 99, 1, 2}) {
    EXPECT_EQ(static_cast<int>(decode_message(f64s({double(code)}, 256), s, Protocol::simapp).action), code);
  }
  // A commit carries the time where the trial has it.
  const Message c = decode_message(f64s({5, 0, 0, 0, 0.5}, 256), s, Protocol::simapp);
  EXPECT_EQ(c.time, std::vector<double>{0.5});
}

TEST(OpenFrescoProtocol, RefusesBadMessages) {
  const Sizes s = decode_simapp_sizes(kGenericClientSizes);
  expect_error([&] { decode_message(f64s({42}, 256), s, Protocol::simapp); }, kUnknownAction, "unknown action code 42");
  expect_error([&] { decode_message(f64s({4}, 256), s, Protocol::simapp); }, kUnknownAction, "action 4 (execute)");
  expect_error([&] { decode_message(f64s({3.5}, 256), s, Protocol::simapp); }, kUnknownAction, "action code 3.5");
  expect_error([&] { decode_message(f64s({10}, 255), s, Protocol::simapp); }, kWrongSize, "2040 bytes, expected 2048");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  expect_error([&] { decode_message(f64s({3, 0.1, nan, 0, 0}, 256), s, Protocol::simapp); }, kNonFinite, "value [2]");
  expect_error([&] { decode_message(f64s({3, inf, 0, 0, 0}, 256), s, Protocol::simapp); }, kNonFinite, "value [1] is inf");
  expect_error([&] { decode_message(f64s({nan}, 256), s, Protocol::simapp); }, kNonFinite, "action code [0]");
  // Padding past the trial is not looked at.
  EXPECT_NO_THROW(decode_message(f64s({3, 0, 0, 0, 0, nan}, 256), s, Protocol::simapp));
}

TEST(OpenFrescoProtocol, ActorOpenSetupAndStepping) {
  decode_handshake(i32s({1}));
  decode_handshake(Bytes{0, 0, 0, 1});  // a big-endian peer, which swaps its own bytes after this
  expect_error([] { decode_handshake(i32s({7})); }, kHandshake, "int32 7");
  expect_error([] { decode_handshake(Bytes{1, 0}); }, kHandshake, "2 bytes");
  EXPECT_EQ(encode_handshake(), i32s({1}));

  const Message o27 = decode_actor_open(f64s({1, 3, 2.7}, 256));
  EXPECT_EQ(o27.tag, 3.0);
  EXPECT_EQ(o27.version, 2.7);
  EXPECT_EQ(decode_actor_open(f64s({1, 1, 2.8}, 256)).version, 2.8);
  expect_error([] { decode_actor_open(f64s({1, 1, 2.6}, 256)); }, kVersion, "version 2.6; this site speaks 2.7 and 2.8");
  expect_error([] { decode_actor_open(f64s({1, 1, 3.0}, 256)); }, kVersion, "2.7 and 2.8");
  expect_error([] { decode_actor_open(f64s({2, 1, 2.8}, 256)); }, kUnknownAction, "where open (1)");
  expect_error([] { decode_actor_open(f64s({1, 1, 2.8}, 3)); }, kWrongSize, "24 bytes, expected 2048");

  EXPECT_EQ(decode_actor_setup(f64s({2, 8}, 256)), 8);
  expect_error([] { decode_actor_setup(f64s({2, -1}, 256)); }, kBadSetup, "dataSize = -1");
  expect_error([] { decode_actor_setup(f64s({2, 1e12}, 256)); }, kBadSetup, "dataSize = 1e+12");
  // ShadowSite of one DOF: trial disp, vel, accel; DAQ disp and force.
  const Sizes s = decode_actor_sizes(i32s({1, 1, 1, 0, 0, 1, 0, 0, 1, 0}), 8);
  EXPECT_EQ(s.ctrl, (std::array<int, 5>{1, 1, 1, 0, 0}));
  EXPECT_EQ(s.daq, (std::array<int, 5>{1, 0, 0, 1, 0}));
  EXPECT_EQ(encode_actor_sizes(s), i32s({1, 1, 1, 0, 0, 1, 0, 0, 1, 0}));
  expect_error([] { decode_actor_sizes(i32s({1, 1, 1, 0, 0, 1, 0, 0, 1, 0}), 3); }, kBadSetup, "dataSize = 3");

  const Message m = decode_message(f64s({3, 0.01, 0.2, -3}, 8), s, Protocol::actor);
  EXPECT_EQ(m.disp, std::vector<double>{0.01});
  EXPECT_EQ(decode_message(f64s({99, 3}, 8), s, Protocol::actor).tag, 3.0);
  // The actor site answers only trial, commit, DAQ and die after the setup.
  expect_error([&] { decode_message(f64s({10}, 8), s, Protocol::actor); }, kUnknownAction, "action 10 (getForce)");
  expect_error([&] { decode_message(f64s({1, 1, 2.8}, 8), s, Protocol::actor); }, kUnknownAction, "action 1 (open)");
}

TEST(OpenFrescoProtocol, SizesAgainstTheMapping) {
  const Sizes one = decode_simapp_sizes(kGenericClientSizes);
  EXPECT_NO_THROW(check_sizes_for_mapping(one, 1, Protocol::simapp));
  expect_error([&] { check_sizes_for_mapping(one, 2, Protocol::simapp); }, kBadSetup,
               "the client's trial has 1 displacements; numerical.dofs (or transformation) maps 2 DOF(s)");
  const Sizes force_ctrl = decode_actor_sizes(i32s({1, 0, 0, 1, 0, 0, 0, 0, 1, 0}), 8);
  expect_error([&] { check_sizes_for_mapping(force_ctrl, 1, Protocol::actor); }, kBadSetup, "force control");
  const Sizes daq = decode_actor_sizes(i32s({2, 0, 0, 0, 0, 1, 0, 0, 2, 0}), 8);
  expect_error([&] { check_sizes_for_mapping(daq, 2, Protocol::actor); }, kBadSetup, "sizeDaq disp = 1, expected 0 or 2");
}

TEST(OpenFrescoProtocol, EncodesRepliesPadded) {
  const double v[2] = {1.5, -2.0};
  EXPECT_EQ(encode_doubles(v, 4), f64s({1.5, -2.0}, 4));
  EXPECT_EQ(encode_message(10, {}, 3), f64s({10}, 3));
  EXPECT_THROW(encode_doubles(v, 1), std::logic_error);
}

TEST(OpenFrescoMapping, UnitsAndDofs) {
  // Client in N-mm, DOFs x and rz.
  std::vector<double> T(12, 0.0);
  T[0 * 2 + 0] = 1.0;
  T[5 * 2 + 1] = 1.0;
  const SiteMapping m(2, T, 1e-3, 1.0);
  const double d[2] = {12.5, 0.01};
  const Vec6 x = m.to_cartesian(d);
  EXPECT_DOUBLE_EQ(x[0], 0.0125);
  EXPECT_DOUBLE_EQ(x[5], 0.01);  // radians stay radians
  const Vec6 r{249.0, 0, 0, 0, 0, 3.0};  // N and N m
  const std::vector<double> q = m.force_to_client(r);
  EXPECT_DOUBLE_EQ(q[0], 249.0);
  EXPECT_DOUBLE_EQ(q[1], 3000.0);  // N mm
  const std::vector<double> back = m.displacement_to_client(x);
  EXPECT_DOUBLE_EQ(back[0], 12.5);
  EXPECT_DOUBLE_EQ(back[1], 0.01);
  // Row-major [[1, 2], [3, 4]] goes on the wire as column-major 1 3 2 4.
  EXPECT_EQ(m.column_major({1, 2, 3, 4}), (std::vector<double>{1, 3, 2, 4}));
  EXPECT_THROW(SiteMapping(2, std::vector<double>(6, 0.0), 1.0, 1.0), std::invalid_argument);
  EXPECT_THROW(SiteMapping(1, std::vector<double>(6, 0.0), 0.0, 1.0), std::invalid_argument);
}

// ---- the numerical section of a test definition ----
std::filesystem::path write_def(const std::string& numerical) {
  // One folder per process: ctest may run the tests of this file in parallel.
  const auto dir =
      std::filesystem::temp_directory_path() / ("marths_test_openfresco_config_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto p = dir / "t.yaml";
  std::ofstream(p) << "test: {name: of}\n"
                   << "ground_motion: {file: " << MARTHS_DATA_DIR << "/ground_motions/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"
                   << ", scale: 3 %, direction: x}\n"
                   << "structure: {type: sdof, stiffness: 19.9026 N/mm, physical_stiffness: 19.9026 N/mm}\n"
                   << "plant: {lbcb: {pins: " << MARTHS_DATA_DIR << "/lbcb/small_lbcb_pin_positions_in.txt}}\n"
                   << numerical;
  return p;
}

void expect_config_error(const std::string& numerical, const std::string& text) {
  try {
    load_test(write_def(numerical));
    ADD_FAILURE() << "no ConfigError, expected: " << text;
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

TEST(OpenFrescoConfig, DefaultsAndUnits) {
  const TestDefinition none = load_test(write_def(""));
  EXPECT_EQ(none.numerical.source, "numsub");
  const TestDefinition t = load_test(write_def(
      "numerical: {source: openfresco, protocol: actor, units: {length: mm, force: N}, dofs: [x],\n"
      "  initial_stiffness: 19.9026, mass: [[0.01]]}\n"));
  EXPECT_EQ(t.numerical.protocol, "actor");
  EXPECT_EQ(t.numerical.port, 8090);
  EXPECT_EQ(t.numerical.bind, "127.0.0.1");
  EXPECT_DOUBLE_EQ(t.numerical.length_factor, 1e-3);
  EXPECT_DOUBLE_EQ(t.numerical.force_factor, 1.0);
  EXPECT_EQ(t.numerical.initial_stiffness, std::vector<double>{19.9026});
  EXPECT_EQ(t.numerical.tangent_stiffness, std::vector<double>{19.9026});
  EXPECT_EQ(t.numerical.mass, std::vector<double>{0.01});
  EXPECT_EQ(t.numerical.damping, std::vector<double>{0.0});
  // --set numerical.port works, and changes the hash (the services agree on it).
  const TestDefinition p = load_test(write_def("numerical: {source: openfresco}\n"), {"numerical.port=9123"});
  EXPECT_EQ(p.numerical.port, 9123);
  const TestDefinition tr = load_test(write_def(
      "numerical: {source: openfresco, transformation: [[1, 0], [0, 0], [0, 0], [0, 0], [0, 0], [0, 1]]}\n"));
  EXPECT_EQ(tr.numerical.n_dofs, 2);
  EXPECT_EQ(tr.numerical.T[11], 1.0);
}

TEST(OpenFrescoConfig, ChecksNameTheField) {
  expect_config_error("numerical: {source: opensees}\n", "numerical.source: 'opensees' is not one of");
  expect_config_error("numerical: {source: openfresco, protocol: udp}\n", "numerical.protocol");
  expect_config_error("numerical: {source: openfresco, port: 70000}\n", "numerical.port: 70000 is outside");
  expect_config_error("numerical: {source: openfresco, bind: localhost}\n", "numerical.bind: 'localhost' is not an IPv4");
  expect_config_error("numerical: {source: openfresco, allow: [10.0.0.300]}\n", "numerical.allow[0]");
  expect_config_error("numerical: {source: openfresco, units: {length: ft}}\n", "numerical.units.length");
  expect_config_error("numerical: {source: openfresco, timeout: 9 s}\n", "must be shorter than qos.step_timeout");
  expect_config_error("numerical: {source: openfresco, dofs: [x, q]}\n", "numerical.dofs[1]: 'q'");
  expect_config_error("numerical: {source: openfresco, dofs: [x, x]}\n", "given twice");
  expect_config_error("numerical: {source: openfresco, mass: [[1, 2]]}\n", "numerical.mass");
  expect_config_error("numerical: {source: openfresco, transformation: [[1], [0]]}\n", "numerical.transformation");
  expect_config_error("numerical: {source: openfresco, colour: red}\n", "numerical.colour: unknown key");
  expect_config_error("numerical: {port: 9000}\n", "numerical.port: unknown key");
}

}  // namespace
}  // namespace marths::openfresco
