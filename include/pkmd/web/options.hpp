// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkm-web's start-up inputs checked before anything listens: the listen address (loopback
// unless remote access is allowed), the token file (a private regular file), the rate.
// Results are values with the reason for a refusal; nothing here throws.
#include <string>
#include <string_view>

namespace pkmd::web {

struct ListenAddress {
  std::string host;       // numeric, as given ("127.0.0.1", "::1"; "localhost" becomes 127.0.0.1)
  int port = 0;           // 0..65535 (0: the kernel picks one)
  bool ipv6 = false;      // host is an IPv6 address (written [host]:port in a URL)
  bool loopback = false;  // 127.0.0.0/8, ::1 or ::ffff:127.x.y.z: reachable from this machine only
  // "http://127.0.0.1:8080/" or "http://[::1]:8080/" for `port` (the bound one when 0 was asked).
  std::string url(int bound_port) const;
};

struct ListenParse {
  bool ok = false;
  ListenAddress address;
  std::string error;  // why not, for the usage message
};

// "ADDR:PORT" with ADDR an IPv4 address, "[IPv6]" or "localhost". Names other than localhost
// are refused (a name that resolves elsewhere tomorrow must not widen who can connect).
ListenParse parse_listen(std::string_view text);

struct TokenRead {
  bool ok = false;
  std::string token;  // the first line, without trailing whitespace
  std::string error;  // why not (names the file)
};

// The bearer token from `path`. What is checked is the opened file itself (fstat on the
// descriptor: no race with a rename; a symlink is followed, as systemd's credentials may be):
// a regular file, no permission bit for others, at most kMaxTokenBytes, one line of at least
// kMinTokenChars printable ASCII characters without spaces (a trailing newline is allowed).
// Never echoes the token in an error.
TokenRead read_token_file(const std::string& path);

}  // namespace pkmd::web
