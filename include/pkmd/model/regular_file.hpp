// SPDX-License-Identifier: Apache-2.0
#pragma once
// Reading a file the supervisor was told to read (a configuration, a trajectory file) without
// ever blocking on it or reading without bound: opened O_NONBLOCK (open() of a FIFO waits for
// a writer; a read of /proc/kmsg or a tracing pipe waits for data), judged on the opened
// descriptor (no stat-then-open race: a name swapped for a FIFO or a link to /dev/zero after
// a check of the name is still refused), read to at most max_bytes even if it grows.
#include <sys/types.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace pkmd {

struct RegularFileRead {
  enum class Status {
    ok,
    cannot_open,  // open() failed: err
    not_regular,  // a FIFO, a device, a directory, a socket: mode
    too_big,      // size (from fstat) over the limit
    grew,         // more than the limit came while reading
    read_error    // read() failed: err (EAGAIN: a special file with nothing to read now)
  };
  Status status = Status::ok;
  int err = 0;
  mode_t mode = 0;
  std::uintmax_t size = 0;  // [bytes] as fstat said
  std::string text;         // the contents when ok
};

RegularFileRead read_regular_file(const std::string& path, std::size_t max_bytes);

// "a FIFO (named pipe)", "a directory", ... for a message about `mode`.
const char* file_kind(mode_t mode);

// A size for messages: "101 bytes", "12.5 KiB", "1 MiB" when that is the size exactly, else
// the exact count with the size rounded down to a tenth after it ("1048577 bytes (1.0 MiB)"),
// so that two different sizes (a refusal's and its limit) never read as the same.
std::string describe_size(std::uintmax_t bytes);

}  // namespace pkmd
