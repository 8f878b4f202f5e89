// Hosts files: placement, DDS profiles, and errors that name the file, the
// field and the value.
#include "services/marths/hosts.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <fstream>

namespace marths::launcher {
namespace {

class TempHosts {
 public:
  explicit TempHosts(const std::string& text) {
    path_ = std::filesystem::temp_directory_path() / ("marths_hosts_" + std::to_string(getpid()) + ".yaml");
    std::ofstream(path_) << text;
  }
  ~TempHosts() { std::filesystem::remove(path_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

std::string error_of(const std::string& text) {
  TempHosts h(text);
  try {
    load_deployment(h.path());
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

const std::string kThree = R"(deployment: {name: t, supervisor: ops, link_latency: 20 ms, security_dir: /etc/marths/security}
hosts:
  site: {address: 10.0.0.1, exec: ssh -o BatchMode=yes site1, dds: wan, services: [numsub]}
  lab: {address: 10.0.0.2, exec: [ip, netns, exec, lab], dds: lan, services: [controller, plant]}
  ops: {address: 10.0.0.3, dds: wan, services: [recorder]}
)";

TEST(HostsFile, PlacesServicesAndBuildsProfiles) {
  TempHosts f(kThree);
  const Deployment d = load_deployment(f.path());
  EXPECT_EQ(d.host_of("numsub").name, "site");
  EXPECT_EQ(d.host_of("plant").name, "lab");
  EXPECT_DOUBLE_EQ(d.link_latency_s, 0.020);
  EXPECT_EQ(d.security_dir, "/etc/marths/security");
  EXPECT_TRUE(d.host_of("numsub").remote_shell);   // ssh: the command line is quoted
  EXPECT_FALSE(d.host_of("plant").remote_shell);
  EXPECT_EQ(d.host_of("plant").exec, (std::vector<std::string>{"ip", "netns", "exec", "lab"}));
  const std::string wan = dds_config_xml(d, d.host_of("numsub"));
  EXPECT_NE(wan.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos) << wan;
  for (const char* a : {"10.0.0.1", "10.0.0.2", "10.0.0.3"})
    EXPECT_NE(wan.find(std::string("<Peer Address=\"") + a + "\"/>"), std::string::npos) << wan;
  const std::string lan = dds_config_xml(d, d.host_of("plant"));
  EXPECT_NE(lan.find("<AllowMulticast>true</AllowMulticast>"), std::string::npos) << lan;
  EXPECT_NE(lan.find("10.0.0.2"), std::string::npos) << lan;
  EXPECT_THROW((void)d.host_of("monitor"), ConfigError);
}

TEST(HostsFile, ErrorsNameFileFieldAndValue) {
  auto expect = [](const std::string& text, std::initializer_list<const char*> parts) {
    const std::string e = error_of(text);
    EXPECT_NE(e.find("marths_hosts_"), std::string::npos) << e;  // the file
    for (const char* p : parts) EXPECT_NE(e.find(p), std::string::npos) << "missing '" << p << "' in: " << e;
  };
  expect("deployment: {name: t}\nhosts:\n  a: {address: 10.0.0.300, services: [numsub]}\n",
         {"hosts.a.address", "10.0.0.300", "IPv4"});
  expect("deployment: {name: t}\nhosts:\n  a: {address: 10.0.0.1, services: [numsub, cntroller]}\n",
         {"hosts.a.services[1]", "cntroller", "not a service"});
  expect("deployment: {name: t}\nhosts:\n  a: {address: 10.0.0.1, services: [numsub]}\n"
         "  b: {address: 10.0.0.2, services: [numsub]}\n",
         {"hosts.b.services[0]", "already placed on host 'a'"});
  expect("deployment: {name: t}\nhosts:\n  a: {address: 10.0.0.1, dds: wam}\n", {"hosts.a.dds", "wam"});
  expect("deployment: {name: t}\nhosts:\n  a: {adress: 10.0.0.1}\n", {"hosts.a.adress", "unknown key"});
  expect("deployment: {name: t, link_latency: 20 kg}\nhosts:\n  a: {dds: loopback}\n",
         {"deployment.link_latency", "kg"});
  expect("deployment: {name: t, supervisor: nowhere}\nhosts:\n  a: {dds: loopback}\n",
         {"deployment.supervisor", "nowhere"});
  expect("deployment: {name: t}\nhosts:\n  a: {exec: ssh a, dds: loopback}\n", {"deployment.supervisor", "required"});
  expect("deployment: {name: t}\nhosts:\n  a: {address: 10.0.0.1, manager: upstart}\n", {"hosts.a.manager", "upstart"});
  expect("deployment: {name: t}\nhosts: [a, b]\n", {"hosts"});
  // DDS Security is on by default across hosts: off only when said so.
  expect("deployment: {name: t}\nhosts:\n  a: {address: 10.0.0.1, dds: wan, services: [numsub]}\n",
         {"deployment.security_dir", "required", "make_security.sh", "security: off"});
  expect("deployment: {name: t, security: maybe}\nhosts:\n  a: {dds: loopback}\n", {"deployment.security", "maybe"});
  expect("deployment: {name: t, security: off, security_dir: /x}\nhosts:\n  a: {dds: loopback}\n",
         {"deployment.security", "choose one"});
  EXPECT_EQ(error_of("deployment: {name: t, security: off}\nhosts:\n  a: {address: 10.0.0.1, dds: wan}\n"), "");
  EXPECT_EQ(error_of("deployment: {name: t}\nhosts:\n  a: {dds: loopback}\n"), "");  // one machine: off
}

TEST(HostsFile, ShellQuoting) {
  EXPECT_EQ(shell_quote("a b"), "'a b'");
  EXPECT_EQ(shell_quote("it's"), "'it'\\''s'");
}

}  // namespace
}  // namespace marths::launcher
