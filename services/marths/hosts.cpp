#include "services/marths/hosts.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "common/dds/qos.hpp"

namespace marths::launcher {
namespace {

// Strict reading of one mapping: file, line and dotted field in every error,
// and every key present must be known.
class Map {
 public:
  Map(const YAML::Node& n, std::string path, std::string file) : n_(n), path_(std::move(path)), file_(std::move(file)) {
    if (!n_ || !n_.IsMap()) fail(path_, "must be a mapping of keys to values", n_);
  }
  [[noreturn]] void fail(const std::string& field, const std::string& what, const YAML::Node& at = {}) const {
    std::string where = file_;
    if (at && at.Mark().line >= 0) where += fmt::format(":{}", at.Mark().line + 1);
    throw ConfigError(fmt::format("{}: {}: {}", where, field, what));
  }
  std::string field(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  YAML::Node get(const std::string& key) {
    known_.insert(key);
    const YAML::Node& c = n_;
    return c[key];
  }
  std::string text(const std::string& key, const std::string& def, bool required = false) {
    const YAML::Node v = get(key);
    if (!v) {
      if (required) fail(field(key), "is required", n_);
      return def;
    }
    if (!v.IsScalar() || v.as<std::string>().empty()) fail(field(key), "must be a non-empty string", v);
    return v.as<std::string>();
  }
  // A command: one string split on blanks, or a list of arguments.
  std::vector<std::string> words(const std::string& key) {
    const YAML::Node v = get(key);
    std::vector<std::string> out;
    if (!v) return out;
    if (v.IsScalar()) {
      std::istringstream ss(v.as<std::string>());
      for (std::string w; ss >> w;) out.push_back(w);
    } else if (v.IsSequence()) {
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (!v[i].IsScalar()) fail(fmt::format("{}[{}]", field(key), i), "must be a string", v[i]);
        out.push_back(v[i].as<std::string>());
      }
    } else {
      fail(field(key), "must be a command (a string or a list of strings)", v);
    }
    return out;
  }
  // Unknown keys first: a misspelt key is reported as such, not as the
  // missing one it was meant to be.
  void only(std::initializer_list<const char*> keys) {
    for (const char* k : keys) known_.insert(k);
    finish();
  }
  void finish() const {
    for (const auto& kv : n_) {
      // YAML allows a list or a mapping as a key ("? [a, b]: 1"); no key here is one.
      if (!kv.first.IsScalar()) fail(path_.empty() ? "(top level)" : path_, "a key must be a plain name", kv.first);
      const std::string k = kv.first.Scalar();
      if (!known_.count(k)) {
        std::vector<std::string> names(known_.begin(), known_.end());
        fail(field(k), fmt::format("unknown key (known here: {})", fmt::join(names, ", ")), kv.first);
      }
    }
  }
  const YAML::Node& node() const { return n_; }

 private:
  YAML::Node n_;
  std::string path_, file_;
  std::set<std::string> known_;
};

bool valid_ipv4(const std::string& a) {
  in_addr x{};
  return inet_pton(AF_INET, a.c_str(), &x) == 1;
}

}  // namespace

const std::vector<std::string>& known_services() {
  static const std::vector<std::string> s{"numsub", "controller", "plant", "recorder", "monitor"};
  return s;
}

const Host& Deployment::host_of(const std::string& service) const {
  for (const Host& h : hosts)
    if (std::find(h.services.begin(), h.services.end(), service) != h.services.end()) return h;
  throw ConfigError(fmt::format("{}: no host runs the service '{}' (add it to one host's services)", file.string(), service));
}

const Host& Deployment::supervisor_host() const {
  for (const Host& h : hosts)
    if (h.name == supervisor) return h;
  throw ConfigError(fmt::format("{}: deployment.supervisor: '{}' is not a host", file.string(), supervisor));
}

Deployment load_deployment(const std::filesystem::path& file) {
  const std::string fname = file.string();
  std::ifstream in(file);
  if (!in) throw ConfigError(fmt::format("{}: cannot open hosts file", fname));
  YAML::Node root;
  try {
    root = YAML::Load(in);
  } catch (const YAML::Exception& e) {
    throw ConfigError(fmt::format("{}:{}: malformed YAML: {}", fname, e.mark.line + 1, e.msg));
  }
  if (!root || !root.IsMap()) throw ConfigError(fmt::format("{}: a hosts file must be a YAML mapping", fname));
  Deployment d;
  d.file = std::filesystem::absolute(file);
  const std::filesystem::path base = d.file.parent_path();
  auto resolve = [&](const std::string& p) {
    const std::filesystem::path x(p);
    return x.is_absolute() ? x : (base / x).lexically_normal();
  };
  Map top(root, "", fname);
  top.only({"deployment", "hosts"});
  bool security_off = false;
  {
    Map m(top.get("deployment"), "deployment", fname);
    m.only({"name", "supervisor", "link_latency", "security", "security_dir"});
    d.name = m.text("name", "", true);
    d.supervisor = m.text("supervisor", "");
    if (const YAML::Node l = m.get("link_latency")) {
      if (!l.IsScalar()) m.fail(m.field("link_latency"), "must be a time such as '20 ms'", l);
      try {
        d.link_latency_s = parse_quantity(l.as<std::string>(), "time", m.field("link_latency"));
      } catch (const ConfigError& e) {
        m.fail(m.field("link_latency"), e.what(), l);
      }
      if (d.link_latency_s < 0.0 || d.link_latency_s > 10.0)
        m.fail(m.field("link_latency"), fmt::format("{:g} s is outside [0, 10] s", d.link_latency_s), l);
    }
    if (const std::string s = m.text("security_dir", ""); !s.empty()) d.security_dir = resolve(s);
    const std::string sec = m.text("security", "on");
    if (sec != "on" && sec != "off") m.fail(m.field("security"), fmt::format("'{}' is not on or off", sec), m.get("security"));
    security_off = sec == "off";
    if (security_off && !d.security_dir.empty())
      m.fail(m.field("security"), "is off, but security_dir is set: choose one", m.get("security"));
    m.finish();
  }
  const YAML::Node hosts = top.get("hosts");
  if (!hosts || !hosts.IsMap() || hosts.size() == 0)
    top.fail("hosts", "is required: a mapping of host names to {address, exec, dds, services}", hosts);
  std::map<std::string, std::string> placed;  // service -> host
  for (const auto& kv : hosts) {
    Host h;
    if (!kv.first.IsScalar()) top.fail("hosts", "a host's name must be a plain name, not a list or mapping", kv.first);
    h.name = kv.first.Scalar();
    const std::string path = "hosts." + h.name;
    if (h.name.empty() || h.name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_") !=
                              std::string::npos)
      top.fail(path, fmt::format("'{}' must be letters, digits, '-' or '_'", h.name), kv.first);
    Map m(kv.second, path, fname);
    m.only({"address", "exec", "dds", "remote_shell", "bin_dir", "run_dir", "manager", "services"});
    h.address = m.text("address", "");
    h.exec = m.words("exec");
    const std::string dds = m.text("dds", "wan");
    if (dds == "loopback" || dds == "lan" || dds == "wan") {
      h.dds = dds;
    } else {
      h.dds = "file";
      h.dds_file = resolve(dds);
      if (!std::filesystem::exists(h.dds_file))
        m.fail(m.field("dds"), fmt::format("'{}' is not loopback, lan or wan, and no such file exists", dds), m.get("dds"));
      // It is read whole for the host's profile: a device (/dev/zero) would never end.
      if (!std::filesystem::is_regular_file(h.dds_file))
        m.fail(m.field("dds"), fmt::format("'{}' is not a regular file (a Cyclone DDS XML file)", dds), m.get("dds"));
    }
    if ((h.dds == "lan" || h.dds == "wan")) {
      if (h.address.empty()) m.fail(m.field("address"), fmt::format("is required with dds: {}", h.dds), kv.second);
      if (!valid_ipv4(h.address))
        m.fail(m.field("address"), fmt::format("'{}' is not an IPv4 address", h.address), m.get("address"));
    }
    if (const YAML::Node r = m.get("remote_shell")) {
      if (!r.IsScalar()) m.fail(m.field("remote_shell"), "must be true or false, not a list or mapping", r);
      try {
        h.remote_shell = r.as<bool>();
      } catch (const YAML::Exception&) {
        m.fail(m.field("remote_shell"), fmt::format("'{}' is not true or false", r.Scalar()), r);
      }
    } else {
      // ssh runs its command line through the remote user's shell.
      h.remote_shell = !h.exec.empty() && std::filesystem::path(h.exec.front()).filename() == "ssh";
    }
    if (const std::string b = m.text("bin_dir", ""); !b.empty()) h.bin_dir = b;  // a path on that host
    if (const std::string r = m.text("run_dir", ""); !r.empty()) h.run_dir = r;
    h.manager = m.text("manager", "shell");
    if (h.manager != "shell" && h.manager != "systemd")
      m.fail(m.field("manager"), fmt::format("'{}' is not shell or systemd", h.manager), m.get("manager"));
    const YAML::Node s = m.get("services");
    if (s && !s.IsSequence()) m.fail(m.field("services"), "must be a list such as [controller, plant]", s);
    if (s) {
      for (std::size_t i = 0; i < s.size(); ++i) {
        const std::string f = fmt::format("{}[{}]", m.field("services"), i);
        const std::string svc = s[i].IsScalar() ? s[i].as<std::string>() : "";
        if (std::find(known_services().begin(), known_services().end(), svc) == known_services().end())
          m.fail(f, fmt::format("'{}' is not a service (one of: {})", svc, fmt::join(known_services(), ", ")), s[i]);
        if (auto it = placed.find(svc); it != placed.end())
          m.fail(f, fmt::format("'{}' is already placed on host '{}'", svc, it->second), s[i]);
        placed[svc] = h.name;
        h.services.push_back(svc);
      }
    }
    m.finish();
    d.hosts.push_back(std::move(h));
  }
  top.finish();
  // Across a network, DDS Security is on unless the file says otherwise:
  // an unsecured plant moves for anyone who joins the domain.
  const bool networked = std::any_of(d.hosts.begin(), d.hosts.end(),
                                     [](const Host& h) { return h.dds == "lan" || h.dds == "wan"; });
  if (networked && d.security_dir.empty() && !security_off) {
    throw ConfigError(fmt::format(
        "{}: deployment.security_dir: is required when hosts talk over lan or wan (DDS Security is on by default "
        "across hosts: make the certificates with scripts/make_security.sh DIR), or set deployment.security: off",
        fname));
  }
  if (d.supervisor.empty()) {
    // The launcher runs on the host that needs no prefix, when there is one.
    for (const Host& h : d.hosts)
      if (h.exec.empty()) d.supervisor = h.name;
    if (d.supervisor.empty())
      throw ConfigError(fmt::format("{}: deployment.supervisor: is required when every host has an exec prefix "
                                    "(name the host this command runs on)", fname));
  }
  (void)d.supervisor_host();
  return d;
}

std::string dds_config_xml(const Deployment& d, const Host& h) {
  if (h.dds == "loopback") return qos::loopback_config();
  if (h.dds == "file") {
    std::ifstream in(h.dds_file);
    if (!in) throw ConfigError(fmt::format("{}: hosts.{}.dds: cannot read '{}'", d.file.string(), h.name, h.dds_file.string()));
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  // A larger socket buffer: a reliable burst (history replay at a late match)
  // otherwise overflows Cyclone's default and is repaired slowly.
  const std::string buffers = R"(<Internal><SocketReceiveBufferSize min="8MB"/></Internal>)";
  if (h.dds == "lan") {
    return fmt::format(R"(<CycloneDDS><Domain id="any">
  <General><Interfaces><NetworkInterface address="{}"/></Interfaces>
    <AllowMulticast>true</AllowMulticast></General>
  {}
</Domain></CycloneDDS>)",
                       h.address, buffers);
  }
  // WAN: routers drop multicast, so discovery goes to every host by unicast;
  // participant indices make the ports predictable for the peers.
  std::string peers;
  for (const Host& o : d.hosts) {
    if (o.dds == "wan" || o.dds == "lan") peers += fmt::format(R"(<Peer Address="{}"/>)", o.address);
  }
  return fmt::format(R"(<CycloneDDS><Domain id="any">
  <General><Interfaces><NetworkInterface address="{}"/></Interfaces>
    <AllowMulticast>false</AllowMulticast></General>
  <Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
    <Peers>{}</Peers></Discovery>
  {}
</Domain></CycloneDDS>)",
                     h.address, peers, buffers);
}

std::string shell_quote(const std::string& arg) {
  std::string out = "'";
  for (char c : arg) {
    if (c == '\'') out += "'\\''";
    else out += c;
  }
  return out + "'";
}

}  // namespace marths::launcher
