// SPDX-License-Identifier: Apache-2.0
#pragma once
// Text from outside (a file's bytes, a name a client chose) as a message or a log line may
// carry it: control bytes as \xNN, so that a NUL cannot cut a message short where it passes
// through c_str() (printf, the journal), a newline cannot forge a log line, and nothing acts
// on a terminal. `high_too`: bytes above ASCII escaped as well (fields that should be numbers).
#include <cstdio>
#include <string>
#include <string_view>

namespace pkmd {

inline std::string escaped(std::string_view s, bool high_too = false) {
  std::string out;
  out.reserve(s.size());
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c < 0x20 || c == 0x7f || (high_too && c >= 0x80)) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02X", static_cast<unsigned>(c));
      out += buf;
    } else {
      out += ch;
    }
  }
  return out;
}

}  // namespace pkmd
