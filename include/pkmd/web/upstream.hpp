// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkm-web's one connection to pkmd's control socket, owned by one thread.
//
// At connect it asks, in this order, geometry, status and subscribe (rate_hz); pkmd answers in
// order, so by the subscribe reply everything a browser's hello needs is known, and the stream
// lines follow it. Then it forwards every stream line (verbatim) to the hub, asks status again
// every status_period (GET /api/status and the hello stay current), and carries the browsers'
// commands on the same connection (pkmd takes requests while subscribed; replies have "ok",
// stream lines "stream"), matched to their replies by id.
//
// When pkmd goes away (EOF, an error, no byte for silence_limit, a line over max_line_bytes)
// it tells the browsers {"stream":"upstream","connected":false}, fails the commands waiting
// and connects again with a growing backoff (backoff_min doubling to backoff_max). Nothing
// here blocks: the socket is non-blocking and polled with the thread's wake-up eventfd, so
// stop() and a new command are seen at once. An HTTP thread waits only for its own command's
// reply, at most its timeout.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "pkmd/common/unique_fd.hpp"

namespace pkmd::web {

class Hub;

struct UpstreamConfig {
  std::string socket = "/run/pkmd/pkmd.sock";
  double rate_hz = 50.0;                              // asked of pkmd's subscribe [Hz]
  bool commands_enabled = false;                      // said in the hello
  std::chrono::milliseconds status_period{1000};      // status refresh
  std::chrono::milliseconds handshake_timeout{5000};  // connect to the subscribe reply
  std::chrono::milliseconds silence_limit{10000};     // no byte from pkmd for this long: gone
  std::chrono::milliseconds backoff_min{100};
  std::chrono::milliseconds backoff_max{5000};
  std::size_t max_line_bytes = std::size_t{1} << 20;  // a line from pkmd [bytes]
  std::size_t max_pending = 8;                        // commands in flight at once
};

// What the browsers' hello says; empty/zero until the first connection.
struct UpstreamSnapshot {
  bool connected = false;         // subscribed and streaming
  double rate_hz = 0.0;           // as pkmd delivers it [Hz]
  std::uint64_t decimation = 0;   // every d-th cycle
  double cycle_rate_hz = 0.0;     // pkmd's loop [Hz]
  std::string geometry;           // JSON object text, or "" before the first geometry reply
  std::string status;             // pkmd's last status reply (JSON object text), or ""
  std::uint64_t connections = 0;  // successful connections so far
  std::uint64_t lines = 0;        // stream lines forwarded so far
  std::uint64_t bad_lines = 0;    // lines that were neither a reply nor a stream line
};

struct CommandResult {
  enum class Kind { reply, unavailable, busy, timeout };
  Kind kind = Kind::unavailable;
  std::string reply;  // Kind::reply: pkmd's reply line (JSON object text)
};

class Upstream {
 public:
  Upstream(UpstreamConfig config, Hub& hub);
  ~Upstream();
  Upstream(const Upstream&) = delete;
  Upstream& operator=(const Upstream&) = delete;

  // Starts the thread (0), or returns the errno of eventfd().
  int start();
  void stop();

  // Sends `request` (one JSON object without "id", as canonical_command makes it) and waits
  // up to `timeout` for pkmd's reply. unavailable: not connected (or lost before the reply);
  // busy: max_pending commands in flight.
  CommandResult command(const std::string& request, std::chrono::milliseconds timeout);

  UpstreamSnapshot snapshot() const;
  // The hello line for a browser: {"stream":"hello", rate_hz, decimation, cycle_rate_hz,
  // geometry, status, commands, upstream_connected} (nulls before the first connection).
  std::string hello_line() const;

 private:
  struct Pending {
    std::mutex m;
    std::condition_variable cv;
    bool done = false;
    bool lost = false;
    std::string reply;
  };
  enum class Purpose { geometry, status, subscribe, command };

  void run();
  bool session();  // one connection, until it ends: true if it got as far as streaming
  void wake();
  void handle_line(std::string& line, bool& streaming, bool& ended);
  void fail_pending();
  void announce(bool connected);
  std::string hello_line_locked() const;
  std::uint64_t queue_internal(const char* cmd_json, Purpose p);

  const UpstreamConfig cfg_;
  Hub& hub_;
  UniqueFd wake_fd_;
  std::thread thread_;

  mutable std::mutex m_;  // guards everything below
  bool stop_ = false;
  UniqueFd fd_;
  std::string out_;  // bytes to write to pkmd
  std::uint64_t next_id_ = 1;
  std::map<std::uint64_t, Purpose> purpose_;                   // ids in flight
  std::map<std::uint64_t, std::shared_ptr<Pending>> pending_;  // commands' waiters
  bool status_in_flight_ = false;
  UpstreamSnapshot snap_;
  // The thread's own: the last connect error and the last session's end, so that each cause is
  // logged once; why pkmd refused the subscription.
  int last_errno_ = -1;
  std::string last_failure_, refusal_;
};

}  // namespace pkmd::web
