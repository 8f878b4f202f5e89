// DDS Security (Cyclone's built-in authentication, access control and
// cryptography plugins) for one marths participant.
//
// The files come from scripts/make_security.sh DIR: DIR/identity_ca.pem,
// DIR/permissions_ca.pem, DIR/governance.p7s and DIR/SERVICE/{identity.pem,
// identity_key.pem, permissions.p7s}. Security is off when DIR is empty.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

#include "common/dds.hpp"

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

}  // namespace marths::security
