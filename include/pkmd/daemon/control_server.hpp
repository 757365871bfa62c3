// SPDX-License-Identifier: Apache-2.0
#pragma once
// The control socket: a Unix stream socket that frames request lines, checks who is
// connecting, answers malformed requests itself and hands valid ones to the daemon.
//
// Threading: one thread owns a ControlServer and makes every call on it: the daemon's
// supervisor thread (normal priority), which calls run_once() in its loop. The server never
// touches the RT thread or anything it owns; the handler runs on the calling thread,
// synchronously, so it must only post to the RT thread's command ring and read published
// snapshots, never wait on the RT thread. Nothing here is thread-safe; nothing needs to be.
//
// Never blocking the supervisor: every socket is non-blocking and every wait is the one
// poll() in run_once(). A client that sends slowly has its partial line buffered. Replies are
// never dropped: while a client has more than half of `max_output_bytes` queued, its further
// requests wait unread (back-pressure: it is not read until it takes some), so a client that
// pipelines and reads is slowed, not dropped. A client (subscriber or not) whose queued output
// has not moved for idle_timeout is closed (output_overflow, or stream_stalled for a subscriber).
// A line longer than `max_line_bytes` is answered with line_too_long and the connection is
// closed. At most `max_clients` sessions are served; `spare_clients` more connections are
// accepted for one request each (stop, disable and status answered, anything else `busy`);
// beyond those a connection is told `busy` and closed (before it is, the clients whose peer has
// hung up are answered what they sent and let go, and a connection closed before it sent
// anything never takes a slot: a connect-and-close flood cannot fill them). Idleness counts from the last complete
// request line, not the last byte; a subscriber's from the last byte it took. At EOF (the peer
// shut its writing side) a client is read no more: a non-subscriber is answered what it sent,
// then closed; a subscriber keeps streaming until a send fails or it stalls.
//
// The telemetry stream: the handler of a subscribe request marks the client it answers
// (set_current_subscription); its reply is queued first, then the daemon's publish_sample()
// and publish_event() lines reach it. Each subscriber's queue is bounded (stream_buffer_bytes
// for samples, more for events): a line that does not fit is dropped for that client only and
// counted, and the next one that fits is preceded by {"stream":"lost",...}. Publishing never
// waits for a client; a subscriber that takes nothing for idle_timeout is closed.
//
// Access (two layers):
//  1. The socket file: created with `mode` (default 0660) and, when `group` is set, owned by
//     that group. connect() needs write permission on it, so the kernel already refuses
//     others. The mode is set before bind() through fchmod() on the socket (Linux takes the
//     new file's mode from the socket inode, less the umask), so the file never exists with
//     wider permissions, and chmod()ed after bind() so that a restrictive umask does not
//     narrow it. umask() itself is not touched: it is per process, not per thread.
//  2. The peer's credentials, read on accept (SO_PEERCRED, SO_PEERGROUPS: the credentials of
//     the connecting process at connect() time, from the kernel, no race with the pid):
//     allowed when uid == 0, uid == this process's effective uid, or its gid or one of its
//     supplementary groups is `group`. Anyone else gets one permission_denied reply and is
//     closed. This also guards a socket whose mode someone widened. On a kernel without
//     SO_PEERGROUPS (before 4.13) the supplementary groups are read from
//     /proc/<pid>/status ("Groups:"), which is racy against pid reuse but only ever narrows
//     access (a vanished pid yields no groups). getgrouplist() is not used: it reads the
//     group database (maybe over the network, blocking the supervisor) and states configured
//     membership, not the groups the peer process actually holds.
//
// The socket path: its directory must not be writable by untrusted users (systemd's
// RuntimeDirectory=pkmd is owned by the service user), since chmod/chown act on the path.
// A stale socket (nothing listening, e.g. after a crash) is replaced; a live one, or a
// path that is not a socket, is an error. On destruction the socket is unlinked if the path
// still names the socket this server created.
#include <sys/types.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pkmd/daemon/protocol.hpp"

namespace pkmd::daemon {

struct ControlServerConfig {
  std::string path = "/run/pkmd/pkmd.sock";    // the daemon passes $RUNTIME_DIRECTORY/pkmd.sock
  std::optional<gid_t> group;                  // owner group of the socket and the allowed peer group
  mode_t mode = 0660;                          // permissions of the socket file
  std::size_t max_line_bytes = kMaxLineBytes;  // a request line without its '\n'
  std::size_t max_clients = 16;                // sessions served at once
  // Connections accepted beyond max_clients, each for one request within spare_timeout: stop,
  // disable and status are answered (idle sessions must not lock the machine's stop out),
  // anything else is told busy; then closed. Beyond these, busy at once.
  std::size_t spare_clients = 4;
  std::chrono::milliseconds spare_timeout{2'000};
  // Output queued for one client: above half of it, its further requests wait (back-pressure).
  std::size_t max_output_bytes = 256 * 1024;
  // A subscriber's samples queued at most (then dropped for it, counted); its events and
  // timing lines may take half of the rest, so that a reply to its own request still fits.
  std::size_t stream_buffer_bytes = 128 * 1024;
  int backlog = 16;  // listen() backlog
  // A client that sends nothing for this long is closed, so that forgotten connections (an
  // idle `nc`, a crashed client's half-open socket) cannot hold every slot; so is any client
  // whose queued output has not moved for this long. 0: never.
  // pkmctl --wait polls several times a second and is never idle.
  std::chrono::milliseconds idle_timeout{60'000};
  // The time idleness is judged by; empty: steady_clock. Tests pass a fake one.
  std::function<std::chrono::steady_clock::time_point()> clock;
};

// A group given by name or number ("pkmd", "1234"): its gid, or a message saying why not.
// Reads the group database (getgrnam_r): call it at start-up, not in the loop.
Result<gid_t, std::string> resolve_group(std::string_view name_or_gid);

// Who is on the other end of a connection (from the kernel at connect()).
struct Peer {
  pid_t pid = 0;
  uid_t uid = 0;
  gid_t gid = 0;
};

// Events worth a log line (the daemon routes them to spdlog); none is on the RT thread. Those
// a client causes at will (all but accepted and closed) are passed on 5 times per kind in 10 s;
// the rest of that window are counted and passed on as one event once it is over ("N more like
// this in the last 10.0 s, not logged one by one (refused N connections or requests in all);
// the last: ..."), so that a flood cannot fill the journal and push a fault's line out of it.
enum class ServerEventKind {
  accepted,           // a client was admitted
  refused,            // a peer failed the credentials check
  busy,               // a client over the limits was turned away (the daemon logs it as a warning)
  line_too_long,      // a client sent an oversized line (and was closed)
  output_overflow,    // a client took none of its queued replies for the idle timeout (and was dropped)
  closed,             // a client disconnected or was closed
  handler_exception,  // the handler threw; the client got `internal`
  stream_stalled,     // a subscriber took no stream data for the idle timeout (and was closed)
  error               // a syscall failed (message says which)
};
struct ServerEvent {
  ServerEventKind kind;
  Peer peer;            // zero for `error`
  std::string message;  // human-readable
};

// A subscriber as stats report it.
struct SubscriberInfo {
  pid_t pid = 0;
  std::uint32_t decimation = 0;
  std::uint64_t lost_samples = 0, lost_events = 0;  // since it subscribed
  std::size_t queued_bytes = 0;
};

class ControlServer {
 public:
  // The daemon's answer to one valid request: a complete reply built with ok_reply() or
  // error_reply(); the server sets its "id". If it throws or returns something that is not an
  // object with a boolean "ok", the client gets `internal` (the server does not die).
  using Handler = std::function<nlohmann::json(const Request&)>;
  using EventSink = std::function<void(const ServerEvent&)>;

  // Creates, binds and listens. Errors (path too long, in use by a live server, not a socket,
  // permissions, chown to the group) are returned with the path and errno text.
  static Result<std::unique_ptr<ControlServer>, std::string> open(ControlServerConfig config, Handler handler,
                                                                  EventSink events = {});

  ~ControlServer();  // closes every client and unlinks the socket (if still ours)
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // One round: waits at most `timeout_ms` (0: do not wait, -1: until something happens) for
  // activity, then accepts, reads, answers and writes whatever is ready, without blocking.
  // Returns the number of requests answered (valid or not). EINTR returns 0.
  std::size_t run_once(int timeout_ms);

  // run_once(poll_ms) until `stop` is set (from any thread or a signal handler).
  void run(const std::atomic<bool>& stop, int poll_ms = 100);

  // The peer whose request the handler is answering now; null outside the handler.
  const Peer* current_peer() const noexcept;

  // In the handler: the client it answers subscribes (every `decimation`-th cycle's sample,
  // >= 1) or unsubscribes (0), in effect once its reply is queued and only if that reply is
  // ok. Outside the handler: nothing.
  void set_current_subscription(std::uint32_t decimation) noexcept;
  // In the handler: the decimation the client it answers streams at now (0: none).
  std::uint32_t current_subscription() const noexcept;
  // Whether any subscriber takes the sample of this cycle (the caller builds its line only then).
  bool wants_sample(std::uint64_t cycle) const noexcept;
  bool has_subscribers() const noexcept;
  // A '\n'-terminated stream line: a sample to the subscribers whose decimation divides
  // `cycle`; an event (or timing) line to every subscriber. Never blocks; never throws on a
  // full client (the line is dropped for it and counted).
  void publish_sample(std::uint64_t cycle, std::string_view line);
  void publish_event(std::string_view line);
  std::vector<SubscriberInfo> subscribers() const;
  // From inside the handler's long work (a trajectory file being checked, a flight record
  // being written: the daemon's keep-alive), what must never wait behind it: accepts new
  // connections and, on every connection but the one whose request is being answered, answers
  // the requests answered when every slot is taken (stop, disable, status) while they come
  // first in its input, in order; the first other request and everything after it wait for
  // the normal rounds, so that no connection's replies change order. Never blocks (one
  // poll() with no timeout). Not nested: inside it (its own handler calls), it does nothing.
  // Returns the requests answered.
  std::size_t serve_urgent();
  // Writes what is queued to every client as far as its socket takes it, without reading,
  // accepting or waiting: for a caller that publishes from inside a long step (a file being
  // checked, a flight record being written), so that its subscribers are not left to lose
  // samples until the next round.
  void flush();
  std::size_t stream_buffer_bytes() const noexcept;

  std::size_t client_count() const noexcept;
  const std::string& path() const noexcept;
  // The listening socket, for a caller that wants to poll it together with other fds.
  int listen_fd() const noexcept;

  // Whether a peer with these credentials may use the socket; the policy of accept(),
  // exposed for tests. `groups` are the peer's supplementary groups.
  static bool peer_allowed(uid_t uid, gid_t gid, const gid_t* groups, std::size_t n_groups, uid_t self_uid,
                           std::optional<gid_t> group) noexcept;

 private:
  struct Impl;
  explicit ControlServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace pkmd::daemon
