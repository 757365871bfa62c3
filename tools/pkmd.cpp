// SPDX-License-Identifier: Apache-2.0
// pkmd: the hexapod's real-time motion-control daemon (see README.md; pkmctl talks to it).
#include <sched.h>
#include <sys/un.h>

#include <CLI/CLI.hpp>
#include <cstdio>

#include "default_paths.hpp"
#include "pkmd/daemon/command_line.hpp"
#include "pkmd/daemon/daemon.hpp"
#include "pkmd/exit_codes.hpp"
#include "tool_support.hpp"

namespace {

namespace ec = pkmd::exit_code;

int pkmd_main(int argc, char** argv) {
  pkmd::daemon::DaemonOptions o;
  o.version = pkmd::build_info::version_text();
  const pkmd::tools::DefaultFile default_config = pkmd::tools::default_config();
  o.config_path = default_config.path;
  bool check = false, json = false;
  CLI::App app{
      "pkmd: 2 kHz motion control of a 6-DOF hexapod with linear direct drives over CANopen (CiA 402).\n"
      "Loads and validates the config, sets up real time, brings the drives up, runs the loop; controlled\n"
      "stop on SIGTERM/SIGINT, gain reload on SIGHUP. Control it with pkmctl."};
  pkmd::tools::add_version_flag(app, "pkmd");
  pkmd::tools::set_footer(
      app, "",
      {{ec::ok, "clean stop (SIGTERM/SIGINT: the controlled stop done); --check: the config passes"},
       {ec::failed, "another error (logged)"},
       {ec::usage,
        "usage: an unknown option, a bad option value (an empty --socket, --receive-deadline-us beyond the "
        "period, an unknown --socket-group); --check refuses them alike"},
       {ec::no_input, "the config (or the overlay) does not exist or cannot be read"},
       {ec::unavailable, "buses or drives could not be brought up (systemd restarts it)"},
       {ec::software, "internal error"},
       {ec::cant_create, "the control socket or a --record-dir cannot be created (--check: the options given)"},
       {ec::no_permission,
        "real-time set-up refused (--require-rt, tried by --check too), or no permission on the socket's directory"},
       {ec::config, "invalid config (file, line and key logged), or the CAN bus budget exceeded"}});
  app.add_option("--config", o.config_path, "config YAML; default " + pkmd::tools::describe_default(default_config))
      ->check(pkmd::tools::a_path());
  app.add_option("--overlay", o.overlay_path,
                 "identified.yaml (pkm-identify estimate) whose machine.bodies and controller.friction_estimate "
                 "override the config's; re-read at every reload")
      ->check(pkmd::tools::a_path());
  app.add_flag("--check", check, "validate the config, print the CAN bus budget per bus, exit");
  app.add_flag("--json", json, "with --check: JSON output");
  app.add_flag("--require-rt", o.require_rt, "refuse to start unless every real-time set-up step succeeds");
  app.add_option("--socket", o.socket_path,
                 "control socket (default $RUNTIME_DIRECTORY/pkmd.sock or /run/pkmd/pkmd.sock)")
      ->check(pkmd::tools::a_path(sizeof(sockaddr_un{}.sun_path) - 1));
  app.add_option("--socket-group", o.socket_group, "group allowed to use the socket besides root and pkmd's user")
      ->check(pkmd::tools::a_name("group"));
  app.add_option(
         "--record-dir", o.record_dirs,
         "directory recordings may be created in, repeatable (default $LOGS_DIRECTORY, else the working directory)")
      ->check(pkmd::tools::a_path());
  app.add_option("--rt-priority", o.rt_priority, "SCHED_FIFO priority of the RT thread")
      ->check(CLI::Range(1, 99))
      ->capture_default_str();
  // -1 or a CPU index: another negative number was taken for "none" without a word.
  app.add_option("--rt-cpu", o.rt_cpu, "CPU to pin the RT thread to (-1: none)")
      ->check(CLI::Range(-1, CPU_SETSIZE - 1))
      ->capture_default_str();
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
  if (app.count("--config") == 0 && !default_config.found) {
    std::fprintf(stderr, "pkmd: %s\n", pkmd::tools::missing_default(default_config, "config").c_str());
    return ec::no_input;
  }
  // --check judges what start-up judges, with the same codes (command_line.hpp): the options,
  // the config, the options against the config.
  if (check) return pkmd::daemon::check_startup(o, json);
  // The command line before anything is opened, as --check refuses it.
  if (const pkmd::daemon::OptionRefusal r = pkmd::daemon::check_command_line(o)) {
    std::fprintf(stderr, "pkmd: %s\n", r.message.c_str());
    return r.exit_code;
  }
  return pkmd::daemon::run_daemon(o);
}

}  // namespace

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkmd", [&] { return pkmd_main(argc, argv); });
}
