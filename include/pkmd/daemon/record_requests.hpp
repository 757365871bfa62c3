// SPDX-License-Identifier: Apache-2.0
#pragma once
// The daemon's side of telemetry recording (`pkmctl record`): the recorder set up from the
// daemon's options, its requests answered with the line the log gets, and a recording still
// running at shutdown ended. The recorder itself (where files may go, the CSV) is recorder.hpp.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pkmd/daemon/protocol.hpp"
#include "pkmd/daemon/recorder.hpp"

namespace pkmd::daemon {

// A line for the daemon's log, at its level.
struct LogLine {
  RecordAnswer::Level level = RecordAnswer::Level::info;
  std::string text;
  bool operator==(const LogLine&) const = default;
};

// The allowed directories (pkmd --record-dir; none given: default_record_dirs()), the control
// period 1 / rate_hz [s], and whether pkmd runs as the service.
RecorderOptions recorder_options(const std::vector<std::string>& record_dirs, double rate_hz);

// Opens the recorder as recorder_options says, or says why not.
Result<std::unique_ptr<Recorder>, std::string> open_recorder(const std::vector<std::string>& record_dirs,
                                                             double rate_hz);

// What start-up logs about where recordings may go (a warning when nowhere).
LogLine allowed_dirs_line(const Recorder& r);

// `record start F` / `record stop`: the recorder's reply, and its log line with the client's
// text (the file name) escaped, so that a name with a newline cannot forge a line.
struct RecordReply {
  nlohmann::json reply;
  LogLine log;
};
RecordReply answer_record(Recorder& r, const cmd::Record& c);

// Ends a recording still running at shutdown: its report for the log, or nullopt when none runs.
std::optional<std::string> end_at_shutdown(Recorder& r);

}  // namespace pkmd::daemon
