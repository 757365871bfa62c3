// SPDX-License-Identifier: Apache-2.0
#pragma once
// The client side of the control socket's framing (daemon/protocol.hpp): a Unix stream
// socket carrying one JSON request per line out and one reply per line back. pkmctl and the
// tests that talk to pkmd or to a ControlServer all use this one reader, so a line is split,
// bounded and timed out the same way everywhere. Every system call is checked; results are
// values (errno or a status), never exceptions; every wait has a deadline.
#include <chrono>
#include <csignal>
#include <cstddef>
#include <string>
#include <string_view>

namespace pkmd::daemon {

class LineClient {
 public:
  enum class Read {
    line,         // a whole line, without its '\n'
    timeout,      // no whole line within the time given
    closed,       // the peer closed (EOF or reset) before a whole line
    too_long,     // more than max_line_bytes() without a '\n' (they stay buffered: close)
    interrupted,  // a signal arrived and the interrupt flag was set
    error         // poll()/recv() failed: last_errno()
  };

  LineClient() = default;
  ~LineClient() { close(); }
  LineClient(LineClient&& o) noexcept;
  LineClient& operator=(LineClient&& o) noexcept;
  LineClient(const LineClient&) = delete;
  LineClient& operator=(const LineClient&) = delete;

  // Connects to the socket at `path`: 0, or the errno of socket()/connect() (ENAMETOOLONG
  // when the path does not fit sockaddr_un). Closes any previous connection first. The one
  // wait without a deadline: a Unix connect to a server whose backlog is full blocks until
  // it accepts (pkmd's listen backlog is larger than its client limit).
  int connect(const std::string& path);
  bool connected() const noexcept { return fd_ >= 0; }
  void close() noexcept;
  int fd() const noexcept { return fd_; }  // for tests that need the raw socket

  // Sends all of `data`: 0, or the errno of send() (EPIPE: the peer has closed; MSG_NOSIGNAL,
  // so that is never a SIGPIPE). EINTR is retried unless the interrupt flag is set.
  int send_all(std::string_view data);

  // The next line into `out`, waiting at most `timeout` in total, however the peer trickles.
  // (A line over the limit whose '\n' comes in the same receive is still returned whole.)
  Read read_line(std::string& out, std::chrono::milliseconds timeout);

  // Waits up to `timeout` for the peer to close (EOF or reset): true if it did (or had
  // already); 0 looks once without waiting. Data that arrives first is kept for read_line().
  bool closed_by_peer(std::chrono::milliseconds timeout);

  // Bytes received and not yet returned as a line.
  std::size_t buffered() const noexcept { return buf_.size(); }
  // The errno behind the last Read::error.
  int last_errno() const noexcept { return errno_; }

  // A line longer than this is Read::too_long [bytes] (default 16 MiB: pkmd's replies are
  // kilobytes; anything that long is not pkmd).
  void set_max_line_bytes(std::size_t n) noexcept { max_line_ = n; }
  std::size_t max_line_bytes() const noexcept { return max_line_; }
  // A signal handler's flag: when it is non-zero after EINTR, waits return interrupted (a
  // Ctrl-C in pkmctl stops waiting) instead of retrying. nullptr: always retry.
  void set_interrupt_flag(const volatile std::sig_atomic_t* flag) noexcept { interrupt_ = flag; }

 private:
  enum class Fill { data, timeout, closed, interrupted, error };
  Fill fill(std::chrono::steady_clock::time_point deadline);
  bool interrupted() const noexcept { return interrupt_ != nullptr && *interrupt_ != 0; }

  int fd_ = -1;
  std::string buf_;
  std::size_t max_line_ = std::size_t{16} << 20;
  const volatile std::sig_atomic_t* interrupt_ = nullptr;
  int errno_ = 0;
  bool eof_ = false;  // the peer has closed: every later wait returns at once
};

}  // namespace pkmd::daemon
