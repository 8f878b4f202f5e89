// DDS Security (Cyclone's built-in authentication, access control and
// cryptography plugins) for one marths participant.
//
// The files come from scripts/make_security.sh DIR: DIR/identity_ca.pem,
// DIR/permissions_ca.pem, DIR/governance.p7s and DIR/SERVICE/{identity.pem,
// identity_key.pem, permissions.p7s}. Security is off when DIR is empty.
#pragma once

#include <atomic>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>

#include "common/dds/dds.hpp"

namespace marths {
class Node;
}

namespace marths::security {

struct SecurityError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The files of `service` in `dir` (absolute paths), in the order of the
// dds.sec.* properties they feed.
struct Files {
  std::filesystem::path identity_ca, identity_certificate, private_key;
  std::filesystem::path permissions_ca, governance, permissions;
};

// Throws SecurityError naming the first missing or unreadable file (and the
// script that makes it).
Files files_for(const std::filesystem::path& dir, const std::string& service);

// Participant QoS with the dds.sec.* properties of `service`. Throws
// SecurityError as files_for does.
dds::Qos participant_qos(const std::filesystem::path& dir, const std::string& service);

// A participant on `domain`: with the security of `service` when `dir` is
// not empty, plain otherwise. A participant that the plugins refuse (expired
// or foreign certificate, bad signature, no grant for this domain) throws
// SecurityError with Cyclone's return code; Cyclone logs the plugin's reason.
dds::Participant make_participant(dds_domainid_t domain, const std::string& dir, const std::string& service);

// A DDS GUID as 32 hex digits in four groups (as Cyclone's traces print it).
std::string guid_string(const dds_guid_t& g);

// Makes intrusion attempts visible: Event `intruder` from a service's node,
// in a thread of its own (not real-time), polling every 100 ms what
// discovery reported:
//   - with security on, a participant that joins the domain without it. It
//     can match nothing, but Cyclone 0.10.2 still lists it in DCPSParticipant,
//     with its process name, pid and host (secured participants announce
//     none), so the Event says where it runs;
//     (severity error);
//   - more than one participant with a live writer of the watched reader's
//     topic (one expected: the controller's ActuatorCommand; severity
//     warning). Without security this is how an intruder shows; with it, a
//     second writer cannot match.
// With security on, every other participant that joins or leaves is logged
// (its GUID), so that a certified participant is on record as well.
class IntruderWatch {
 public:
  IntruderWatch(Node& node, const dds::ReaderBase& single_writer);
  ~IntruderWatch();
  IntruderWatch(const IntruderWatch&) = delete;
  IntruderWatch& operator=(const IntruderWatch&) = delete;

 private:
  void poll();

  Node& node_;
  const dds::ReaderBase& reader_;
  bool secured_ = false;
  dds_guid_t self_{};
  dds::Entity participants_;
  std::set<std::string> seen_, reported_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace marths::security
