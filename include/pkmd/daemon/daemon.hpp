// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkmd, the daemon: loads the config, sets up real time, brings the drives up over CANopen and
// runs the 2 kHz loop (RT thread) under a supervisor (control socket, reload, telemetry
// recording, logging, sd_notify). The RT thread and the supervisor share nothing but
// wait-free rings and atomics.
#include <string>
#include <vector>

namespace pkmd::daemon {

struct DaemonOptions {
  // The config file. No default here: pkmd's main finds the installed one
  // (tools/default_paths.hpp), which depends on where it is installed.
  std::string config_path;
  // What this pkmd is ("0.1.0 (git 1a2b3c4)", build_info.hpp): in the start-up log line and
  // in status ("version"). Passed in, so that the daemon's libraries do not depend on the build.
  std::string version;
  // pkm-identify's identified.yaml over the config (machine.bodies, controller.friction_estimate),
  // read at start and at every reload; empty: none.
  std::string overlay_path;
  bool require_rt = false;         // refuse to start when any real-time set-up step fails
  std::string socket_path;         // empty: $RUNTIME_DIRECTORY/pkmd.sock, else /run/pkmd/pkmd.sock
  std::string socket_group;        // group allowed on the socket besides root and our uid
  int rt_priority = 80;            // SCHED_FIFO priority of the RT thread [1..99]
  int rt_cpu = -1;                 // CPU the RT thread is pinned to; -1: none
  double receive_deadline_us = 0;  // TPDO collection window after SYNC [us]; 0: supervision.receive_deadline
  std::string log_level = "info";
  // Directories recordings may be created in (beneath); empty: $LOGS_DIRECTORY, else the
  // working directory (none when that is "/").
  std::vector<std::string> record_dirs;
};

// Runs until SIGTERM/SIGINT (controlled stop, then exit 0). Exit codes (pkmd/exit_codes.hpp,
// docs/exit-codes.md): 0 clean stop, 2 a bad option value (--receive-deadline-us, --socket-group),
// 66 the config or overlay cannot be read, 69 buses or drives could not be brought up,
// 73 the control socket or a recording directory cannot be created, 77 real-time set-up
// refused (--require-rt) or no permission on the socket's directory, 78 invalid config or the
// CAN bus budget exceeded, 1 other.
int run_daemon(const DaemonOptions& options);

// `pkmd --check`: what start-up does, short of opening the hardware: loads and validates the
// whole config (bus specs included), prints the CAN bus budget per bus, checks the benchmark
// motion from home as the daemon would, and runs it in closed loop in simulated time with the
// configured controller and plant (text, or JSON {"ok", "file", "buses": [...], "motion",
// "closed_loop": [...], "error"}). Exit 0 when all pass, non-zero otherwise (2 invalid config,
// its benchmark refused or faulting in the configured mode; 5 over budget); pkmd's main turns
// a non-zero one into the scheme's 66 (a file cannot be read) or 78 (EX_CONFIG).
int check_config(const std::string& path, bool json, const std::string& overlay = "");

}  // namespace pkmd::daemon
