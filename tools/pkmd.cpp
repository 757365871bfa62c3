// SPDX-License-Identifier: Apache-2.0
// pkmd: the hexapod's real-time motion-control daemon (see README.md; pkmctl talks to it).
#include <CLI/CLI.hpp>

#include "pkmd/daemon/daemon.hpp"
#include "tool_support.hpp"

int main(int argc, char** argv) {
  pkmd::daemon::DaemonOptions o;
  bool check = false, json = false;
  CLI::App app{
      "pkmd: 2 kHz motion control of a 6-DOF hexapod with linear direct drives over CANopen (CiA 402).\n"
      "Loads and validates the config, sets up real time, brings the drives up, runs the loop; controlled\n"
      "stop on SIGTERM/SIGINT, gain reload on SIGHUP. Control it with pkmctl.\n"
      "Exit codes: 0 clean stop, 2 invalid config, 3 real-time set-up refused, 4 buses/drives could not\n"
      "be brought up, 5 CAN bus budget exceeded, 1 a bad command line or other errors."};
  app.add_option("--config", o.config_path, "config YAML")->capture_default_str();
  app.add_option("--overlay", o.overlay_path,
                 "identified.yaml (pkm-identify estimate) whose machine.bodies and controller.friction_estimate "
                 "override the config's; re-read at every reload");
  app.add_flag("--check", check, "validate the config, print the CAN bus budget per bus, exit");
  app.add_flag("--json", json, "with --check: JSON output");
  app.add_flag("--require-rt", o.require_rt, "refuse to start unless every real-time set-up step succeeds");
  app.add_option("--socket", o.socket_path,
                 "control socket (default $RUNTIME_DIRECTORY/pkmd.sock or /run/pkmd/pkmd.sock)");
  app.add_option("--socket-group", o.socket_group, "group allowed to use the socket besides root and pkmd's user");
  app.add_option(
      "--record-dir", o.record_dirs,
      "directory recordings may be created in, repeatable (default $LOGS_DIRECTORY, else the working directory)");
  app.add_option("--rt-priority", o.rt_priority, "SCHED_FIFO priority of the RT thread")
      ->check(CLI::Range(1, 99))
      ->capture_default_str();
  app.add_option("--rt-cpu", o.rt_cpu, "CPU to pin the RT thread to (-1: none)")->capture_default_str();
  app.add_option(
         "--receive-deadline-us", o.receive_deadline_us,
         "TPDO collection window after SYNC [us], overrides supervision.receive_deadline (20 us .. 90 % of the period)")
      ->check(pkmd::tools::finite_in(20.0, 1e6, "us"));
  // Checked here: spdlog reads any word it does not know as "off", so a typo would silence
  // the fault and shutdown lines.
  app.add_option("--log-level", o.log_level, "trace|debug|info|warn|error|critical|off")
      ->check(CLI::Validator(
          [](const std::string& v) -> std::string {
            for (const char* l : {"trace", "debug", "info", "warn", "error", "critical", "off"})
              if (v == l) return {};
            return "unknown level '" + v + "'; one of: trace, debug, info, warn, error, critical, off";
          },
          "LEVEL"))
      ->capture_default_str();
  if (auto rc = pkmd::tools::parse_command_line(app, argc, argv)) return *rc;
  if (check) return pkmd::daemon::check_config(o.config_path, json, o.overlay_path);
  return pkmd::daemon::run_daemon(o);
}
