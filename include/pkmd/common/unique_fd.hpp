// SPDX-License-Identifier: Apache-2.0
#pragma once
// A file descriptor owned by exactly one object and closed when that object goes: a socket
// or file (a CAN bus, the control socket and its clients, a recording) is never leaked on an
// error path, nor closed twice. In the common floor because the drivers and the daemon's
// server, which does not link the drivers, both hold descriptors.
#include <unistd.h>

#include <utility>

namespace pkmd {

class UniqueFd {
 public:
  UniqueFd() noexcept = default;
  explicit UniqueFd(int fd) noexcept : fd_(fd) {}
  ~UniqueFd() { reset(); }
  UniqueFd(UniqueFd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  UniqueFd& operator=(UniqueFd&& o) noexcept {
    if (this != &o) reset(std::exchange(o.fd_, -1));
    return *this;
  }
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;

  int get() const noexcept { return fd_; }
  bool valid() const noexcept { return fd_ >= 0; }
  explicit operator bool() const noexcept { return valid(); }
  int release() noexcept { return std::exchange(fd_, -1); }
  // close() errors are ignored on purpose: nothing could retry them (a writer whose data
  // matters closes the descriptor itself, after release(), and checks the result).
  void reset(int fd = -1) noexcept {
    if (fd_ >= 0) ::close(fd_);
    fd_ = fd;
  }

 private:
  int fd_ = -1;
};

}  // namespace pkmd
