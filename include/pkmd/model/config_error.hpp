// SPDX-License-Identifier: Apache-2.0
#pragma once
// The one exception type of configuration loading. Thrown only off the RT path (at start-up
// and on reload, by the supervisor); it names the file, the line and the key at fault.
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

#include "pkmd/common/escaped.hpp"

namespace pkmd {

// A piece of a file's text (a value, a key, a file name) as a configuration message shows it:
// escaped with every byte outside printable ASCII as \xNN (pkmd/common/escaped.hpp), so that a
// newline cannot forge a log line, an ESC sequence cannot act on a terminal, a NUL cannot cut
// the message where it passes through c_str(), and a byte order mark or a byte that is not
// UTF-8 is seen; cut to its first max_bytes with a marker saying how long it was.
inline std::string config_text(std::string_view s, std::size_t max_bytes = 200) {
  if (s.size() <= max_bytes) return escaped(s, true);
  std::string out = escaped(s.substr(0, max_bytes), true);
  out.append("... (").append(std::to_string(s.size())).append(" bytes)");
  return out;
}

class ConfigError : public std::runtime_error {
 public:
  // line: 1-based, 0 when unknown (e.g. the file could not be opened).
  // key: dotted path of the offending key from the document root, e.g.
  // "machine.bodies.slider.mass" or "machine.geometry.base_joints[2]".
  // file(), key() and detail() are kept as given (file() names the file to test for exit
  // codes); what() is one line of printable ASCII, whoever built the error with what text.
  ConfigError(std::string file, int line, std::string key, const std::string& message)
      : std::runtime_error(format(file, line, key, message)),
        file_(std::move(file)),
        line_(line),
        key_(std::move(key)),
        detail_(message) {}

  const std::string& file() const noexcept { return file_; }
  int line() const noexcept { return line_; }
  const std::string& key() const noexcept { return key_; }
  const std::string& detail() const noexcept { return detail_; }

 private:
  // Bounds on each part [bytes before escaping]: a path may be PATH_MAX long; keys and
  // messages quote the file, which may be 1 MiB of one key or value. Escaping is idempotent
  // (its output is printable ASCII), so text a builder escaped already is shown unchanged.
  static constexpr std::size_t kMaxFile = 4096;
  static constexpr std::size_t kMaxKey = 512;
  static constexpr std::size_t kMaxMessage = 4096;

  static std::string format(const std::string& file, int line, const std::string& key, const std::string& message) {
    // append() rather than operator+ chains: GCC 12 -O2 warns falsely (-Wrestrict) on those.
    std::string s;
    if (!file.empty()) {
      s.append(config_text(file, kMaxFile));
      if (line > 0) s.append(":").append(std::to_string(line));
      s.append(": ");
    } else if (line > 0) {
      s.append("line ").append(std::to_string(line)).append(": ");
    }
    if (!key.empty()) s.append("key '").append(config_text(key, kMaxKey)).append("': ");
    s.append(config_text(message, kMaxMessage));
    return s;
  }
  std::string file_;
  int line_;
  std::string key_;
  std::string detail_;
};

}  // namespace pkmd
