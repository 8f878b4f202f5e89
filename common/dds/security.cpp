#include "common/dds/security.hpp"

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string_view>
#include <fstream>
#include <vector>

#include <fmt/format.h>

#include "common/dds/node.hpp"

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

// Cyclone warns "Remote secure participant a:b:c:d not allowed" when a
// peer's discovery data arrives before its handshake has completed, and
// again for a peer that never authenticates. Said raw, the first reads like
// a refusal of a participant that a later line reports as authenticated:
// the line is kept, with what it means. Everything else goes to stderr as
// Cyclone's own sink writes it.
void log_sink(void*, const dds_log_data_t* d) {
  std::string_view m(d->message, d->size);
  while (!m.empty() && (m.back() == '\n' || m.back() == '\r')) m.remove_suffix(1);
  if (m.find("Remote secure participant") != std::string_view::npos && m.find("not allowed") != std::string_view::npos) {
    std::fprintf(stderr,
                 "%.*s: DDS Security refuses its data until it has authenticated (a later \"joined ... "
                 "(authenticated)\" line for it means the handshake then succeeded)\n",
                 static_cast<int>(m.size()), m.data());
  } else {
    std::fprintf(stderr, "%.*s\n", static_cast<int>(m.size()), m.data());
  }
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
  dds_set_log_sink(log_sink, nullptr);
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

std::string guid_string(const dds_guid_t& g) {
  std::string s;
  for (int i = 0; i < 16; ++i) s += fmt::format("{}{:02x}", (i > 0 && i % 4 == 0) ? ":" : "", g.v[i]);
  return s;
}

IntruderWatch::IntruderWatch(Node& node, const dds::ReaderBase& single_writer)
    : node_(node), reader_(single_writer) {
  const dds_entity_t pp = node.participant().handle();
  dds::check(dds_get_guid(pp, &self_), "dds_get_guid");
  dds::Qos own;
  dds::check(dds_get_qos(pp, own.get()), "dds_get_qos(participant)");
  char* ca = nullptr;
  secured_ = dds_qget_prop(own.get(), "dds.sec.auth.identity_ca", &ca);
  dds_free(ca);
  participants_ = dds::Entity(dds::check(dds_create_reader(pp, DDS_BUILTIN_TOPIC_DCPSPARTICIPANT, nullptr, nullptr),
                                         "dds_create_reader(DCPSParticipant)"));
  thread_ = std::thread([this] {
    while (!stop_.load()) {
      poll();
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
}

IntruderWatch::~IntruderWatch() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

void IntruderWatch::poll() {
  const std::string domain = std::to_string(node_.test().domain_id);
  for (;;) {
    void* buf[8] = {};
    dds_sample_info_t info[8];
    const dds_return_t n = dds_take(participants_.handle(), buf, info, 8, 8);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      const auto* p = static_cast<const dds_builtintopic_participant_t*>(buf[i]);
      if (std::memcmp(p->key.v, self_.v, sizeof self_.v) == 0) continue;
      const std::string guid = guid_string(p->key);
      const bool alive = info[i].instance_state == DDS_IST_ALIVE;
      // A participant that came and went between two polls arrives disposed
      // only: it is still reported as having joined.
      if (secured_ && seen_.insert(guid).second) {
        char* process = nullptr;
        if (info[i].valid_data && p->qos && dds_qget_prop(p->qos, "__ProcessName", &process)) {
          char* pid = nullptr;
          char* host = nullptr;
          (void)dds_qget_prop(p->qos, "__Pid", &pid);
          (void)dds_qget_prop(p->qos, "__Hostname", &host);
          node_.event(marths_SEVERITY_ERROR, "intruder",
                      fmt::format("participant {} (process {}, pid {}, host {}) joined domain {} without DDS "
                                  "Security; it is refused",
                                  guid, process, pid ? pid : "?", host ? host : "?", domain));
          dds_free(pid);
          dds_free(host);
        } else {
          node_.log(fmt::format("participant {} joined domain {} (authenticated)", guid, domain));
        }
        dds_free(process);
      }
      if (!alive && secured_) node_.log(fmt::format("participant {} left domain {}", guid, domain));
    }
    (void)dds_return_loan(participants_.handle(), buf, n);
  }

  // Alive writers only: a writer whose process died stays matched until its
  // participant's lease ends, and a restarted controller is no intruder.
  dds_liveliness_changed_status_t lc;
  if (dds_get_liveliness_changed_status(reader_.handle(), &lc) < 0 || lc.alive_count <= 1) return;
  dds_instance_handle_t writers[16];
  const dds_return_t nw = dds_get_matched_publications(reader_.handle(), writers, 16);
  if (nw <= 1) return;
  std::vector<std::string> owners;
  for (dds_return_t i = 0; i < nw && i < 16; ++i) {
    dds_builtintopic_endpoint_t* e = dds_get_matched_publication_data(reader_.handle(), writers[i]);
    if (!e) continue;
    const std::string g = guid_string(e->participant_key);
    if (std::find(owners.begin(), owners.end(), g) == owners.end()) owners.push_back(g);
    dds_builtintopic_free_endpoint(e);
  }
  if (owners.size() <= 1) return;
  std::string list;
  for (const std::string& g : owners) list += (list.empty() ? "" : ", ") + g;
  if (reported_.insert("writers:" + list).second) {
    node_.event(marths_SEVERITY_WARNING, "intruder",
                fmt::format("{} participants write {} (one expected): {}", owners.size(), reader_.topic_name(), list));
  }
}

}  // namespace marths::security
