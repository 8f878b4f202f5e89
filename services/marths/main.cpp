// marths: the operator's command. Subcommands:
//   marths run TEST.yaml --out DIR [--mode realtime|lockstep] [--set key=value ...] [--hosts HOSTS.yaml]
//   marths simulate TEST.yaml --out DIR [--set key=value ...]
//   marths deploy up|down|status HOSTS.yaml [--test TEST.yaml]
//   marths ctl start|hold|resume|abort --test TEST.yaml
//   marths ctl get --test TEST.yaml;  marths ctl set NAME VALUE --test TEST.yaml
//   marths dashboard --test TEST.yaml [--port 8080] [--bind 127.0.0.1]
//   marths monitor --test TEST.yaml | --domain N --partition NAME [--json] [--fail-on-miss] [--duration S] [--follow]
//   marths report DIR
//   marths sysid TEST.yaml --out DIR
//   marths design MODEL --out CONTROLLER
#include <algorithm>
#include <iostream>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/config.hpp"
#include "services/marths/calibrate_cmd.hpp"
#include "services/marths/ctl.hpp"
#include "services/marths/dashboard.hpp"
#include "services/marths/deploy_cmd.hpp"
#include "services/marths/design_cmd.hpp"
#include "services/marths/kinematics_cmd.hpp"
#include "services/marths/monitor.hpp"
#include "services/marths/report.hpp"
#include "services/marths/run.hpp"
#include "services/marths/simulate.hpp"
#include "services/marths/sysid_cmd.hpp"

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
  run_cmd->add_option("--security", run.security, "DDS Security on: the certificates of scripts/make_security.sh DIR");
  run_cmd->add_flag("!--no-recorder", run.recorder, "do not start marths-recorder (no record.mat)");
  run_cmd->add_option("--dashboard", run.dashboard_port, "also serve the operator station (marths dashboard) on this port, 127.0.0.1")
      ->expected(0, 1)
      ->default_str("8080");
  run_cmd->add_option("--hosts", run.hosts, "hosts file (YAML): each service on its host, with its DDS profile")
      ->check(CLI::ExistingFile);

  marths::launcher::SimulateOptions sim;
  CLI::App* sim_cmd = app.add_subcommand(
      "simulate", "a test in one process, without DDS: the lockstep run's record, at the blocks' own speed (studies)");
  sim_cmd->add_option("test", sim.test, "test definition (YAML)")->required()->check(CLI::ExistingFile);
  sim_cmd->add_option("--out", sim.out, "output folder (summary.json, timeseries.csv, test.yaml)")->required();
  sim_cmd->add_option("--set", sim.sets, "override a test field: key.path=value (repeatable)");

  marths::launcher::DeployOptions dep;
  CLI::App* dep_cmd = app.add_subcommand("deploy", "start, stop or query the services of a hosts file on their hosts");
  dep_cmd->add_option("action", dep.action, "up | down | status | start | abort")
      ->required()
      ->check(CLI::IsMember({"up", "down", "status", "start", "abort"}));
  dep_cmd->add_option("hosts", dep.hosts, "hosts file (YAML)")->required()->check(CLI::ExistingFile);
  dep_cmd->add_option("--test", dep.test, "up, status: the test definition (YAML) the services load");
  dep_cmd->add_option("--mode", dep.mode, "up: realtime | lockstep")->check(CLI::IsMember({"realtime", "lockstep"}));
  dep_cmd->add_option("--set", dep.sets, "up, status: override a test field (the same on every host)");
  dep_cmd->add_option("--wait", dep.wait_s, "status: seconds to listen for ServiceStatus (0: only ask the hosts); start: to wait for READY");

  marths::launcher::CtlOptions ctl;
  CLI::App* ctl_cmd = app.add_subcommand("ctl", "send TestControl to services started by hand");
  ctl_cmd->add_option("command", ctl.command, "start | hold | resume | abort | get | set")
      ->required()
      ->check(CLI::IsMember({"start", "hold", "resume", "abort", "get", "set"}));
  ctl_cmd->add_option("args", ctl.args, "set: NAME VALUE (SI, or on/off)");
  ctl_cmd->add_option("--test", ctl.test, "test definition (YAML), the same the services loaded")->required();
  ctl_cmd->add_option("--set", ctl.sets, "the same --set the services were given");
  ctl_cmd->add_option("--dds-config", ctl.dds_config, "as for the services");
  ctl_cmd->add_option("--wait", ctl.wait_s, "start: seconds to wait for every service to be READY");
  ctl_cmd->add_option("--security", ctl.security, "DDS Security folder (scripts/make_security.sh), as the services");

  marths::launcher::DashboardOptions dash;
  CLI::App* dash_cmd = app.add_subcommand("dashboard", "the operator station: a live web page of a test, with hold, resume, abort and its parameters");
  dash_cmd->add_option("--test", dash.test, "test definition (YAML), the same the services loaded")->required();
  dash_cmd->add_option("--set", dash.sets, "the same --set the services were given");
  dash_cmd->add_option("--port", dash.port, "TCP port of the page (0: any free one, printed)")->check(CLI::Range(0, 65535));
  dash_cmd->add_option("--bind", dash.bind, "address to listen on (not 127.0.0.1: a token is needed, printed at the start)");
  dash_cmd->add_option("--dds-config", dash.dds_config, "as for the services");
  dash_cmd->add_option("--security", dash.security, "DDS Security folder (scripts/make_security.sh), as the services");
  dash_cmd->add_option("--identity", dash.identity, "with --security: the identity whose permissions apply (launcher: commands allowed; monitor: read only)");
  dash_cmd->add_option("--duration", dash.duration_s, "stop after this many seconds (default: until Ctrl-C)");

  marths::launcher::MonitorOptions mon;
  CLI::App* mon_cmd = app.add_subcommand("monitor", "live view of a test's services and topics (deadline misses, rates, latency)");
  mon_cmd->add_option("--test", mon.test, "test definition (YAML): its domain and name (the partition)");
  mon_cmd->add_option("--set", mon.sets, "the same --set the test was run with");
  mon_cmd->add_option("--domain", mon.domain, "DDS domain id (instead of --test)");
  mon_cmd->add_option("--partition", mon.partition, "the test's name, its DDS partition (instead of --test)");
  mon_cmd->add_option("--dds-config", mon.dds_config, "as for the services");
  mon_cmd->add_option("--security", mon.security, "DDS Security folder (scripts/make_security.sh), as the services");
  mon_cmd->add_flag("--json", mon.json, "one JSON object per refresh, one per line");
  mon_cmd->add_flag("--fail-on-miss", mon.fail_on_miss, "exit with code 3 at the first deadline miss");
  mon_cmd->add_option("--duration", mon.duration_s, "stop after this many seconds (default: when the test has ended)");
  mon_cmd->add_flag("--follow", mon.follow, "keep watching after the test has ended, until Ctrl-C or --duration");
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
  CLI::App* cal_cmd = app.add_subcommand("calibrate", "quasi-static calibration of the LBCB over the loop, paper 3.3 ii");
  cal_cmd->add_option("test", cal.test, "test definition (YAML), plant.model lbcb")->required()->check(CLI::ExistingFile);
  cal_cmd->add_option("--out", cal.out, "output folder (calibration.yaml, summary.json)")->required();
  cal_cmd->add_option("--set", cal.sets, "override a test field: key.path=value (repeatable)");
  cal_cmd->add_option("--poses", cal.fit_poses, "poses of the fitting pattern (calibration.fit_poses)");
  cal_cmd->add_option("--validation-poses", cal.validation_poses, "poses of the validation pattern (calibration.validation_poses)");
  cal_cmd->add_option("--seed", cal.seed, "seed of the fitting poses (calibration.seed; validation: seed + 1)");
  cal_cmd->add_option("--instrument-log", cal.instrument_log,
                      "the reference instrument's log (csv) of the fitting pass: published by marths-instrument as "
                      "the pass runs, or with --refit matched to its record offline")
      ->check(CLI::ExistingFile);
  cal_cmd->add_option("--validation-log", cal.validation_log,
                      "the instrument's log of the validation pass (with --instrument-log)")
      ->check(CLI::ExistingFile);
  cal_cmd->add_flag("--refit", cal.refit,
                    "fit (and validate) offline from DIR/fit (and DIR/validation), without running the loop; with "
                    "--instrument-log (--validation-log) the logs' rows are matched to the records by time");
  cal_cmd->add_option("--pass", cal.pass,
                      "run only this pass (fit | validation) through the loop with no instrument on DDS and keep "
                      "its record in DIR/PASS, for a rig whose instrument logs the poses meanwhile")
      ->check(CLI::IsMember({"fit", "validation"}));
  cal_cmd->add_option("--dds-config", cal.dds_config, "as for run");
  cal_cmd->add_flag("!--no-progress", cal.progress, "do not print the runs' progress lines");

  marths::launcher::SysidOptions sid;
  CLI::App* sid_cmd = app.add_subcommand("sysid", "system identification (paper 3.3 iii): 6x6 H(f), fitted MIMO model, Bode plots");
  sid_cmd->add_option("test", sid.test, "test definition (YAML), with an optional sysid: section")->required()->check(CLI::ExistingFile);
  sid_cmd->add_option("--out", sid.out, "output folder (model.json, frf.json, summary.json, PNGs, run/)")->required();
  sid_cmd->add_option("--set", sid.sets, "override a test field: key.path=value (repeatable), e.g. sysid.duration=30");
  sid_cmd->add_option("--dds-config", sid.dds_config, "as for run");
  sid_cmd->add_flag("!--no-progress", sid.progress, "do not print the run's progress lines");
  sid_cmd->add_flag("!--no-recorder", sid.recorder, "do not start marths-recorder (no run/record.mat)");
  sid_cmd->add_flag("!--no-plots", sid.plots, "do not draw the Bode plots");
  sid_cmd->add_flag("--refit", sid.refit, "estimate and fit again from DIR/run/timeseries.csv (same test and --set), without running the loop");

  marths::launcher::DesignOptions des;
  CLI::App* des_cmd = app.add_subcommand("design", "compensator design (paper 3.3 iv): feedforward inverse of marths sysid's model");
  des_cmd->add_option("model", des.model, "marths sysid's model.json")->required()->check(CLI::ExistingFile);
  des_cmd->add_option("--out", des.out, "the controller file (JSON) for controller.model")->required();
  des_cmd->add_option("--order", des.order, "highest target derivative used (0..3)")->check(CLI::Range(0, 3));
  des_cmd->add_option("--band", des.band_hz, "fit the inverse over 0..BAND Hz")->check(CLI::Range(0.1, 100.0));
  des_cmd->add_option("--weights", des.weights, "YAML with an lqg section: design the LQG/LTR feedback too (controller.compensation=ff+fb)")->check(CLI::ExistingFile);
  des_cmd->add_option("--check", des.check, "with --weights: the loop on the emulator's linearised equations of this test definition (plant.model lbcb)")->check(CLI::ExistingFile);
  des_cmd->add_option("--check-set", des.check_sets, "KEY=VALUE for the --check test definition (as run --set)");
  des_cmd->add_option("--control-rate", des.control_rate_hz, "the feedback's rate, Hz (default: the model's fit.control_rate_hz)")->check(CLI::Range(1.0, 1e6));

  CLI11_PARSE(app, argc, argv);
  try {
    if (*run_cmd) return marths::launcher::run(run);
    if (*sim_cmd) return marths::launcher::simulate(sim);
    if (*dep_cmd) return marths::launcher::deploy(dep);
    if (*ctl_cmd) return marths::launcher::ctl(ctl);
    if (*dash_cmd) return marths::launcher::dashboard(dash);
    if (*mon_cmd) return marths::launcher::monitor(mon);
    if (*rep_cmd) return marths::launcher::report(rep);
    if (*cal_cmd) return marths::launcher::calibrate(cal);
    if (*sid_cmd) return marths::launcher::sysid(sid);
    if (*des_cmd) return marths::launcher::design(des);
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
