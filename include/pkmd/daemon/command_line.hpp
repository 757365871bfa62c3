// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkmd's command-line values as start-up judges them, in one place for both paths: `pkmd
// --check` refuses what start-up would refuse, with the same exit code (docs/exit-codes.md),
// and start-up refuses it before anything is opened. Defined in check_config.cpp.
#include <string>

#include "pkmd/daemon/daemon.hpp"

namespace pkmd::daemon {

struct OptionRefusal {
  int exit_code = 0;    // 0: accepted; else the scheme's code (2 usage, 73 cannot create, 77 no permission)
  std::string message;  // one line, naming the option and its value (escaped)
  explicit operator bool() const noexcept { return exit_code != 0; }
};

// What needs no config: --socket (given empty: 2; a path too long for a Unix socket, a
// directory that is not there, or an existing non-socket at it: 73; a directory this user may
// not write in: 77), --socket-group (a group that does not resolve: 2), --record-dir (a
// directory that cannot be opened: 73). Only what the command line gives: the defaults
// ($RUNTIME_DIRECTORY, $LOGS_DIRECTORY) are the service's, judged at start-up. Whether
// another pkmd listens on the socket is the machine's state, not the command line's: not
// judged here.
OptionRefusal check_command_line(const DaemonOptions& o);

// --receive-deadline-us against the configured rate: 20 us .. 90 % of the period (2).
OptionRefusal check_receive_deadline(double receive_deadline_us, double rate_hz);

// --require-rt's set-up (affinity, memory lock, DMA latency, SCHED_FIFO at --rt-priority),
// tried on a thread that ends at once, the memory unlocked after: 77 when start-up would
// refuse it. Without --require-rt nothing (a failed step is a warning at start-up).
OptionRefusal check_real_time(const DaemonOptions& o);

// `pkmd --check` with the command line: check_command_line, the config (check_config), the
// receive deadline against its rate, and --require-rt. The scheme's exit code: 0, 2, 66, 73,
// 77 or 78.
int check_startup(const DaemonOptions& o, bool json);

}  // namespace pkmd::daemon
