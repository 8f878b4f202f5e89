// marths: the operator's command. Subcommands:
//   marths run TEST.yaml --out DIR [--mode realtime|lockstep] [--set key=value ...]
//   marths ctl start|abort --test TEST.yaml
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/config.hpp"
#include "services/launcher/ctl.hpp"
#include "services/launcher/run.hpp"

int main(int argc, char** argv) {
  CLI::App app{"marths: multi-axial real-time hybrid simulation over Cyclone DDS"};
  app.require_subcommand(1);

  marths::launcher::RunOptions run;
  CLI::App* run_cmd = app.add_subcommand("run", "run a test: start the services on this host, record, summarise");
  run_cmd->add_option("test", run.test, "test definition (YAML)")->required()->check(CLI::ExistingFile);
  run_cmd->add_option("--out", run.out, "output folder (summary.json, timeseries.csv, logs)")->required();
  run_cmd->add_option("--mode", run.mode, "realtime | lockstep")->check(CLI::IsMember({"realtime", "lockstep"}));
  run_cmd->add_option("--set", run.sets, "override a test field: key.path=value (repeatable)");
  run_cmd->add_option("--dds-config", run.dds_config,
                      "auto (CYCLONEDDS_URI if set, else loopback) | loopback | env | PATH.xml");
  run_cmd->add_flag("!--no-progress", run.progress, "do not print progress lines");

  marths::launcher::CtlOptions ctl;
  CLI::App* ctl_cmd = app.add_subcommand("ctl", "send TestControl to services started by hand");
  ctl_cmd->add_option("command", ctl.command, "start | abort")->required()->check(CLI::IsMember({"start", "abort"}));
  ctl_cmd->add_option("--test", ctl.test, "test definition (YAML), the same the services loaded")->required();
  ctl_cmd->add_option("--set", ctl.sets, "the same --set the services were given");
  ctl_cmd->add_option("--dds-config", ctl.dds_config, "as for the services");
  ctl_cmd->add_option("--wait", ctl.wait_s, "start: seconds to wait for every service to be READY");

  CLI11_PARSE(app, argc, argv);
  try {
    if (*run_cmd) return marths::launcher::run(run);
    if (*ctl_cmd) return marths::launcher::ctl(ctl);
  } catch (const std::exception& e) {
    fmt::print(stderr, "marths: error: {}\n", e.what());
    return 2;
  }
  return 0;
}
