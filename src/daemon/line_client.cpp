// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/line_client.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstring>
#include <utility>

namespace pkmd::daemon {

LineClient::LineClient(LineClient&& o) noexcept
    : fd_(std::exchange(o.fd_, -1)),
      buf_(std::exchange(o.buf_, std::string())),
      max_line_(o.max_line_),
      interrupt_(o.interrupt_),
      errno_(o.errno_),
      eof_(std::exchange(o.eof_, false)) {}

LineClient& LineClient::operator=(LineClient&& o) noexcept {
  if (this != &o) {
    close();
    fd_ = std::exchange(o.fd_, -1);
    buf_ = std::exchange(o.buf_, std::string());
    max_line_ = o.max_line_;
    interrupt_ = o.interrupt_;
    errno_ = o.errno_;
    eof_ = std::exchange(o.eof_, false);
  }
  return *this;
}

void LineClient::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  buf_.clear();
  eof_ = false;
}

int LineClient::connect(const std::string& path) {
  close();
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof addr.sun_path) return ENAMETOOLONG;
  std::memcpy(addr.sun_path, path.data(), path.size());
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return errno;
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const int e = errno;
    ::close(fd);
    return e;
  }
  fd_ = fd;
  return 0;
}

int LineClient::send_all(std::string_view data) {
  if (fd_ < 0) return EBADF;
  while (!data.empty()) {
    const ssize_t n = ::send(fd_, data.data(), data.size(), MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR && !interrupted()) continue;
      return errno;
    }
    if (n == 0) return EPIPE;
    data.remove_prefix(static_cast<std::size_t>(n));
  }
  return 0;
}

namespace {

// now + timeout, saturating: milliseconds::max() must not wrap into the past.
std::chrono::steady_clock::time_point deadline_after(std::chrono::milliseconds timeout) {
  const auto now = std::chrono::steady_clock::now();
  const auto room =
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::time_point::max() - now);
  return timeout >= room ? std::chrono::steady_clock::time_point::max() : now + timeout;
}

bool past(std::chrono::steady_clock::time_point deadline) { return std::chrono::steady_clock::now() >= deadline; }

}  // namespace

LineClient::Fill LineClient::fill(std::chrono::steady_clock::time_point deadline) {
  if (fd_ < 0) return Fill::closed;
  if (eof_) return Fill::closed;
  if (interrupted()) return Fill::interrupted;  // a Ctrl-C just before the wait still ends it
  for (;;) {
    // A deadline already past still looks once (poll with 0): "is it closed yet?" with no wait.
    const auto left_ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    const int left = static_cast<int>(std::clamp<decltype(left_ms)>(left_ms, 0, INT_MAX));
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, left);
    if (r < 0) {
      if (errno == EINTR) {
        if (interrupted()) return Fill::interrupted;
        continue;
      }
      errno_ = errno;
      return Fill::error;
    }
    if (r == 0) return Fill::timeout;
    char tmp[8192];
    const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
    if (n < 0) {
      if (errno == EINTR) {
        if (interrupted()) return Fill::interrupted;
        continue;
      }
      if (errno == EAGAIN || errno == EWOULDBLOCK) continue;  // a non-blocking fd: poll again
      if (errno == ECONNRESET) {
        eof_ = true;
        return Fill::closed;
      }
      errno_ = errno;
      return Fill::error;
    }
    if (n == 0) {
      eof_ = true;
      return Fill::closed;
    }
    buf_.append(tmp, static_cast<std::size_t>(n));
    return Fill::data;
  }
}

LineClient::Read LineClient::read_line(std::string& out, std::chrono::milliseconds timeout) {
  const auto deadline = deadline_after(timeout);
  std::size_t scanned = 0;  // bytes of buf_ known to hold no '\n': each byte is searched once
  bool read_any = false;
  for (;;) {
    const auto nl = buf_.find('\n', scanned);
    if (nl != std::string::npos) {
      out.assign(buf_, 0, nl);
      buf_.erase(0, nl + 1);
      return Read::line;
    }
    scanned = buf_.size();
    if (buf_.size() > max_line_) return Read::too_long;
    // Checked after each read as well: a peer that keeps sending never stretches the wait.
    if (read_any && past(deadline)) return Read::timeout;
    switch (fill(deadline)) {
      case Fill::data: read_any = true; break;
      case Fill::timeout: return Read::timeout;
      case Fill::closed: return Read::closed;
      case Fill::interrupted: return Read::interrupted;
      case Fill::error: return Read::error;
    }
  }
}

bool LineClient::closed_by_peer(std::chrono::milliseconds timeout) {
  const auto deadline = deadline_after(timeout);
  for (;;) {
    switch (fill(deadline)) {
      case Fill::data:
        // A peer that keeps sending is not closing: the deadline and the line limit bound
        // both the wait and the buffer.
        if (past(deadline) || buf_.size() > max_line_) return false;
        continue;
      case Fill::closed: return true;
      case Fill::timeout:
      case Fill::interrupted:
      case Fill::error: return false;
    }
  }
}

}  // namespace pkmd::daemon
