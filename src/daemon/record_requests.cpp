// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/record_requests.hpp"

#include "pkmd/common/escaped.hpp"
#include "pkmd/daemon/sandbox_hint.hpp"

namespace pkmd::daemon {

RecorderOptions recorder_options(const std::vector<std::string>& record_dirs, double rate_hz) {
  RecorderOptions ro;
  ro.dirs = record_dirs.empty() ? default_record_dirs() : record_dirs;
  ro.period_s = 1.0 / rate_hz;
  ro.service = running_as_service();
  return ro;
}

Result<std::unique_ptr<Recorder>, std::string> open_recorder(const std::vector<std::string>& record_dirs,
                                                             double rate_hz) {
  return Recorder::open(recorder_options(record_dirs, rate_hz));
}

LogLine allowed_dirs_line(const Recorder& r) {
  if (r.allowed_list() == "none")
    return {RecordAnswer::Level::warn,
            "recordings: no allowed directory (the working directory is /); pkmd --record-dir DIR allows one"};
  return {RecordAnswer::Level::info, "recordings allowed beneath: " + r.allowed_list()};
}

RecordReply answer_record(Recorder& r, const cmd::Record& c) {
  RecordAnswer a = r.request(c);
  return {std::move(a.reply), {a.level, escaped(a.log)}};
}

std::optional<std::string> end_at_shutdown(Recorder& r) {
  if (!r.recording()) return std::nullopt;
  return escaped(r.request(cmd::Record{}).log);
}

}  // namespace pkmd::daemon
