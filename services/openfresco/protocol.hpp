// The two TCP protocols of OpenFresco clients, as pure functions on byte
// buffers: no sockets, no DDS, no state. The service (openfresco_node.cpp)
// reads the bytes with timeouts and passes them here; a fuzz target can
// call the same entry points with any bytes.
//
// SimApp (OpenSees `element genericClient`, OpenFresco's C/Fortran/Abaqus/
// LS-DYNA/Simulink generic clients): no handshake; the client sends 11 int32
// (the control sizes disp, vel, accel, force, time; the DAQ sizes in the same
// order; dataSize), then messages of dataSize float64 with the action code
// in [0].
// Actor site (OpenSees/OpenFresco `expSite ShadowSite`): a 4-byte int32 1
// each way (endianness), open [1, tag, version] in 256 float64 answered
// [0, tag, version], setup [2, dataSize] in 256 float64 followed by 5 + 5
// int32 sizes, then dataSize-float64 messages; die is answered [4, tag].
//
// Every value on the wire is little-endian (a big-endian OpenFresco peer
// swaps its own bytes after the handshake). Every decode function either
// returns a typed, checked value or throws ProtocolError, whose code() is
// the Event code and whose what() names what is wrong with the offending
// values.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace marths::openfresco {

enum class Protocol { simapp, actor };

// OpenFresco's action codes (FrescoGlobals.h).
enum class Action : int {
  open = 1,
  setup = 2,
  set_trial = 3,
  execute = 4,
  commit = 5,
  get_daq = 6,
  get_disp = 7,
  get_vel = 8,
  get_accel = 9,
  get_force = 10,
  get_time = 11,
  get_initial_stiff = 12,
  get_tangent_stiff = 13,
  get_damp = 14,
  get_mass = 15,
  die = 99,
};
const char* action_name(Action a) noexcept;

// Event codes of the rejections.
inline constexpr const char* kUnknownAction = "unknown_action";
inline constexpr const char* kWrongSize = "wrong_size";
inline constexpr const char* kBadSetup = "bad_setup";
inline constexpr const char* kNonFinite = "non_finite";
inline constexpr const char* kVersion = "version";
inline constexpr const char* kHandshake = "handshake";

class ProtocolError : public std::runtime_error {
 public:
  ProtocolError(std::string code, const std::string& what) : std::runtime_error(what), code_(std::move(code)) {}
  const std::string& code() const noexcept { return code_; }

 private:
  std::string code_;
};

// The response kinds, in wire order (OF_Resp_*).
enum Resp : std::size_t { disp = 0, vel = 1, accel = 2, force = 3, time = 4 };

// Bounds past which a setup is absurd rather than large: a generic client
// of 1024 basic DOFs has a matrix of 8 MiB; more is a corrupt or hostile
// message, not a model.
inline constexpr int kMaxVectorSize = 1024;
inline constexpr int kMaxDataSize = 1024 * 1024;
inline constexpr std::size_t kActorOpenSize = 256;  // float64 of the open and setup messages

struct Sizes {
  std::array<int, 5> ctrl{};  // trial: disp, vel, accel, force, time
  std::array<int, 5> daq{};   // response: disp, vel, accel, force, time
  int data_size = 0;          // float64 per message
  int ctrl_total() const noexcept { return ctrl[0] + ctrl[1] + ctrl[2] + ctrl[3] + ctrl[4]; }
  int daq_total() const noexcept { return daq[0] + daq[1] + daq[2] + daq[3] + daq[4]; }
};

// One decoded message of the stepping phase.
struct Message {
  Action action = Action::get_force;
  // set_trial: the trial, split per the control sizes (each empty when its
  // size is 0); commit: time alone, when the control sizes have one.
  std::vector<double> disp, vel, accel, force, time;
  // open (actor): the peer's tag and version; die (actor): the peer's tag.
  double tag = 0.0, version = 0.0;
};

// ---- SimApp ----
// The 11 int32 of the client's setup. Throws bad_setup (negative or absurd
// sizes, a data size too small for the trial, the response or, with
// `matrices`, an n x n matrix of the control displacements) or wrong_size.
Sizes decode_simapp_sizes(std::span<const std::uint8_t> bytes);
std::vector<std::uint8_t> encode_simapp_sizes(const Sizes& s);

// ---- Actor ----
// The client's endianness int32: 1 in either byte order. Throws handshake.
void decode_handshake(std::span<const std::uint8_t> bytes);
std::vector<std::uint8_t> encode_handshake();
// The open message (256 float64): its tag and version. Throws version (a
// version other than 2.7 or 2.8, naming both), unknown_action, non_finite
// or wrong_size.
Message decode_actor_open(std::span<const std::uint8_t> bytes);
// The setup message (256 float64): the data size it announces; then the two
// size vectors (5 int32 each) with decode_actor_sizes.
int decode_actor_setup(std::span<const std::uint8_t> bytes);
Sizes decode_actor_sizes(std::span<const std::uint8_t> bytes, int data_size);
std::vector<std::uint8_t> encode_actor_sizes(const Sizes& s);  // the 10 int32 (a client's)

// True for the OpenFresco versions this site speaks (2.7, 2.8).
bool supported_version(double v) noexcept;

// ---- both ----
// Checks a setup's sizes (the SimApp decoder calls it; the actor's too).
void check_sizes(const Sizes& s, Protocol p);
// What the site can answer for a client of n mapped DOFs: n trial
// displacements, velocities and accelerations 0 or n, no force control,
// responses 0 or n. Throws bad_setup naming both counts.
void check_sizes_for_mapping(const Sizes& s, int n, Protocol p);
// One message of data_size float64. Throws wrong_size, non_finite (naming
// the index), unknown_action (naming the code; for SimApp open and setup
// come back as such and are to be ignored; for the actor they are
// unexpected after the setup and rejected here).
Message decode_message(std::span<const std::uint8_t> bytes, const Sizes& s, Protocol p);

// `values` then zeros, to n float64 (values.size() <= n, else logic_error).
std::vector<std::uint8_t> encode_doubles(std::span<const double> values, std::size_t n);
// A client's message (the test client's and the fuzz corpus'): action then values.
std::vector<std::uint8_t> encode_message(double action, std::span<const double> values, std::size_t n);

// Little-endian primitives.
double read_f64(const std::uint8_t* p) noexcept;
std::int32_t read_i32(const std::uint8_t* p) noexcept;
void write_f64(std::uint8_t* p, double v) noexcept;
void write_i32(std::uint8_t* p, std::int32_t v) noexcept;

}  // namespace marths::openfresco
