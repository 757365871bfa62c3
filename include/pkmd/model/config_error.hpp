// SPDX-License-Identifier: Apache-2.0
#pragma once
// The one exception type of configuration loading. Thrown only off the RT path (at start-up
// and on reload, by the supervisor); it names the file, the line and the key at fault.
#include <stdexcept>
#include <string>

namespace pkmd {

class ConfigError : public std::runtime_error {
 public:
  // line: 1-based, 0 when unknown (e.g. the file could not be opened).
  // key: dotted path of the offending key from the document root, e.g.
  // "machine.bodies.slider.mass" or "machine.geometry.base_joints[2]".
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
  static std::string format(const std::string& file, int line, const std::string& key, const std::string& message) {
    // append() rather than operator+ chains: GCC 12 -O2 warns falsely (-Wrestrict) on those.
    std::string s;
    s.append(file);
    if (line > 0) s.append(":").append(std::to_string(line));
    s.append(": ");
    if (!key.empty()) s.append("key '").append(key).append("': ");
    s.append(message);
    return s;
  }
  std::string file_;
  int line_;
  std::string key_;
  std::string detail_;
};

}  // namespace pkmd
