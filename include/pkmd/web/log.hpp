// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkm-web's log: one line per message on stderr, "pkm-web: <text>". Under systemd (stderr is
// the journal: $JOURNAL_STREAM set) each line starts with its syslog priority ("<4>") so that
// journald files it right. Thread-safe; a line is written with one write().
#include <string_view>

namespace pkmd::web {

enum class LogLevel { error = 3, warning = 4, info = 6, debug = 7 };

void log(LogLevel level, std::string_view message);
// Messages above this level are dropped (default info).
void set_log_level(LogLevel level);

}  // namespace pkmd::web
