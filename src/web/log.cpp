// SPDX-License-Identifier: Apache-2.0
#include "pkmd/web/log.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <mutex>
#include <string>

namespace pkmd::web {

namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::info)};
std::mutex g_mutex;

// stderr is the journal when $JOURNAL_STREAM ("device:inode") names it: an inherited variable
// with stderr redirected to a file (a test's log) must not get priority prefixes.
bool stderr_is_journal() {
  const char* js = std::getenv("JOURNAL_STREAM");
  if (js == nullptr) return false;
  struct stat st {};
  if (::fstat(STDERR_FILENO, &st) != 0) return false;
  const std::string expect = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
  return expect == js;
}
}  // namespace

void set_log_level(LogLevel level) { g_level.store(static_cast<int>(level)); }

void log(LogLevel level, std::string_view message) {
  if (static_cast<int>(level) > g_level.load()) return;
  static const bool journal = stderr_is_journal();
  std::string line;
  line.reserve(message.size() + 16);
  if (journal) {
    // Appended piece by piece: GCC 12 warns (-Wrestrict, falsely) on "<" + to_string(...).
    line += '<';
    line += static_cast<char>('0' + static_cast<int>(level));
    line += '>';
  }
  line += "pkm-web: ";
  // One message, one line: a newline inside (never from pkm-web itself) is flattened.
  for (const char c : message) line += (c == '\n' || c == '\r') ? ' ' : c;
  line += '\n';
  std::lock_guard lock(g_mutex);
  std::size_t off = 0;
  while (off < line.size()) {
    const ssize_t n = ::write(STDERR_FILENO, line.data() + off, line.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;  // nowhere to log to: nothing else to do
    off += static_cast<std::size_t>(n);
  }
}

}  // namespace pkmd::web
