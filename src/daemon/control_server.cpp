// SPDX-License-Identifier: Apache-2.0
// The control socket server (see control_server.hpp for the policy). Single-threaded,
// poll()-driven, every socket non-blocking; all buffers bounded by the config.
#include "pkmd/daemon/control_server.hpp"

#include <fcntl.h>
#include <grp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <system_error>
#include <tuple>
#include <utility>
#include <vector>

#include "pkmd/common/quoted_text.hpp"
#include "pkmd/common/unique_fd.hpp"

namespace pkmd::daemon {

using nlohmann::json;

namespace {

using Fd = UniqueFd;

std::string errno_text(int e) { return std::generic_category().message(e); }

std::string sys_error(const std::string& what, const std::string& path, int e) {
  return what + " " + path + ": " + errno_text(e);
}

// Per client: bytes read this round at most, so that one pipelining client cannot starve
// the others inside a round (the rest waits in the kernel for the next round).
constexpr std::size_t kReadChunk = 16 * 1024;
constexpr int kReadChunksPerRound = 8;
// Connections accepted in one round; more wait in the backlog for the next.
constexpr int kAcceptsPerRound = 64;
// After EMFILE/ENFILE the listening socket stays readable; without a pause poll() would spin.
constexpr auto kAcceptPause = std::chrono::milliseconds(100);
// Unread input discarded before closing a client, so that it sees EOF after our last reply
// rather than a reset (a Unix socket reports ECONNRESET when closed with unread data).
constexpr std::size_t kDrainBeforeClose = 256 * 1024;
// Warnings a client can cause at will (turned away, refused, a line too long, ...): the first
// kToldPerWindow of a kind in kWarningWindow are told one by one, the rest counted and summed
// up once the window is over, so that a connect flood cannot push a fault's line out of the
// journal (journald drops a service's messages beyond its rate limit).
constexpr std::size_t kToldPerWindow = 5;
constexpr auto kWarningWindow = std::chrono::seconds(10);
constexpr std::size_t kEventKinds = static_cast<std::size_t>(ServerEventKind::error) + 1;
// Bytes read from one client per serve_urgent() call: enough for a few request lines.
constexpr int kUrgentReadChunks = 1;

bool fill_sockaddr(const std::string& path, sockaddr_un& addr) {
  std::memset(&addr, 0, sizeof addr);
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof addr.sun_path || path.find('\0') != std::string::npos) return false;
  std::memcpy(addr.sun_path, path.data(), path.size());
  return true;
}

// Supplementary groups of the peer at connect() time.
std::vector<gid_t> peer_groups(int fd, pid_t pid) {
  std::vector<gid_t> groups(32);
  for (int attempt = 0; attempt < 4; ++attempt) {
    socklen_t len = static_cast<socklen_t>(groups.size() * sizeof(gid_t));
    if (::getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &len) == 0) {
      groups.resize(len / sizeof(gid_t));
      return groups;
    }
    if (errno == ERANGE) {  // len now holds the size needed
      groups.resize(len / sizeof(gid_t) + 1);
      continue;
    }
    break;  // ENOPROTOOPT: a kernel before 4.13
  }
  // Fallback: the "Groups:" line of /proc/<pid>/status. A pid not visible here (0: another
  // pid namespace) or gone yields no groups, which only narrows access.
  groups.clear();
  if (pid <= 0) return groups;
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("Groups:", 0) != 0) continue;
    std::istringstream in(line.substr(7));
    unsigned long g = 0;
    while (in >> g) groups.push_back(static_cast<gid_t>(g));
    break;
  }
  return groups;
}

struct Client {
  Fd fd;
  Peer peer;
  std::string in;            // bytes read, not yet consumed
  std::size_t scanned = 0;   // prefix of `in` known to hold no '\n'
  std::string out;           // replies queued
  std::size_t out_sent = 0;  // prefix of `out` already written
  bool closing = false;      // read nothing more; close once `out` is written
  // The peer shut its side (EOF): read nothing more. A non-subscriber is closed once what it
  // sent is answered; a subscriber keeps streaming (`nc -N`, socat half-close after a request).
  bool eof = false;
  bool dead = false;         // remove at the end of the round
  std::string close_reason;  // for the `closed` event
  // Connect, or the last complete request: bytes alone do not count, or a client sending one
  // byte a minute would keep its slot for ever.
  std::chrono::steady_clock::time_point last_heard{};
  bool spare = false;  // admitted over max_clients: one request, only those answered_when_full()
  // Its next line is not one serve_urgent() answers: read no more of it during the handler's
  // long work (its lines are answered in order once that is done).
  bool urgent_blocked = false;
  // The telemetry stream (subscribe): every decimation-th cycle's sample; 0: not subscribed.
  std::uint32_t decimation = 0;
  std::uint64_t lost_samples = 0, lost_events = 0;  // since the last "lost" line it was sent
  std::uint64_t total_lost_samples = 0, total_lost_events = 0;
  // The last time its socket took bytes, or had nothing left to take: output that has not
  // moved for the idle timeout closes any client (a subscriber is idle when it takes nothing).
  std::chrono::steady_clock::time_point last_taken{};

  std::size_t pending() const noexcept { return out.size() - out_sent; }
  // What is written is dropped from the front once it is most of the buffer: a subscriber
  // that always has something queued would otherwise grow `out` without bound.
  void compact() {
    if (out_sent >= 64 * 1024 && out_sent * 2 >= out.size()) {
      out.erase(0, out_sent);
      out_sent = 0;
    }
  }
};

// Writes a short reply to a socket about to be closed, best effort and without blocking: the
// socket buffer of a fresh connection always has room for it.
void send_once(int fd, const std::string& line) {
  std::size_t off = 0;
  while (off < line.size()) {
    const ssize_t n = ::send(fd, line.data() + off, line.size() - off, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      return;
    }
  }
}

void drain(int fd) {
  char buf[4096];
  std::size_t total = 0;
  while (total < kDrainBeforeClose) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0) {
      total += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      return;
    }
  }
}

// What a spare connection (every session taken) is answered, and what serve_urgent() answers
// while the handler is busy with another request: what must always reach the machine, and the
// status that shows it did.
bool answered_when_full(const Command& c) {
  return std::holds_alternative<cmd::Stop>(c) || std::holds_alternative<cmd::Disable>(c) ||
         std::holds_alternative<cmd::Status>(c);
}

// The handler's reply, checked: an object with a boolean "ok".
bool well_formed(const json& reply) {
  if (!reply.is_object()) return false;
  const auto ok = reply.find("ok");
  return ok != reply.end() && ok->is_boolean();
}

// The server's own replies (busy, line_too_long, malformed lines, permission, internal) say the
// protocol as the daemon's do; a handler's reply is sent as the handler built it (pkmd's say
// it), so that a stand-in of an older daemon can still be one.
json server_error(ErrorCode code, const std::string& message, json id = nullptr) {
  json reply = error_reply(code, message, std::move(id));
  reply["protocol"] = kProtocolVersion;
  return reply;
}
json server_error(const RequestError& e) {
  json reply = error_reply(e);
  reply["protocol"] = kProtocolVersion;
  return reply;
}

// A reply line within kMaxReplyBytes: one the handler built longer (a bug: every message bounds
// what it quotes) is replaced by an internal error saying so, never sent whole.
std::string reply_line(const json& reply) {
  std::string line = serialize_line(reply);
  if (line.size() <= kMaxReplyBytes) return line;
  const std::size_t n = line.size() - 1;
  json id = reply.is_object() && reply.contains("id") ? reply["id"] : json(nullptr);
  return serialize_line(server_error(ErrorCode::internal,
                                     "the reply was " + std::to_string(n) + " bytes, more than the " +
                                         std::to_string(kMaxReplyBytes) + " a reply may have; not sent",
                                     std::move(id)));
}

}  // namespace

struct ControlServer::Impl {
  ControlServerConfig cfg;
  Handler handler;
  EventSink events;
  Fd listen;
  dev_t dev = 0;  // identity of the socket file we created, so that we unlink only ours
  ino_t ino = 0;
  bool created = false;
  uid_t self_uid = 0;
  std::vector<std::unique_ptr<Client>> clients;
  std::vector<pollfd> pfds;
  std::vector<char> scratch = std::vector<char>(kReadChunk);
  std::chrono::steady_clock::time_point accept_paused_until{};
  const Peer* current_peer = nullptr;
  const Client* current_client = nullptr;  // whose request the handler answers
  std::size_t answered = 0;                // in this round
  bool in_urgent = false;                  // inside serve_urgent(): no second one nested
  std::vector<pollfd> urgent_pfds;         // serve_urgent()'s own (pfds is indexed by run_once)
  std::vector<Client*> urgent_clients;
  // Per event kind: the warning window (kToldPerWindow told, the rest counted).
  struct Throttle {
    std::chrono::steady_clock::time_point since{};
    std::size_t told = 0;
    std::uint64_t untold = 0;
    Peer last_peer{};
    std::string last;  // the last message not told
  };
  std::array<Throttle, kEventKinds> throttles{};
  // The handler's subscribe/unsubscribe of the client it answers: taken into effect after its
  // reply is queued, so that the reply comes before the first stream line.
  std::optional<std::uint32_t> subscription_request;

  std::chrono::steady_clock::time_point now() const {
    return cfg.clock ? cfg.clock() : std::chrono::steady_clock::now();
  }

  void emit_now(ServerEventKind kind, const Peer& peer, std::string message) {
    if (!events) return;
    try {
      events(ServerEvent{kind, peer, std::move(message)});
    } catch (...) {
      // A failing log sink must not take the control socket down with it.
    }
  }

  // What a client causes (every kind but accepted and closed, which the daemon logs at debug
  // level) is told kToldPerWindow times per window, then summed up (flush_throttles).
  void emit(ServerEventKind kind, const Peer& peer, std::string message) {
    if (kind == ServerEventKind::accepted || kind == ServerEventKind::closed) {
      emit_now(kind, peer, std::move(message));
      return;
    }
    Throttle& th = throttles[static_cast<std::size_t>(kind)];
    const auto t = now();
    if (th.told == 0 || t - th.since >= kWarningWindow) {
      summarize(kind, t);
      th.since = t;
    }
    if (th.told < kToldPerWindow) {
      ++th.told;
      emit_now(kind, peer, std::move(message));
      return;
    }
    ++th.untold;
    th.last_peer = peer;
    th.last = std::move(message);
  }

  // The count of a kind's warnings not told in its window, once the window is over.
  void summarize(ServerEventKind kind, std::chrono::steady_clock::time_point t) {
    Throttle& th = throttles[static_cast<std::size_t>(kind)];
    if (th.untold > 0) {
      const double secs = std::chrono::duration<double>(t - th.since).count();
      char span[32];
      std::snprintf(span, sizeof span, "%.1f", secs);
      std::string m = std::to_string(th.untold) + " more like this in the last " + span + " s, not logged one by one";
      m += kind == ServerEventKind::busy || kind == ServerEventKind::refused
               ? " (refused " + std::to_string(th.told + th.untold) + " connections or requests in all)"
               : "";
      m += "; the last: " + th.last;
      emit_now(kind, th.last_peer, std::move(m));
    }
    th.told = 0;
    th.untold = 0;
    th.last.clear();
  }

  void flush_throttles() {
    const auto t = now();
    for (std::size_t k = 0; k < kEventKinds; ++k)
      if (throttles[k].untold > 0 && t - throttles[k].since >= kWarningWindow)
        summarize(static_cast<ServerEventKind>(k), t);
  }

  void unlink_if_ours() {
    if (!created) return;
    created = false;
    struct stat st {};
    if (::lstat(cfg.path.c_str(), &st) == 0 && S_ISSOCK(st.st_mode) && st.st_dev == dev && st.st_ino == ino) {
      if (::unlink(cfg.path.c_str()) != 0) emit(ServerEventKind::error, {}, sys_error("unlink", cfg.path, errno));
    }
  }

  ~Impl() {
    clients.clear();
    unlink_if_ours();
  }

  // Above this much queued output a client's further requests wait (unread, in c.in and the
  // kernel) until it takes some: a pipelining client that reads is slowed, never dropped.
  // Samples alone (at most stream_buffer_bytes <= half) never hold a subscriber's requests.
  bool held(const Client& c) const { return c.pending() > cfg.max_output_bytes / 2; }

  // Queues a reply. Never dropped: requests are answered only while the client is not held(),
  // so its queue stays within half of max_output_bytes plus one reply plus its stream share;
  // a client that never reads is closed by the stall rule in run_once().
  void queue(Client& c, const json& reply) {
    std::string line = reply_line(reply);
    if (c.pending() == 0) c.last_taken = now();  // the stall clock starts with the first byte queued
    if (c.out_sent > 0 && c.out_sent == c.out.size()) {
      c.out.clear();
      c.out_sent = 0;
    }
    c.compact();
    c.out += line;
  }

  // A stream line for a subscriber, within `limit` bytes queued; else dropped and counted.
  // After a loss, the next line that gets through is preceded by a "lost" line saying how many.
  void offer(Client& c, std::string_view line, std::size_t limit, bool sample) {
    if (c.dead || c.closing) return;
    std::string notice;
    if (c.lost_samples != 0 || c.lost_events != 0) {
      notice = serialize_line(json{{"stream", "lost"},
                                   {"samples", c.lost_samples},
                                   {"events", c.lost_events},
                                   {"total_samples", c.total_lost_samples},
                                   {"total_events", c.total_lost_events}});
    }
    if (c.pending() + notice.size() + line.size() > limit) {
      ++(sample ? c.lost_samples : c.lost_events);
      ++(sample ? c.total_lost_samples : c.total_lost_events);
      return;
    }
    if (c.pending() == 0) {
      c.out.clear();
      c.out_sent = 0;
      c.last_taken = now();
    }
    c.compact();
    c.out += notice;
    c.out.append(line.data(), line.size());
    c.lost_samples = c.lost_events = 0;
  }

  // Events and timing lines may fill half of what is left beyond the samples' share, so
  // that a reply to the subscriber's own request still fits after them.
  std::size_t event_limit() const {
    return cfg.stream_buffer_bytes + (cfg.max_output_bytes - cfg.stream_buffer_bytes) / 2;
  }

  void apply_subscription(Client& c) {
    if (!subscription_request) return;
    c.decimation = *subscription_request;
    c.last_taken = now();
    subscription_request.reset();
  }

  json answer(Client& c, std::string_view line) { return answer(c, parse_request(line)); }

  json answer(Client& c, const ParseResult& parsed) {
    if (!parsed.ok()) return server_error(parsed.error());
    const Request& req = parsed.value();
    if (c.spare && !answered_when_full(req.command)) {
      emit(ServerEventKind::busy, c.peer,
           "pid " + std::to_string(c.peer.pid) + " turned away: " + command_name(req.command) + " while all " +
               std::to_string(cfg.max_clients) + " sessions are taken (only stop, disable and status are answered)");
      return server_error(ErrorCode::busy, full_message(), req.id);
    }
    json reply;
    // Saved: serve_urgent() answers another client from inside a handler's long work.
    const Peer* const outer_peer = current_peer;
    const Client* const outer_client = current_client;
    current_peer = &c.peer;
    current_client = &c;
    try {
      reply = handler ? handler(req) : server_error(ErrorCode::internal, "no handler");
    } catch (const std::exception& e) {
      // what() may quote outside text (a parser's token): bounded and escaped, as every such text.
      const std::string what = quoted_text(e.what(), 200);
      emit(ServerEventKind::handler_exception, c.peer, "handler threw: " + what);
      reply = server_error(ErrorCode::internal, "the daemon failed to answer: " + what);
    } catch (...) {
      emit(ServerEventKind::handler_exception, c.peer, "handler threw a non-exception");
      reply = server_error(ErrorCode::internal, "the daemon failed to answer");
    }
    current_peer = outer_peer;
    current_client = outer_client;
    if (!well_formed(reply) || !reply.value("ok", false)) subscription_request.reset();
    if (!well_formed(reply)) reply = server_error(ErrorCode::internal, "the daemon returned a malformed reply");
    reply["id"] = req.id;
    return reply;
  }

  std::string full_message() const {
    return "too many clients (" + std::to_string(cfg.max_clients) +
           "); only stop, disable and status are answered now; try again later";
  }

  // One request answered: the client is not idle; a spare connection has had its one.
  void answered_one(Client& c) {
    ++answered;
    c.last_heard = now();
    if (c.spare) {
      c.closing = true;
      c.close_reason = "over the session limit: one request";
    }
  }

  void too_long(Client& c) {
    emit(ServerEventKind::line_too_long, c.peer,
         "client pid " + std::to_string(c.peer.pid) + " sent a line over " + std::to_string(cfg.max_line_bytes) +
             " bytes; closed");
    queue(c, server_error(ErrorCode::line_too_long,
                          "request line longer than " + std::to_string(cfg.max_line_bytes) + " bytes; closing"));
    c.closing = true;
    c.close_reason = "line too long";
  }

  // Answers the complete lines in c.in while the client is not held(); at EOF a final
  // unterminated line too. What is held back stays in c.in for a later round. `urgent_only`
  // (serve_urgent): only while the next line is one answered_when_full() names; the first
  // other one and everything after it wait, in order, for the normal rounds.
  void process_lines(Client& c, bool at_eof, bool urgent_only = false) {
    if (!urgent_only) c.urgent_blocked = false;
    std::size_t consumed = 0;
    // The line [from, from + len) answered, unless urgent_only and it must wait (false).
    const auto take = [&](std::size_t from, std::size_t len) {
      const ParseResult parsed = parse_request(std::string_view(c.in).substr(from, len));
      if (urgent_only && parsed.ok() && !answered_when_full(parsed.value().command)) {
        c.urgent_blocked = true;
        return false;
      }
      queue(c, answer(c, parsed));
      apply_subscription(c);
      answered_one(c);
      return true;
    };
    while (!c.closing && !c.dead && !held(c)) {
      const std::size_t nl = c.in.find('\n', std::max(c.scanned, consumed));
      if (nl == std::string::npos) {
        c.scanned = c.in.size();
        const std::size_t partial = c.in.size() - consumed;
        if (partial > cfg.max_line_bytes) {
          too_long(c);
        } else if (at_eof && partial > 0) {
          // Lenient with `printf '{"cmd":"status"}' | nc -U`: EOF ends the last line.
          if (take(consumed, partial)) consumed = c.in.size();
        }
        break;
      }
      const std::size_t len = nl - consumed;
      if (len > cfg.max_line_bytes) {
        too_long(c);
        break;
      }
      if (!take(consumed, len)) break;
      consumed = nl + 1;
    }
    if (c.closing || c.dead) {
      c.in.clear();
      c.scanned = 0;
      return;
    }
    c.in.erase(0, consumed);
    c.scanned = c.scanned > consumed ? c.scanned - consumed : 0;
    // After EOF, once all it sent is answered: a non-subscriber is done; a subscriber streams on.
    if (at_eof && c.in.empty() && c.decimation == 0) {
      c.closing = true;
      if (c.close_reason.empty()) c.close_reason = "peer closed";
    }
  }

  void read_from(Client& c, bool urgent_only = false) {
    bool eof = false;
    const int chunks = urgent_only ? kUrgentReadChunks : kReadChunksPerRound;
    for (int chunk = 0; chunk < chunks && !c.closing && !c.dead && !held(c) && !(urgent_only && c.urgent_blocked);
         ++chunk) {
      const ssize_t n = ::recv(c.fd.get(), scratch.data(), scratch.size(), MSG_DONTWAIT);
      if (n > 0) {
        c.in.append(scratch.data(), static_cast<std::size_t>(n));
        // Frame as we go: a line over the limit is refused after at most one more chunk.
        process_lines(c, false, urgent_only);
        continue;
      }
      if (n == 0) {
        eof = true;
        break;
      }
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      c.dead = true;
      c.close_reason = "recv: " + errno_text(errno);
      return;
    }
    if (eof) {
      c.eof = true;
      process_lines(c, true, urgent_only);
    }
  }

  void write_to(Client& c) {
    while (c.pending() > 0 && !c.dead) {
      const ssize_t n = ::send(c.fd.get(), c.out.data() + c.out_sent, c.pending(), MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        c.out_sent += static_cast<std::size_t>(n);
        c.last_taken = now();
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
      c.dead = true;
      c.close_reason = n < 0 ? "send: " + errno_text(errno) : "send returned 0";
      return;
    }
    c.compact();
    if (c.pending() == 0) {
      c.out.clear();
      c.out_sent = 0;
      if (c.closing) {
        drain(c.fd.get());
        c.dead = true;
      }
    }
  }

  // Sessions and spare connections held now; the dead ones (to be removed at the end of the
  // round) hold nothing.
  std::pair<std::size_t, std::size_t> slots_taken() const {
    std::size_t sessions = 0, spares = 0;
    for (const auto& k : clients) {
      if (k->dead) continue;
      ++(k->spare ? spares : sessions);
    }
    return {sessions, spares};
  }

  // Before a connection is turned away for want of a slot: the clients whose peer has hung up
  // (POLLHUP: both directions shut) are answered what they sent and let go, so that connections
  // already closed (a connect-and-close flood) do not hold the slots until the next round.
  // Its own vectors (allocated only when every slot is taken): a request answered here may be
  // a long one whose keep-alive runs serve_urgent(), which accepts and reaps in turn.
  void reap_hung_up() {
    std::vector<pollfd> fds;
    std::vector<Client*> of;
    for (const auto& c : clients) {
      if (c->dead || c.get() == current_client) continue;
      fds.push_back(pollfd{c->fd.get(), 0, 0});  // POLLHUP and POLLERR are always reported
      of.push_back(c.get());
    }
    if (fds.empty()) return;
    if (::poll(fds.data(), static_cast<nfds_t>(fds.size()), 0) <= 0) return;
    for (std::size_t i = 0; i < of.size(); ++i) {
      Client& c = *of[i];
      if (!(fds[i].revents & (POLLHUP | POLLERR | POLLNVAL)) || c.dead) continue;
      if (!c.closing && !c.eof && !held(c)) read_from(c, in_urgent);
      if (!c.dead && !c.closing && !held(c) && (!c.in.empty() || c.eof)) process_lines(c, c.eof, in_urgent);
      // Nothing can be delivered to it; what it sent is answered (acted on), or waits in order
      // behind a request that is being answered now.
      if (!c.dead && (c.closing || (c.eof && c.in.empty()))) {
        c.dead = true;
        if (c.close_reason.empty()) c.close_reason = "peer hung up";
      }
    }
  }

  void accept_all() {
    for (int i = 0; i < kAcceptsPerRound; ++i) {
      const int fd = ::accept4(listen.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        const int e = errno;
        if (e == EAGAIN || e == EWOULDBLOCK) return;
        if (e == EINTR || e == ECONNABORTED || e == EPROTO) continue;  // that connection is gone; next
        if (e == EMFILE || e == ENFILE || e == ENOBUFS || e == ENOMEM) {
          accept_paused_until = std::chrono::steady_clock::now() + kAcceptPause;
          emit(ServerEventKind::error, {}, "accept on " + cfg.path + ": " + errno_text(e) + "; pausing accepts");
          return;
        }
        emit(ServerEventKind::error, {}, "accept on " + cfg.path + ": " + errno_text(e));
        return;
      }
      Fd conn(fd);
      // Closed by its peer before it sent anything (connect and close): nothing to answer,
      // no slot taken, nothing logged.
      char first = 0;
      if (::recv(conn.get(), &first, 1, MSG_PEEK | MSG_DONTWAIT) == 0) continue;
      ucred cred{};
      socklen_t len = sizeof cred;
      if (::getsockopt(conn.get(), SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0 || len != sizeof cred) {
        emit(ServerEventKind::error, {}, "SO_PEERCRED on " + cfg.path + ": " + errno_text(errno) + "; closed");
        continue;
      }
      const Peer peer{cred.pid, cred.uid, cred.gid};
      const std::vector<gid_t> groups = peer_groups(conn.get(), cred.pid);
      if (!peer_allowed(cred.uid, cred.gid, groups.data(), groups.size(), self_uid, cfg.group)) {
        std::string why = "uid " + std::to_string(cred.uid) + " (gid " + std::to_string(cred.gid) +
                          ") is not allowed on this socket: it needs uid 0, uid " + std::to_string(self_uid);
        why += cfg.group ? " or group " + std::to_string(*cfg.group) : std::string(" (no group configured)");
        emit(ServerEventKind::refused, peer, "pid " + std::to_string(cred.pid) + ": " + why);
        send_once(conn.get(), reply_line(server_error(ErrorCode::permission_denied, why)));
        drain(conn.get());
        continue;
      }
      // Every time they are all taken (a poll of at most max_clients + spare_clients sockets):
      // in a flood, the connections accepted a moment ago have hung up by the next one.
      auto [sessions, spares] = slots_taken();
      if (sessions >= cfg.max_clients && spares >= cfg.spare_clients) {
        reap_hung_up();
        std::tie(sessions, spares) = slots_taken();
      }
      const bool over = sessions >= cfg.max_clients;
      if (over && spares >= cfg.spare_clients) {
        emit(ServerEventKind::busy, peer,
             "pid " + std::to_string(cred.pid) + " turned away: " + std::to_string(sessions) + " sessions and " +
                 std::to_string(spares) + " spare connections taken");
        send_once(conn.get(),
                  reply_line(server_error(
                      ErrorCode::busy, "too many clients (" + std::to_string(cfg.max_clients) + "); try again later")));
        drain(conn.get());
        continue;
      }
      auto c = std::make_unique<Client>();
      c->fd = std::move(conn);
      c->peer = peer;
      c->last_heard = now();
      c->last_taken = c->last_heard;
      c->spare = over;
      emit(ServerEventKind::accepted, peer,
           "client pid " + std::to_string(peer.pid) + " uid " + std::to_string(peer.uid) + " connected" +
               (over ? " over the session limit (one request: stop, disable or status)" : ""));
      clients.push_back(std::move(c));
    }
  }

  std::size_t run_once(int timeout_ms) {
    answered = 0;
    const auto wall = std::chrono::steady_clock::now();
    const bool accepting = wall >= accept_paused_until;
    if (!accepting) {
      const auto left = std::chrono::ceil<std::chrono::milliseconds>(accept_paused_until - wall).count();
      if (timeout_ms < 0 || left < timeout_ms) timeout_ms = static_cast<int>(left);
    }
    pfds.clear();
    pfds.push_back(pollfd{listen.get(), static_cast<short>(accepting ? POLLIN : 0), 0});
    for (const auto& c : clients) {
      short ev = 0;
      if (!c->closing && !c->eof && !held(*c)) ev |= POLLIN;
      if (c->pending() > 0) ev |= POLLOUT;
      pfds.push_back(pollfd{c->fd.get(), ev, 0});
    }
    const int n = ::poll(pfds.data(), static_cast<nfds_t>(pfds.size()), timeout_ms);
    if (n < 0) {
      if (errno != EINTR) emit(ServerEventKind::error, {}, "poll: " + errno_text(errno));
      return 0;
    }
    // Clients first, then new connections. Only those polled: a handler's serve_urgent() may
    // accept more meanwhile (pfds does not index them).
    const std::size_t polled = pfds.size() - 1;
    for (std::size_t i = 0; i < polled; ++i) {
      Client& c = *clients[i];
      const short re = pfds[i + 1].revents;
      if (re & POLLNVAL) {
        c.dead = true;
        c.close_reason = "invalid descriptor";
        continue;
      }
      // POLLHUP/POLLERR are read too: the data a client sent before hanging up still counts.
      if ((re & (POLLIN | POLLHUP | POLLERR)) && !c.closing && !c.eof && !held(c)) read_from(c);
      if (!c.dead) write_to(c);  // answers go out at once, not one poll later
      // Lines held back while its output was above the threshold, now that it has drained.
      if (!c.dead && !c.closing && !held(c) && (!c.in.empty() || c.eof)) {
        process_lines(c, c.eof);
        if (!c.dead) write_to(c);
      }
      // The peer is gone (POLLHUP: both directions shut): what is queued or still to be
      // answered cannot be delivered, and a hung-up socket would make every poll return at once.
      if (!c.dead && (c.closing || c.eof) && (re & (POLLHUP | POLLERR))) {
        c.dead = true;
        if (c.close_reason.empty()) c.close_reason = "peer hung up";
      }
    }
    if (accepting && (pfds[0].revents & POLLIN)) accept_all();
    const auto t = now();
    for (auto& c : clients) {
      if (c->dead) continue;
      // Whatever it is (subscriber or not, closing or not): output that has not moved for the
      // idle timeout closes it, or it would hold its slot and its queue for ever.
      if (c->pending() == 0) c->last_taken = t;
      if (cfg.idle_timeout.count() > 0 && c->pending() > 0 && t - c->last_taken > cfg.idle_timeout) {
        if (c->decimation != 0) {
          emit(ServerEventKind::stream_stalled, c->peer,
               "subscriber pid " + std::to_string(c->peer.pid) + " took no stream data for " +
                   std::to_string(cfg.idle_timeout.count()) + " ms (" + std::to_string(c->total_lost_samples) +
                   " samples lost); closed");
          c->close_reason = "stream stalled";
        } else {
          emit(ServerEventKind::output_overflow, c->peer,
               "client pid " + std::to_string(c->peer.pid) + " took none of its " + std::to_string(c->pending()) +
                   " queued bytes for " + std::to_string(cfg.idle_timeout.count()) + " ms; dropped");
          c->close_reason = "output stalled";
        }
        c->dead = true;
        continue;
      }
      if (c->closing) continue;
      if (c->spare && t - c->last_heard > cfg.spare_timeout) {
        emit(ServerEventKind::busy, c->peer,
             "pid " + std::to_string(c->peer.pid) + " turned away: no request within " +
                 std::to_string(cfg.spare_timeout.count()) + " ms while all sessions are taken");
        queue(*c, server_error(ErrorCode::busy, full_message()));
        c->closing = true;
        c->close_reason = "over the session limit: no request";
      } else if (c->decimation == 0 && !c->spare && cfg.idle_timeout.count() > 0 && c->pending() == 0 &&
                 t - c->last_heard > cfg.idle_timeout) {
        c->dead = true;
        c->close_reason = "idle for " + std::to_string(cfg.idle_timeout.count()) + " ms";
      }
    }
    const auto dead = std::stable_partition(clients.begin(), clients.end(), [](const auto& c) { return !c->dead; });
    for (auto it = dead; it != clients.end(); ++it) {
      emit(ServerEventKind::closed, (*it)->peer,
           "client pid " + std::to_string((*it)->peer.pid) + " closed" +
               ((*it)->close_reason.empty() ? std::string() : ": " + (*it)->close_reason));
    }
    clients.erase(dead, clients.end());
    flush_throttles();
    return answered;
  }

  // See ControlServer::serve_urgent.
  std::size_t serve_urgent() {
    if (in_urgent) return 0;
    in_urgent = true;
    const std::size_t answered_before = answered;
    const Peer* const outer_peer = current_peer;
    const Client* const outer_client = current_client;
    const std::optional<std::uint32_t> outer_subscription = subscription_request;
    subscription_request.reset();
    const auto wall = std::chrono::steady_clock::now();
    const bool accepting = wall >= accept_paused_until;
    urgent_pfds.clear();
    urgent_clients.clear();
    urgent_pfds.push_back(pollfd{listen.get(), static_cast<short>(accepting ? POLLIN : 0), 0});
    for (const auto& c : clients) {
      if (c->dead || c->closing || c->eof || c->urgent_blocked || held(*c) || c.get() == outer_client) continue;
      urgent_pfds.push_back(pollfd{c->fd.get(), POLLIN, 0});
      urgent_clients.push_back(c.get());
    }
    if (::poll(urgent_pfds.data(), static_cast<nfds_t>(urgent_pfds.size()), 0) > 0) {
      std::vector<Client*> ready;
      for (std::size_t i = 0; i < urgent_clients.size(); ++i)
        if (urgent_pfds[i + 1].revents != 0) ready.push_back(urgent_clients[i]);
      const bool listen_ready = (urgent_pfds[0].revents & POLLIN) != 0;
      for (Client* c : ready) {
        if (c->dead) continue;
        read_from(*c, true);
        if (!c->dead) write_to(*c);
      }
      if (listen_ready) {
        // A new connection's request (pkmctl stop connects anew) is read at once: it was sent
        // before this call, so it is answered in this one.
        const std::size_t before = clients.size();
        accept_all();
        for (std::size_t i = before; i < clients.size(); ++i) {
          Client& c = *clients[i];
          if (c.dead) continue;
          read_from(c, true);
          if (!c.dead) write_to(c);
        }
      }
    }
    current_peer = outer_peer;
    current_client = outer_client;
    subscription_request = outer_subscription;
    in_urgent = false;
    return answered - answered_before;
  }
};

bool ControlServer::peer_allowed(uid_t uid, gid_t gid, const gid_t* groups, std::size_t n_groups, uid_t self_uid,
                                 std::optional<gid_t> group) noexcept {
  if (uid == 0 || uid == self_uid) return true;
  if (!group) return false;
  if (gid == *group) return true;
  return groups != nullptr && std::find(groups, groups + n_groups, *group) != groups + n_groups;
}

Result<gid_t, std::string> resolve_group(std::string_view name_or_gid) {
  if (name_or_gid.empty()) return std::string("empty group name");
  unsigned long long g = 0;
  const auto [end, ec] = std::from_chars(name_or_gid.data(), name_or_gid.data() + name_or_gid.size(), g);
  if (ec == std::errc() && end == name_or_gid.data() + name_or_gid.size()) {
    if (g >= static_cast<unsigned long long>(static_cast<gid_t>(-1)))
      return "gid " + std::string(name_or_gid) + " out of range";
    return static_cast<gid_t>(g);
  }
  const std::string name(name_or_gid);
  long hint = ::sysconf(_SC_GETGR_R_SIZE_MAX);
  std::vector<char> buf(hint > 0 ? static_cast<std::size_t>(hint) : 4096);
  for (;;) {
    group gr{};
    group* result = nullptr;
    const int rc = ::getgrnam_r(name.c_str(), &gr, buf.data(), buf.size(), &result);
    if (rc == ERANGE && buf.size() < (1u << 20)) {
      buf.resize(buf.size() * 2);
      continue;
    }
    if (rc != 0) return "group '" + name + "': " + errno_text(rc);
    if (!result) return "group '" + name + "' does not exist";
    return result->gr_gid;
  }
}

Result<std::unique_ptr<ControlServer>, std::string> ControlServer::open(ControlServerConfig config, Handler handler,
                                                                        EventSink events) {
  auto impl = std::make_unique<Impl>();
  impl->cfg = std::move(config);
  impl->handler = std::move(handler);
  impl->events = std::move(events);
  impl->self_uid = ::geteuid();
  ControlServerConfig& cfg = impl->cfg;
  // The parser refuses lines over kMaxLineBytes itself; a larger server limit would let such
  // a line through framing and then answer it without closing.
  cfg.max_line_bytes = std::clamp<std::size_t>(cfg.max_line_bytes, 1, kMaxLineBytes);
  cfg.max_clients = std::max<std::size_t>(cfg.max_clients, 1);
  cfg.max_output_bytes = std::max<std::size_t>(cfg.max_output_bytes, 4096);
  cfg.stream_buffer_bytes = std::clamp<std::size_t>(cfg.stream_buffer_bytes, 1024, cfg.max_output_bytes / 2);

  sockaddr_un addr{};
  if (!fill_sockaddr(cfg.path, addr)) {
    return "control socket path '" + cfg.path + "' must be non-empty and shorter than " +
           std::to_string(sizeof addr.sun_path) + " bytes";
  }
  Fd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (!fd.valid()) return sys_error("socket() for", cfg.path, errno);
  // Before bind: the new file takes this mode (less the umask), so it is never wider.
  if (::fchmod(fd.get(), cfg.mode) != 0) return sys_error("fchmod on the socket for", cfg.path, errno);

  auto do_bind = [&] { return ::bind(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr); };
  if (do_bind() != 0) {
    if (errno == ENOENT || errno == EACCES) {
      const int err = errno;
      // The usual first-run mistake: /run/pkmd is made by systemd (RuntimeDirectory=pkmd).
      return sys_error("bind", cfg.path, err) + " (the socket's directory must exist and be writable: under " +
             "systemd RuntimeDirectory= makes it; otherwise choose one with --socket PATH)";
    }
    if (errno != EADDRINUSE) return sys_error("bind", cfg.path, errno);
    struct stat st {};
    if (::lstat(cfg.path.c_str(), &st) != 0) return sys_error("bind", cfg.path, EADDRINUSE);
    if (!S_ISSOCK(st.st_mode))
      return "control socket path " + cfg.path + " exists and is not a socket; not replacing it";
    // A live server accepts (or has a full backlog: EAGAIN); a stale file refuses.
    Fd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    if (!probe.valid()) return sys_error("socket() probing", cfg.path, errno);
    if (::connect(probe.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0 || errno == EAGAIN ||
        errno == EINPROGRESS) {
      return "another server is listening on " + cfg.path + " (is pkmd already running?)";
    }
    if (errno != ECONNREFUSED) return sys_error("probing the existing socket", cfg.path, errno);
    if (::unlink(cfg.path.c_str()) != 0 && errno != ENOENT)
      return sys_error("unlink the stale socket", cfg.path, errno);
    if (do_bind() != 0) return sys_error("bind", cfg.path, errno);
  }
  impl->created = true;  // from here on, failures unlink what bind created (Impl's destructor)
  struct stat st {};
  if (::lstat(cfg.path.c_str(), &st) != 0) return sys_error("stat", cfg.path, errno);
  impl->dev = st.st_dev;
  impl->ino = st.st_ino;
  if (cfg.group && ::chown(cfg.path.c_str(), static_cast<uid_t>(-1), *cfg.group) != 0)
    return sys_error("chown to group " + std::to_string(*cfg.group), cfg.path, errno);
  // After bind: exactly `mode`, whatever the umask took away.
  if (::chmod(cfg.path.c_str(), cfg.mode) != 0) return sys_error("chmod", cfg.path, errno);
  if (::listen(fd.get(), cfg.backlog) != 0) return sys_error("listen", cfg.path, errno);
  impl->listen = std::move(fd);
  return std::unique_ptr<ControlServer>(new ControlServer(std::move(impl)));
}

ControlServer::ControlServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ControlServer::~ControlServer() = default;

std::size_t ControlServer::run_once(int timeout_ms) { return impl_->run_once(timeout_ms); }

void ControlServer::run(const std::atomic<bool>& stop, int poll_ms) {
  while (!stop.load(std::memory_order_relaxed)) impl_->run_once(poll_ms);
}

const Peer* ControlServer::current_peer() const noexcept { return impl_->current_peer; }

void ControlServer::set_current_subscription(std::uint32_t decimation) noexcept {
  if (impl_->current_peer != nullptr) impl_->subscription_request = decimation;
}

std::size_t ControlServer::serve_urgent() { return impl_->serve_urgent(); }

void ControlServer::flush() {
  for (const auto& c : impl_->clients)
    if (!c->dead) impl_->write_to(*c);
}

std::uint32_t ControlServer::current_subscription() const noexcept {
  return impl_->current_client != nullptr ? impl_->current_client->decimation : 0;
}

bool ControlServer::wants_sample(std::uint64_t cycle) const noexcept {
  for (const auto& c : impl_->clients)
    if (c->decimation != 0 && cycle % c->decimation == 0 && !c->dead && !c->closing) return true;
  return false;
}

bool ControlServer::has_subscribers() const noexcept {
  for (const auto& c : impl_->clients)
    if (c->decimation != 0 && !c->dead && !c->closing) return true;
  return false;
}

void ControlServer::publish_sample(std::uint64_t cycle, std::string_view line) {
  for (const auto& c : impl_->clients)
    if (c->decimation != 0 && cycle % c->decimation == 0) impl_->offer(*c, line, impl_->cfg.stream_buffer_bytes, true);
}

void ControlServer::publish_event(std::string_view line) {
  const std::size_t limit = impl_->event_limit();
  for (const auto& c : impl_->clients)
    if (c->decimation != 0) impl_->offer(*c, line, limit, false);
}

std::vector<SubscriberInfo> ControlServer::subscribers() const {
  std::vector<SubscriberInfo> v;
  for (const auto& c : impl_->clients)
    if (c->decimation != 0)
      v.push_back(
          SubscriberInfo{c->peer.pid, c->decimation, c->total_lost_samples, c->total_lost_events, c->pending()});
  return v;
}

std::size_t ControlServer::stream_buffer_bytes() const noexcept { return impl_->cfg.stream_buffer_bytes; }
std::size_t ControlServer::client_count() const noexcept { return impl_->clients.size(); }
const std::string& ControlServer::path() const noexcept { return impl_->cfg.path; }
int ControlServer::listen_fd() const noexcept { return impl_->listen.get(); }

}  // namespace pkmd::daemon
