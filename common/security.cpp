#include "common/security.hpp"

#include <fstream>

#include <fmt/format.h>

namespace marths::security {

namespace {

std::filesystem::path existing(const std::filesystem::path& p, const char* what, const std::string& service) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(p, ec)) {
    throw SecurityError(fmt::format("--security: {} of {} not found: {} (scripts/make_security.sh DIR --services {} "
                                    "makes it)",
                                    what, service, p.string(), service));
  }
  if (!std::ifstream(p)) throw SecurityError(fmt::format("--security: cannot read {} of {}: {}", what, service, p.string()));
  return p;
}

}  // namespace

Files files_for(const std::filesystem::path& dir, const std::string& service) {
  std::error_code ec;
  const std::filesystem::path d = std::filesystem::absolute(dir, ec);
  if (ec || !std::filesystem::is_directory(d, ec)) {
    throw SecurityError(fmt::format("--security {}: not a directory (make it with scripts/make_security.sh {})",
                                    dir.string(), dir.string()));
  }
  Files f;
  f.identity_ca = existing(d / "identity_ca.pem", "the identity CA certificate", service);
  f.identity_certificate = existing(d / service / "identity.pem", "the identity certificate", service);
  f.private_key = existing(d / service / "identity_key.pem", "the private key", service);
  f.permissions_ca = existing(d / "permissions_ca.pem", "the permissions CA certificate", service);
  f.governance = existing(d / "governance.p7s", "the signed governance document", service);
  f.permissions = existing(d / service / "permissions.p7s", "the signed permissions document", service);
  return f;
}

dds::Qos participant_qos(const std::filesystem::path& dir, const std::string& service) {
  const Files f = files_for(dir, service);
  dds::Qos qos;
  // Cyclone wants URIs: "file:" and an absolute path. Set through the QoS
  // (not the XML configuration), the plugins must be named too; the names
  // alone load them from Debian's libddsc directory.
  const std::pair<const char*, std::string> props[] = {
      {"dds.sec.auth.library.path", "dds_security_auth"},
      {"dds.sec.auth.library.init", "init_authentication"},
      {"dds.sec.auth.library.finalize", "finalize_authentication"},
      {"dds.sec.crypto.library.path", "dds_security_crypto"},
      {"dds.sec.crypto.library.init", "init_crypto"},
      {"dds.sec.crypto.library.finalize", "finalize_crypto"},
      {"dds.sec.access.library.path", "dds_security_ac"},
      {"dds.sec.access.library.init", "init_access_control"},
      {"dds.sec.access.library.finalize", "finalize_access_control"},
      {"dds.sec.auth.identity_ca", "file:" + f.identity_ca.string()},
      {"dds.sec.auth.identity_certificate", "file:" + f.identity_certificate.string()},
      {"dds.sec.auth.private_key", "file:" + f.private_key.string()},
      {"dds.sec.access.permissions_ca", "file:" + f.permissions_ca.string()},
      {"dds.sec.access.governance", "file:" + f.governance.string()},
      {"dds.sec.access.permissions", "file:" + f.permissions.string()},
  };
  for (const auto& [name, uri] : props) {
    dds_qset_prop(qos.get(), name, uri.c_str());
    // dds_qset_prop returns nothing; read the value back instead.
    char* got = nullptr;
    const bool ok = dds_qget_prop(qos.get(), name, &got) && got && uri == got;
    dds_free(got);
    if (!ok) throw SecurityError(fmt::format("--security: could not set the QoS property {} = {}", name, uri));
  }
  return qos;
}

dds::Participant make_participant(dds_domainid_t domain, const std::string& dir, const std::string& service) {
  if (dir.empty()) return dds::Participant(domain);
  const dds::Qos qos = participant_qos(dir, service);
  try {
    return dds::Participant(domain, &qos);
  } catch (const dds::DdsError& e) {
    throw SecurityError(fmt::format("{} with DDS Security as {} (certificates in {}): the security plugins refused "
                                    "it or did not load; Cyclone's log above says why (expired or foreign "
                                    "certificate, bad signature, no grant for domain {})",
                                    e.what(), service, dir, domain));
  }
}

}  // namespace marths::security
