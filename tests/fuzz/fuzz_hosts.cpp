// Hosts files (services/marths/hosts): marths run --hosts and marths deploy.
// Handled: a deployment whose hosts, services and supervisor are consistent
// and whose every host has a DDS configuration, or ConfigError naming the
// file.
#include <algorithm>

#include "services/marths/hosts.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  static const bool fixtures = [] {
    std::filesystem::copy_file(std::filesystem::path(MARTHS_SOURCE_DIR) / "deploy/dds/wan.xml",
                               fuzz::work_dir() / "site.xml", std::filesystem::copy_options::skip_existing);
    return true;
  }();
  (void)fixtures;
  const std::filesystem::path file = fuzz::write_input("hosts.yaml", data, size);
  launcher::Deployment d;
  try {
    d = launcher::load_deployment(file);
  } catch (const ConfigError& e) {
    fuzz::require_names(e, file);
    return 0;
  }
  fuzz::require(!d.hosts.empty(), "no hosts accepted");
  fuzz::require(std::isfinite(d.link_latency_s) && d.link_latency_s >= 0.0 && d.link_latency_s <= 10.0,
                "deployment.link_latency");
  (void)d.supervisor_host();
  for (const launcher::Host& h : d.hosts) {
    fuzz::require(!h.name.empty(), "an empty host name");
    for (const std::string& s : h.services) {
      const auto& known = launcher::known_services();
      fuzz::require(std::find(known.begin(), known.end(), s) != known.end(), "unknown service " + s);
      fuzz::require(&d.host_of(s) == &h || d.host_of(s).name != h.name, "service placed twice");
    }
    try {
      (void)launcher::dds_config_xml(d, h);
    } catch (const ConfigError& e) {
      fuzz::require_names(e, file);
    }
  }
  return 0;
}
