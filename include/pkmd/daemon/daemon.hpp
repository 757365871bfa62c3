#pragma once
// pkmd, the daemon: loads the config, sets up real time, brings the drives up over CANopen and
// runs the 2 kHz loop (RT thread) under a supervisor (control socket, reload, telemetry
// recording, logging, sd_notify). The RT thread and the supervisor share nothing but
// wait-free rings and atomics.
#include <string>
#include <vector>

namespace pkmd::daemon {

struct DaemonOptions {
  std::string config_path = "/etc/pkmd/pkmd.yaml";
  bool require_rt = false;        // refuse to start when any real-time set-up step fails
  std::string socket_path;        // empty: $RUNTIME_DIRECTORY/pkmd.sock, else /run/pkmd/pkmd.sock
  std::string socket_group;       // group allowed on the socket besides root and our uid
  int rt_priority = 80;           // SCHED_FIFO priority of the RT thread [1..99]
  int rt_cpu = -1;                // CPU the RT thread is pinned to; -1: none
  double receive_deadline_us = 0;  // TPDO collection window after SYNC [us]; 0: supervision.receive_deadline
  std::string log_level = "info";
  // Directories recordings may be created in (beneath); empty: $LOGS_DIRECTORY, else the
  // working directory (none when that is "/").
  std::vector<std::string> record_dirs;
};

// Runs until SIGTERM/SIGINT (controlled stop, then exit 0). Exit codes: 0 clean, 2 invalid
// config, 3 real-time set-up refused (--require-rt), 4 buses could not be opened, 1 other.
int run_daemon(const DaemonOptions& options);

// `pkmd --check`: validates the whole config and prints the CAN bus budget per bus (text, or
// JSON {"buses": [{"name", "frames_per_cycle", "bits_per_cycle", "load"}...]}). Exit 0 when
// valid and within every bus's load limit, 2 invalid config, 5 over budget.
int check_config(const std::string& path, bool json);

}  // namespace pkmd::daemon
