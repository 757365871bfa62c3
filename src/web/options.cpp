// SPDX-License-Identifier: Apache-2.0
#include "pkmd/web/options.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "pkmd/common/unique_fd.hpp"
#include "pkmd/web/http_policy.hpp"

namespace pkmd::web {

std::string ListenAddress::url(int bound_port) const {
  const std::string h = ipv6 ? "[" + host + "]" : host;
  return "http://" + h + ":" + std::to_string(bound_port) + "/";
}

ListenParse parse_listen(std::string_view text) {
  ListenParse r;
  const auto colon = text.rfind(':');
  if (colon == std::string_view::npos || colon + 1 >= text.size()) {
    r.error = "--listen wants ADDR:PORT (e.g. 127.0.0.1:8080), not '" + std::string(text) + "'";
    return r;
  }
  std::string_view host = text.substr(0, colon);
  const std::string_view port = text.substr(colon + 1);
  if (port.size() > 5 || !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; }) ||
      std::stoi(std::string(port)) > 65535) {
    r.error = "--listen: the port must be 0..65535, not '" + std::string(port) + "'";
    return r;
  }
  ListenAddress a;
  a.port = std::stoi(std::string(port));
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
    a.ipv6 = true;
  }
  if (!a.ipv6 && host == "localhost") host = "127.0.0.1";
  a.host = std::string(host);
  if (a.ipv6) {
    in6_addr v6{};
    if (::inet_pton(AF_INET6, a.host.c_str(), &v6) != 1) {
      r.error = "--listen: '" + a.host + "' is not an IPv6 address";
      return r;
    }
    static const in6_addr loop = IN6ADDR_LOOPBACK_INIT;
    const bool mapped_loop = IN6_IS_ADDR_V4MAPPED(&v6) && v6.s6_addr[12] == 127;
    a.loopback = std::memcmp(&v6, &loop, sizeof v6) == 0 || mapped_loop;
  } else {
    in_addr v4{};
    if (::inet_pton(AF_INET, a.host.c_str(), &v4) != 1) {
      r.error = "--listen: '" + a.host +
                "' is not an IPv4 address (IPv6: [addr]:port; names other than localhost are refused)";
      return r;
    }
    a.loopback = (ntohl(v4.s_addr) >> 24) == 127;
  }
  r.ok = true;
  r.address = std::move(a);
  return r;
}

TokenRead read_token_file(const std::string& path) {
  TokenRead r;
  const UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK));
  if (!fd) {
    r.error = "cannot open the token file " + path + ": " + std::strerror(errno);
    return r;
  }
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) {
    r.error = "cannot stat the token file " + path + ": " + std::strerror(errno);
    return r;
  }
  if (!S_ISREG(st.st_mode)) {
    r.error = "the token file " + path + " is not a regular file";
    return r;
  }
  if ((st.st_mode & S_IRWXO) != 0) {
    r.error = "the token file " + path + " is accessible by others (chmod o= " + path + "; 0600 or 0640 expected)";
    return r;
  }
  if (st.st_size > static_cast<off_t>(kMaxTokenBytes)) {
    r.error = "the token file " + path + " is over 4096 bytes";
    return r;
  }
  std::string text(kMaxTokenBytes + 1, '\0');
  std::size_t got = 0;
  while (got < text.size()) {
    const ssize_t n = ::read(fd.get(), text.data() + got, text.size() - got);
    if (n < 0) {
      if (errno == EINTR) continue;
      r.error = "cannot read the token file " + path + ": " + std::strerror(errno);
      return r;
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  if (got > kMaxTokenBytes) {  // grew since fstat
    r.error = "the token file " + path + " is over 4096 bytes";
    return r;
  }
  text.resize(got);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r' || text.back() == ' ' || text.back() == '\t'))
    text.pop_back();
  if (!std::all_of(text.begin(), text.end(), [](char c) { return c > 0x20 && c < 0x7f; })) {
    r.error = "the token file " + path + " must hold one line of printable ASCII without spaces";
    return r;
  }
  if (text.size() < kMinTokenChars) {
    r.error = "the token in " + path + " is shorter than 16 characters (make one: head -c 24 /dev/urandom | base64)";
    return r;
  }
  r.ok = true;
  r.token = std::move(text);
  return r;
}

}  // namespace pkmd::web
