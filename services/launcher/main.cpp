// marths: the operator's command. Subcommands:
//   marths run TEST.yaml --out DIR [--mode realtime|lockstep] [--set key=value ...]
//   marths ctl start|hold|resume|abort --test TEST.yaml
//   marths monitor --test TEST.yaml | --domain N --partition NAME [--json] [--fail-on-miss] [--duration S]
//   marths report DIR
#include <algorithm>
#include <iostream>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/config.hpp"
#include "services/launcher/calibrate_cmd.hpp"
#include "services/launcher/ctl.hpp"
#include "services/launcher/kinematics_cmd.hpp"
#include "services/launcher/monitor.hpp"
#include "services/launcher/report.hpp"
#include "services/launcher/run.hpp"

int main(int argc, char** argv) {
  CLI::App app{"marths: multi-axial real-time hybrid simulation over Cyclone DDS"};
  app.require_subcommand(1);

  marths::launcher::RunOptions run;
  CLI::App* run_cmd = app.add_subcommand("run", "run a test: start the services on this host, record, summarise");
  run_cmd->add_option("test", run.test, "test definition (YAML)")->required()->check(CLI::ExistingFile);
  run_cmd->add_option("--out", run.out, "output folder (summary.json, timeseries.csv, record.mat, logs)")->required();
  run_cmd->add_option("--mode", run.mode, "realtime | lockstep")->check(CLI::IsMember({"realtime", "lockstep"}));
  run_cmd->add_option("--set", run.sets, "override a test field: key.path=value (repeatable)");
  run_cmd->add_option("--dds-config", run.dds_config,
                      "auto (CYCLONEDDS_URI if set, else loopback) | loopback | env | PATH.xml");
  run_cmd->add_flag("!--no-progress", run.progress, "do not print progress lines");
  run_cmd->add_flag("!--no-recorder", run.recorder, "do not start marths-recorder (no record.mat)");

  marths::launcher::CtlOptions ctl;
  CLI::App* ctl_cmd = app.add_subcommand("ctl", "send TestControl to services started by hand");
  ctl_cmd->add_option("command", ctl.command, "start | hold | resume | abort")
      ->required()
      ->check(CLI::IsMember({"start", "hold", "resume", "abort"}));
  ctl_cmd->add_option("--test", ctl.test, "test definition (YAML), the same the services loaded")->required();
  ctl_cmd->add_option("--set", ctl.sets, "the same --set the services were given");
  ctl_cmd->add_option("--dds-config", ctl.dds_config, "as for the services");
  ctl_cmd->add_option("--wait", ctl.wait_s, "start: seconds to wait for every service to be READY");

  marths::launcher::MonitorOptions mon;
  CLI::App* mon_cmd = app.add_subcommand("monitor", "live view of a test's services and topics (deadline misses, rates, latency)");
  mon_cmd->add_option("--test", mon.test, "test definition (YAML): its domain and name (the partition)");
  mon_cmd->add_option("--set", mon.sets, "the same --set the test was run with");
  mon_cmd->add_option("--domain", mon.domain, "DDS domain id (instead of --test)");
  mon_cmd->add_option("--partition", mon.partition, "the test's name, its DDS partition (instead of --test)");
  mon_cmd->add_option("--dds-config", mon.dds_config, "as for the services");
  mon_cmd->add_flag("--json", mon.json, "one JSON object per refresh, one per line");
  mon_cmd->add_flag("--fail-on-miss", mon.fail_on_miss, "exit with code 3 at the first deadline miss");
  mon_cmd->add_option("--duration", mon.duration_s, "stop after this many seconds (default: until Ctrl-C)");
  mon_cmd->add_option("--rate", mon.refresh_hz, "refreshes per second (default 2)");

  marths::launcher::ReportOptions rep;
  CLI::App* rep_cmd = app.add_subcommand("report", "plots and report.md from a run's record (python3, numpy, matplotlib, h5py)");
  rep_cmd->add_option("dir", rep.dir, "the run's --out folder")->required();
  rep_cmd->add_option("--python", rep.python, "python interpreter (default /usr/bin/python3)");

  marths::launcher::KinematicsOptions kin;
  CLI::App* kin_cmd = app.add_subcommand("kinematics", "LBCB transforms for checking a set-up (SI: m, rad)");
  kin_cmd->require_subcommand(1);
  std::vector<double> kin_values;
  CLI::App* ik_cmd = kin_cmd->add_subcommand("ik", "pose X Y Z RX RY RZ -> six actuator strokes and string-pot readings");
  CLI::App* fk_cmd = kin_cmd->add_subcommand("fk", "six readings S1..S6 (X1 X2 Y1 Z1 Z2 Z3) -> pose");
  for (CLI::App* c : {ik_cmd, fk_cmd}) {
    c->add_option("values", kin_values, "six numbers, SI")->required()->expected(6);
    c->add_option("--pins", kin.pins, "pin file (inches); default: the 1/5-scale LBCB");
    c->add_option("--string-pot-offset", kin.string_pot_offset, "string-pot anchor distance, m");
    c->add_flag("--json", kin.json, "print one JSON object");
  }
  fk_cmd->add_option("--sensors", kin.sensors, "readings are: actuators | string-pots")
      ->check(CLI::IsMember({"actuators", "string-pots"}));

  marths::launcher::CalibrateOptions cal;
  CLI::App* cal_cmd = app.add_subcommand("calibrate", "quasi-static calibration of the (emulated) LBCB, paper 3.3 ii");
  cal_cmd->add_option("test", cal.test, "test definition (YAML), plant.model lbcb")->required()->check(CLI::ExistingFile);
  cal_cmd->add_option("--out", cal.out, "output folder (calibration.yaml, summary.json)")->required();
  cal_cmd->add_option("--set", cal.sets, "override a test field: key.path=value (repeatable)");
  cal_cmd->add_option("--poses", cal.fit_poses, "poses of the fitting pattern");
  cal_cmd->add_option("--validation-poses", cal.validation_poses, "poses of the validation pattern");

  CLI11_PARSE(app, argc, argv);
  try {
    if (*run_cmd) return marths::launcher::run(run);
    if (*ctl_cmd) return marths::launcher::ctl(ctl);
    if (*mon_cmd) return marths::launcher::monitor(mon);
    if (*rep_cmd) return marths::launcher::report(rep);
    if (*cal_cmd) return marths::launcher::calibrate(cal);
    if (*kin_cmd) {
      kin.direction = *ik_cmd ? "ik" : "fk";
      std::copy(kin_values.begin(), kin_values.end(), kin.values.begin());
      return marths::launcher::kinematics(kin);
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "marths: error: {}\n", e.what());
    return 2;
  }
  return 0;
}
