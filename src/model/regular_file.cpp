// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/regular_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <iterator>

#include "pkmd/common/unique_fd.hpp"

namespace pkmd {

// "2 MiB", "12.5 KiB", "101 bytes": a size as the person who made the file would say it,
// when that is the size exactly. Otherwise the exact count comes first, rounded down after it
// ("1048577 bytes (1.0 MiB)"): a refusal's size must never read as its limit, and a file one
// byte over 1 MiB rounded alone reads "1 MiB, more than ... (limit 1 MiB)".
std::string describe_size(std::uintmax_t bytes) {
  if (bytes < 1024) return std::to_string(bytes) + (bytes == 1 ? " byte" : " bytes");
  const char* units[] = {"KiB", "MiB", "GiB", "TiB"};
  std::uintmax_t unit = 1024;
  std::size_t u = 0;
  while (bytes / unit >= 1024 && u + 1 < std::size(units)) {
    unit *= 1024;
    ++u;
  }
  const std::uintmax_t whole = bytes / unit;
  const std::uintmax_t rest = bytes % unit;
  if (rest == 0) return std::to_string(whole) + " " + units[u];
  // Tenths, in integers (no rounding up to the next unit or to the limit): exact when the
  // rest is a whole number of tenths of the unit, as 12.5 KiB is.
  const std::uintmax_t tenths = rest * 10 / unit;  // rest < unit <= 2^40: no overflow
  const std::string approx = std::to_string(whole) + "." + std::to_string(tenths) + " " + units[u];
  if (tenths * unit == rest * 10) return approx;
  return std::to_string(bytes) + " bytes (" + approx + ")";
}

const char* file_kind(mode_t mode) {
  if (S_ISREG(mode)) return "a regular file";
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISLNK(mode)) return "a symbolic link";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "a file of an unknown type";
}

RegularFileRead read_regular_file(const std::string& path, std::size_t max_bytes) {
  RegularFileRead r;
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    r.status = RegularFileRead::Status::cannot_open;
    r.err = errno;
    return r;
  }
  const UniqueFd closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    r.status = RegularFileRead::Status::read_error;
    r.err = errno;
    return r;
  }
  r.mode = st.st_mode;
  r.size = static_cast<std::uintmax_t>(st.st_size);
  if (!S_ISREG(st.st_mode)) {
    r.status = RegularFileRead::Status::not_regular;
    return r;
  }
  if (r.size > max_bytes) {
    r.status = RegularFileRead::Status::too_big;
    return r;
  }
  r.text.reserve(static_cast<std::size_t>(r.size));
  char buf[65536];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      r.status = RegularFileRead::Status::read_error;  // EAGAIN: /proc/kmsg and the like
      r.err = errno;
      r.text.clear();
      return r;
    }
    if (n == 0) break;
    if (static_cast<std::size_t>(n) > max_bytes - r.text.size()) {
      r.status = RegularFileRead::Status::grew;
      r.text.clear();
      return r;
    }
    r.text.append(buf, static_cast<std::size_t>(n));
  }
  return r;
}

}  // namespace pkmd
