// SPDX-License-Identifier: Apache-2.0
// The control socket server, over real Unix sockets in a temp dir: framing, pipelining,
// limits, many and misbehaving clients, file mode, peer credentials, stale sockets, shutdown.
#include "pkmd/daemon/control_server.hpp"

#include <grp.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <fcntl.h>

#include "server_fixture.hpp"

using namespace pkmd;
using namespace pkmd::daemon;
using namespace pkmd::daemon::test;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

// The fake daemon: status says "enabled", move is refused, everything else is ok; counts calls.
struct FakeDaemon {
  std::atomic<int> calls{0};
  std::atomic<int> last_pid{0};
  const ControlServer* server = nullptr;
  std::string padding;  // makes replies big, for the slow-reader test

  ControlServer::Handler handler() {
    return [this](const Request& r) -> json {
      ++calls;
      if (std::holds_alternative<cmd::Move>(r.command))
        return error_reply(ErrorCode::not_enabled, "drives are disabled");
      if (std::holds_alternative<cmd::Status>(r.command)) {
        json data = {{"state", "enabled"}};
        if (!padding.empty()) data["padding"] = padding;
        return ok_reply(data);
      }
      if (std::holds_alternative<cmd::Reload>(r.command)) throw std::runtime_error("config exploded");
      if (std::holds_alternative<cmd::Stats>(r.command)) return json::array({1, 2});  // malformed
      return ok_reply({{"cmd", command_name(r.command)}});
    };
  }
};

ControlServerConfig config_at(const TempDir& dir) {
  ControlServerConfig c;
  c.path = dir.file("pkmd.sock");
  return c;
}

}  // namespace

TEST(ControlServer, RequestAndReplyWithIdEcho) {
  TempDir dir;
  FakeDaemon d;
  ServerThread s(config_at(dir), d.handler());
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.connected()) << std::strerror(c.connect_errno());
  const json r = c.request(R"({"cmd":"status","id":17})");
  EXPECT_EQ(r["ok"], true);
  EXPECT_EQ(r["id"], 17);
  EXPECT_EQ(r["state"], "enabled");
  const json e = c.request(R"({"cmd":"move","id":"m1","pose":[0,0,1,0,0,0]})");
  EXPECT_EQ(e["ok"], false);
  EXPECT_EQ(e["id"], "m1");
  EXPECT_EQ(e["error"]["code"], "not_enabled");
  const json n = c.request(R"({"cmd":"enable"})");
  EXPECT_EQ(n["ok"], true);
  EXPECT_TRUE(n.contains("id"));
  EXPECT_TRUE(n["id"].is_null());
  EXPECT_EQ(d.calls, 3);
}

TEST(ControlServer, InvalidRequestsAreAnsweredWithoutTheHandler) {
  TempDir dir;
  FakeDaemon d;
  ServerThread s(config_at(dir), d.handler());
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.connected());
  EXPECT_EQ(c.request("not json")["error"]["code"], "bad_request");
  EXPECT_EQ(c.request(R"({"cmd":"fly","id":3})")["error"]["code"], "unknown_command");
  EXPECT_EQ(c.request(R"({"cmd":"fly","id":3})")["id"], 3);
  EXPECT_EQ(c.request("")["error"]["code"], "bad_request");
  EXPECT_EQ(c.request("\xff\xfe\x00\x01")["error"]["code"], "bad_request");
  EXPECT_EQ(c.request(R"({"cmd":"status","extra":1})")["error"]["code"], "bad_request");
  EXPECT_EQ(d.calls, 0);
  // The connection survives bad requests.
  EXPECT_EQ(c.request(R"({"cmd":"status"})")["ok"], true);
  EXPECT_EQ(d.calls, 1);
}

TEST(ControlServer, HandlerFailuresBecomeInternalErrors) {
  TempDir dir;
  FakeDaemon d;
  EventLog log;
  ServerThread s(config_at(dir), d.handler(), log.sink());
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.connected());
  const json thrown = c.request(R"({"cmd":"reload","id":1})");
  EXPECT_EQ(thrown["error"]["code"], "internal");
  EXPECT_NE(thrown["error"]["message"].get<std::string>().find("config exploded"), std::string::npos);
  EXPECT_EQ(thrown["id"], 1);
  const json malformed = c.request(R"({"cmd":"stats","id":2})");
  EXPECT_EQ(malformed["error"]["code"], "internal");
  EXPECT_EQ(malformed["id"], 2);
  EXPECT_EQ(c.request(R"({"cmd":"status"})")["ok"], true);
  EXPECT_EQ(log.count(ServerEventKind::handler_exception), 1u);
}

TEST(ControlServer, PartialLinesSplitOverSeveralWrites) {
  TempDir dir;
  FakeDaemon d;
  ServerThread s(config_at(dir), d.handler());
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.connected());
  const std::string line = R"({"cmd":"status","id":"split"})";
  for (char ch : line) {
    ASSERT_TRUE(c.send(std::string(1, ch)));
    std::this_thread::sleep_for(1ms);  // each byte its own read on the server side
  }
  EXPECT_EQ(d.calls, 0);  // nothing answered before the '\n'
  ASSERT_TRUE(c.send("\n"));
  const auto reply = c.read_line();
  ASSERT_TRUE(reply);
  EXPECT_EQ(json::parse(*reply)["id"], "split");
  // CRLF framing (telnet, socat crlf) works too: '\r' is JSON whitespace.
  ASSERT_TRUE(c.send("{\"cmd\":\"status\",\"id\":2}\r\n"));
  EXPECT_EQ(json::parse(*c.read_line())["id"], 2);
}

TEST(ControlServer, PipelinedRequestsAreAnsweredInOrder) {
  TempDir dir;
  FakeDaemon d;
  ServerThread s(config_at(dir), d.handler());
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.connected());
  std::string batch;
  constexpr int kN = 500;
  for (int i = 0; i < kN; ++i)
    batch += (i % 7 == 3 ? R"({"cmd":"bogus","id":)" : R"({"cmd":"status","id":)") + std::to_string(i) + "}\n";
  ASSERT_TRUE(c.send(batch));
  for (int i = 0; i < kN; ++i) {
    const auto line = c.read_line();
    ASSERT_TRUE(line) << i;
    const json r = json::parse(*line);
    EXPECT_EQ(r["id"], i);
    EXPECT_EQ(r["ok"], i % 7 != 3);
  }
}

TEST(ControlServer, FinalLineWithoutNewlineIsAnsweredAtEof) {
  TempDir dir;
  FakeDaemon d;
  ServerThread s(config_at(dir), d.handler());
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.connected());
  ASSERT_TRUE(c.send(R"({"cmd":"status","id":9})"));
  ASSERT_EQ(::shutdown(c.fd(), SHUT_WR), 0);
  const auto line = c.read_line();
  ASSERT_TRUE(line);
  EXPECT_EQ(json::parse(*line)["id"], 9);
  EXPECT_TRUE(c.closed_by_server());
}

TEST(ControlServer, OversizedLineGetsLineTooLongAndIsClosed) {
  TempDir dir;
  FakeDaemon d;
  EventLog log;
  ServerThread s(config_at(dir), d.handler(), log.sink());
  {
    // No newline at all: refused once the buffered partial line passes the limit.
    TimedClient c(dir.file("pkmd.sock"));
    ASSERT_TRUE(c.connected());
    c.send(R"({"cmd":"status","id":")" + std::string(kMaxLineBytes + 100, 'a'));  // may fail once closed
    const auto line = c.read_line();
    ASSERT_TRUE(line);
    const json r = json::parse(*line);
    EXPECT_EQ(r["ok"], false);
    EXPECT_EQ(r["error"]["code"], "line_too_long");
    EXPECT_TRUE(c.closed_by_server());
  }
  {
    // A complete line over the limit, arriving in one write with a valid request after it:
    // the valid one is never answered.
    TimedClient c(dir.file("pkmd.sock"));
    ASSERT_TRUE(c.connected());
    c.send(std::string(kMaxLineBytes + 1, ' ') + "\n{\"cmd\":\"status\"}\n");
    const auto line = c.read_line();
    ASSERT_TRUE(line);
    EXPECT_EQ(json::parse(*line)["error"]["code"], "line_too_long");
    EXPECT_TRUE(c.closed_by_server());
  }
  {
    // Exactly at the limit is fine.
    TimedClient c(dir.file("pkmd.sock"));
    ASSERT_TRUE(c.connected());
    const std::string req = R"({"cmd":"status","id":1})";
    c.send(req + std::string(kMaxLineBytes - req.size(), ' ') + "\n");
    const auto line = c.read_line();
    ASSERT_TRUE(line);
    EXPECT_EQ(json::parse(*line)["ok"], true);
  }
  EXPECT_EQ(log.count(ServerEventKind::line_too_long), 2u);
  EXPECT_EQ(d.calls, 1);
}

TEST(ControlServer, SmallerConfiguredLineLimit) {
  TempDir dir;
  FakeDaemon d;
  ControlServerConfig cfg = config_at(dir);
  cfg.max_line_bytes = 64;
  ServerThread s(cfg, d.handler());
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.connected());
  EXPECT_EQ(c.request(R"({"cmd":"status","id":")" + std::string(60, 'x') + "\"}")["error"]["code"], "line_too_long");
  EXPECT_TRUE(c.closed_by_server());
}

TEST(ControlServer, TwentyConcurrentClientsAllServed) {
  TempDir dir;
  FakeDaemon d;
  ControlServerConfig cfg = config_at(dir);
  cfg.max_clients = 32;
  ServerThread s(cfg, d.handler());
  constexpr int kClients = 20, kRequests = 50;
  std::atomic<int> good{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kClients; ++t) {
    threads.emplace_back([&, t] {
      TimedClient c(dir.file("pkmd.sock"));
      if (!c.connected()) return;
      for (int i = 0; i < kRequests; ++i) {
        const int id = t * 1000 + i;
        const json r = c.request(R"({"cmd":"status","id":)" + std::to_string(id) + "}");
        if (r.is_object() && r["ok"] == true && r["id"] == id) ++good;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(good, kClients * kRequests);
}

// Every slot held by idle sessions: a few connections more are still accepted, and on them
// stop, disable and status are answered (then closed); anything else is told busy.
TEST(ControlServer, StopAndDisableReachTheMachineWhenEverySlotIsTaken) {
  TempDir dir;
  FakeDaemon d;
  EventLog log;
  ServerThread s(config_at(dir), d.handler(), log.sink());  // 16 clients
  std::vector<std::unique_ptr<TimedClient>> idle;
  for (int i = 0; i < 16; ++i) {
    idle.push_back(std::make_unique<TimedClient>(dir.file("pkmd.sock")));
    ASSERT_TRUE(idle.back()->connected());
  }
  ASSERT_TRUE(log.wait_for(ServerEventKind::accepted, 16));
  const struct {
    const char* request;
    bool ok;
  } over[] = {{R"({"cmd":"stop","id":1})", true},
              {R"({"cmd":"disable","id":2})", true},
              {R"({"cmd":"status","id":3})", true},
              {R"({"cmd":"enable","id":4})", false}};
  for (const auto& o : over) {
    TimedClient c(dir.file("pkmd.sock"));
    ASSERT_TRUE(c.connected());
    const json r = c.request(o.request);
    ASSERT_TRUE(r.is_object()) << o.request;
    EXPECT_EQ(r["ok"], o.ok) << r.dump();
    EXPECT_EQ(r["id"], json::parse(o.request)["id"]) << r.dump();
    if (!o.ok) {
      EXPECT_EQ(r["error"]["code"], "busy") << r.dump();
    }
    EXPECT_TRUE(c.closed_by_server()) << o.request;  // one request, then the slot is free again
  }
  EXPECT_EQ(d.calls, 3);  // stop, disable, status; not the enable
  EXPECT_EQ(log.count(ServerEventKind::busy), 1u);
  EXPECT_TRUE(log.has(ServerEventKind::busy, "enable")) << "the log names what was turned away";
  // The sessions are untouched.
  EXPECT_EQ(idle[0]->request(R"({"cmd":"status"})")["ok"], true);
}

namespace {

// A server driven by the test thread on a fake clock: idleness without waiting for it.
struct FakeClockServer {
  std::chrono::steady_clock::time_point t = std::chrono::steady_clock::time_point{} + std::chrono::hours(1);
  std::unique_ptr<ControlServer> server;
  FakeClockServer(ControlServerConfig cfg, ControlServer::Handler h, ControlServer::EventSink e = {}) {
    cfg.clock = [this] { return t; };
    auto r = ControlServer::open(std::move(cfg), std::move(h), std::move(e));
    if (!r.ok()) throw std::runtime_error(r.error());
    server = std::move(r).value();
  }
  // Rounds enough to take in what the test has already sent (a Unix socket has it queued on
  // the server's side when send() returns) and write the answers.
  void pump() {
    for (int i = 0; i < 5; ++i) server->run_once(0);
  }
  void advance(std::chrono::milliseconds d) {
    t += d;
    pump();
  }
};

}  // namespace

// A byte every 30 s is not a request: idleness counts from the last complete request line.
TEST(ControlServer, IdlenessIsJudgedByCompleteRequestsNotBytes) {
  TempDir dir;
  FakeDaemon d;
  EventLog log;
  FakeClockServer s(config_at(dir), d.handler(), log.sink());  // idle timeout 60 s
  TimedClient trickle(dir.file("pkmd.sock"), 1000), talker(dir.file("pkmd.sock"), 1000);
  s.pump();
  ASSERT_EQ(s.server->client_count(), 2u);
  for (int i = 0; i < 3; ++i) {  // 90 s of fake time
    ASSERT_TRUE(trickle.send("{"));
    ASSERT_TRUE(talker.send(R"({"cmd":"status"})"
                            "\n"));
    s.advance(std::chrono::seconds(30));
    ASSERT_TRUE(talker.read_line());
  }
  s.advance(std::chrono::seconds(1));
  EXPECT_EQ(s.server->client_count(), 1u) << "the trickling client kept its slot past the idle timeout";
  EXPECT_TRUE(trickle.closed_by_server());
  EXPECT_TRUE(log.has(ServerEventKind::closed, "idle for 60000 ms"));
  // The one that sends whole requests is kept.
  ASSERT_TRUE(talker.send(R"({"cmd":"status"})"
                          "\n"));
  s.pump();
  EXPECT_TRUE(talker.read_line());
}

// Over the limit and over the spare connections: told busy at once, and logged.
TEST(ControlServer, ConnectionsBeyondTheSpareOnesAreToldBusyAndSpareOnesTimeOut) {
  TempDir dir;
  FakeDaemon d;
  EventLog log;
  ControlServerConfig cfg = config_at(dir);
  cfg.max_clients = 2;
  FakeClockServer s(cfg, d.handler(), log.sink());
  std::vector<std::unique_ptr<TimedClient>> cs;
  for (int i = 0; i < 2 + 4; ++i) {
    cs.push_back(std::make_unique<TimedClient>(dir.file("pkmd.sock"), 1000));
    s.pump();
  }
  EXPECT_EQ(s.server->client_count(), 6u);
  TimedClient late(dir.file("pkmd.sock"), 1000);
  s.pump();
  const auto line = late.read_line();
  ASSERT_TRUE(line);
  EXPECT_EQ(json::parse(*line)["error"]["code"], "busy");
  EXPECT_TRUE(late.closed_by_server());
  EXPECT_EQ(log.count(ServerEventKind::busy), 1u);
  // A spare connection gets a few seconds for its one request, not the idle timeout.
  s.advance(std::chrono::seconds(3));
  EXPECT_EQ(s.server->client_count(), 2u);
  for (int i = 2; i < 6; ++i) {
    const auto l = cs[static_cast<std::size_t>(i)]->read_line();
    ASSERT_TRUE(l) << i;
    EXPECT_EQ(json::parse(*l)["error"]["code"], "busy") << *l;
  }
  // Sessions stay.
  ASSERT_TRUE(cs[0]->send(R"({"cmd":"enable"})"
                          "\n"));
  s.pump();
  EXPECT_EQ(json::parse(cs[0]->read_line().value_or("{}")).value("ok", false), true);
}

// Forgotten connections do not hold the slots: a client that sends nothing for the idle
// timeout is closed (and a slot is free again); one that keeps talking is not.
TEST(ControlServer, IdleClientsAreClosedActiveOnesKept) {
  TempDir dir;
  FakeDaemon d;
  EventLog log;
  ControlServerConfig cfg = config_at(dir);
  cfg.idle_timeout = 1000ms;  // 20 times the busy client's gap: no host stall closes it
  ServerThread s(cfg, d.handler(), log.sink());
  TimedClient idle(dir.file("pkmd.sock")), busy(dir.file("pkmd.sock"));
  ASSERT_TRUE(log.wait_for(ServerEventKind::accepted, 2));
  const auto end = std::chrono::steady_clock::now() + 2500ms;
  while (std::chrono::steady_clock::now() < end) {
    EXPECT_EQ(busy.request(R"({"cmd":"status"})")["ok"], true);
    std::this_thread::sleep_for(50ms);
  }
  EXPECT_TRUE(idle.closed_by_server());
  EXPECT_EQ(busy.request(R"({"cmd":"status"})")["ok"], true);
  ASSERT_TRUE(log.wait_for(ServerEventKind::closed, 1));
  EXPECT_TRUE(log.has(ServerEventKind::closed, "idle for 1000 ms"));
}

// D2: pipelining with big replies is slowed by back-pressure, not punished: 2000 requests in one
// write, 2000 replies of ~2 KB (16 times the output bound), every one delivered in order.
TEST(ControlServer, PipelinedRequestsWithBigRepliesAreSlowedNotDropped) {
  TempDir dir;
  FakeDaemon d;
  d.padding = std::string(2000, 'p');
  EventLog log;
  ServerThread s(config_at(dir), d.handler(), log.sink());
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.connected());
  constexpr int kN = 2000;
  std::string batch;
  for (int i = 0; i < kN; ++i) batch += R"({"cmd":"status","id":)" + std::to_string(i) + "}\n";
  ASSERT_TRUE(c.send(batch));
  for (int i = 0; i < kN; ++i) {
    const auto line = c.read_line();
    ASSERT_TRUE(line) << "dropped after " << i << " replies";
    EXPECT_EQ(json::parse(*line)["id"], i);
  }
  EXPECT_EQ(log.count(ServerEventKind::output_overflow), 0u);
  EXPECT_EQ(c.request(R"({"cmd":"status"})")["ok"], true);
}

// A client that never reads is held (not read, not answered) once its queue is half full, and
// dropped when its output has not moved for the idle timeout (the stall rule; it used to be
// dropped as soon as its queue overflowed, which also dropped pipelining clients that read).
TEST(ControlServer, AClientThatNeverReadsDoesNotBlockOthersAndIsDropped) {
  TempDir dir;
  FakeDaemon d;
  d.padding = std::string(2000, 'p');  // ~2 KB per status reply
  EventLog log;
  ControlServerConfig cfg = config_at(dir);
  cfg.idle_timeout = 1500ms;
  ServerThread s(cfg, d.handler(), log.sink());
  TimedClient hog(dir.file("pkmd.sock"));
  TimedClient other(dir.file("pkmd.sock"));
  ASSERT_TRUE(hog.connected() && other.connected());
  ASSERT_EQ(::fcntl(hog.fd(), F_SETFL, O_NONBLOCK), 0);
  // 4000 requests, never reading: 8 MB of replies, far beyond the kernel buffer and the
  // server's 256 KiB queue. Sent as far as the kernel takes them.
  std::string batch;
  for (int i = 0; i < 4000; ++i) batch += R"({"cmd":"status","id":)" + std::to_string(i) + "}\n";
  std::size_t off = 0;
  const auto give_up = std::chrono::steady_clock::now() + 5s;
  while (off < batch.size() && std::chrono::steady_clock::now() < give_up) {
    const ssize_t n = ::send(hog.fd(), batch.data() + off, batch.size() - off, MSG_NOSIGNAL);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
    } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      // Meanwhile the other client is served promptly.
      const auto t0 = std::chrono::steady_clock::now();
      EXPECT_EQ(other.request(R"({"cmd":"enable"})")["ok"], true);
      EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
    } else {
      break;  // dropped: EPIPE/ECONNRESET
    }
  }
  // Meanwhile (the other one keeps asking, so it is not idle) the hog is dropped.
  const auto end = std::chrono::steady_clock::now() + 20s;
  while (log.count(ServerEventKind::output_overflow) == 0 && std::chrono::steady_clock::now() < end) {
    EXPECT_EQ(other.request(R"({"cmd":"enable"})")["ok"], true);
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_EQ(log.count(ServerEventKind::output_overflow), 1u);
  EXPECT_TRUE(log.has(ServerEventKind::closed, "output stalled"));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(other.request(R"({"cmd":"status"})")["ok"], true);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
}

TEST(ControlServer, SocketFileMode0660WhateverTheUmask) {
  TempDir dir;
  FakeDaemon d;
  const mode_t old = ::umask(077);  // no other thread yet; restored below
  ControlServerConfig cfg = config_at(dir);
  cfg.group = ::getegid();
  auto r = ControlServer::open(cfg, d.handler());
  ::umask(old);
  ASSERT_TRUE(r.ok()) << r.error();
  struct stat st {};
  ASSERT_EQ(::lstat(cfg.path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 07777, 0660u);
  EXPECT_EQ(st.st_gid, ::getegid());
}

TEST(ControlServer, GroupOwnershipAsRoot) {
  if (::geteuid() != 0) GTEST_SKIP() << "chown to another group needs root";
  TempDir dir;
  FakeDaemon d;
  ControlServerConfig cfg = config_at(dir);
  cfg.group = 65533;
  auto r = ControlServer::open(cfg, d.handler());
  ASSERT_TRUE(r.ok()) << r.error();
  struct stat st {};
  ASSERT_EQ(::lstat(cfg.path.c_str(), &st), 0);
  EXPECT_EQ(st.st_gid, 65533u);
  EXPECT_EQ(st.st_mode & 07777, 0660u);
}

TEST(ControlServer, PeerPolicy) {
  const gid_t groups[] = {10, 20, 30};
  EXPECT_TRUE(ControlServer::peer_allowed(0, 5, nullptr, 0, 1000, std::nullopt));     // root
  EXPECT_TRUE(ControlServer::peer_allowed(1000, 5, nullptr, 0, 1000, std::nullopt));  // ourselves
  EXPECT_FALSE(ControlServer::peer_allowed(1001, 5, groups, 3, 1000, std::nullopt));  // no group configured
  EXPECT_TRUE(ControlServer::peer_allowed(1001, 20, nullptr, 0, 1000, gid_t{20}));    // primary group
  EXPECT_TRUE(ControlServer::peer_allowed(1001, 5, groups, 3, 1000, gid_t{30}));      // supplementary
  EXPECT_FALSE(ControlServer::peer_allowed(1001, 5, groups, 3, 1000, gid_t{40}));
}

TEST(ControlServer, ResolveGroup) {
  EXPECT_EQ(resolve_group("0").value(), 0u);
  EXPECT_EQ(resolve_group("1234").value(), 1234u);
  if (::getgrnam("root")) {
    EXPECT_EQ(resolve_group("root").value(), 0u);
  }
  EXPECT_FALSE(resolve_group("no-such-group-pkmd-test").ok());
  EXPECT_FALSE(resolve_group("").ok());
  EXPECT_FALSE(resolve_group("99999999999999999999").ok());
}

TEST(ControlServer, HandlerSeesThePeer) {
  TempDir dir;
  std::atomic<int> pid{-1}, uid{-1};
  ControlServer* raw = nullptr;
  auto r = ControlServer::open(config_at(dir), [&](const Request&) {
    const Peer* p = raw->current_peer();
    if (p) {
      pid = p->pid;
      uid = static_cast<int>(p->uid);
    }
    return ok_reply();
  });
  ASSERT_TRUE(r.ok());
  auto server = std::move(r).value();
  raw = server.get();
  EXPECT_EQ(server->current_peer(), nullptr);
  TimedClient c(server->path());
  ASSERT_TRUE(c.send("{\"cmd\":\"status\"}\n"));
  std::size_t answered = 0;
  for (int i = 0; i < 100 && answered == 0; ++i) answered += server->run_once(20);
  EXPECT_EQ(answered, 1u);
  EXPECT_EQ(pid, ::getpid());
  EXPECT_EQ(uid, static_cast<int>(::geteuid()));
  EXPECT_EQ(server->client_count(), 1u);
  EXPECT_TRUE(c.read_line());
}

namespace {

// In a forked child: drop to uid/gid 65534 (with `supplementary` as the only extra group, if
// any), connect, send a status request and classify what comes back. Only syscalls after the
// fork: the parent has threads (the server), so the child must not touch malloc or locks.
// Exit codes: 10 permission_denied reply, 11 ok reply, 12 connect refused with EACCES,
// 13 other reply, 20+ a set-up step failed.
int child_probe(const char* path, gid_t primary, const gid_t* supplementary) {
  if (::setgroups(supplementary ? 1 : 0, supplementary) != 0) return 20;
  if (::setgid(primary) != 0) return 21;
  if (::setuid(65534) != 0) return 22;
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return 23;
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path, sizeof a.sun_path - 1);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) return errno == EACCES ? 12 : 24;
  const char req[] = "{\"cmd\":\"status\"}\n";
  // The server may have refused and closed already: no SIGPIPE, and the reply is still there.
  (void)::send(fd, req, sizeof req - 1, MSG_NOSIGNAL);
  char buf[1024] = {};
  std::size_t got = 0;
  while (got < sizeof buf - 1) {
    const ssize_t n = ::read(fd, buf + got, sizeof buf - 1 - got);
    if (n <= 0) break;
    got += static_cast<std::size_t>(n);
    if (std::memchr(buf, '\n', got)) break;
  }
  if (std::strstr(buf, "permission_denied")) return 10;
  if (std::strstr(buf, "\"ok\":true")) return 11;
  return 13;
}

int run_child(const std::string& path, gid_t primary, std::optional<gid_t> supplementary) {
  const gid_t sup = supplementary.value_or(0);
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(child_probe(path.c_str(), primary, supplementary ? &sup : nullptr));
  int status = 0;
  if (pid < 0 || ::waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -2;
}

}  // namespace

TEST(ControlServer, PeerOutsideTheGroupIsRefused) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to run a child as another user";
  TempDir dir;
  ASSERT_EQ(::chmod(dir.path().c_str(), 0711), 0);  // the child must reach the socket
  FakeDaemon d;
  EventLog log;
  ControlServerConfig cfg = config_at(dir);
  cfg.group = 65533;
  cfg.mode = 0666;  // open the file layer, so that only the credentials check stands in the way
  ServerThread s(cfg, d.handler(), log.sink());
  EXPECT_EQ(run_child(cfg.path, 65534, std::nullopt), 10);  // outsider: one reply, permission_denied
  EXPECT_EQ(run_child(cfg.path, 65533, std::nullopt), 11);  // primary group matches
  EXPECT_EQ(run_child(cfg.path, 65534, gid_t{65533}), 11);  // supplementary group matches (SO_PEERGROUPS)
  EXPECT_EQ(run_child(cfg.path, 65534, gid_t{65532}), 10);  // some other group
  EXPECT_EQ(log.count(ServerEventKind::refused), 2u);
  EXPECT_EQ(d.calls, 2);  // the refused ones never reached the handler
}

TEST(ControlServer, FileModeKeepsOutsidersAwayBeforeCredentials) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to run a child as another user";
  TempDir dir;
  ASSERT_EQ(::chmod(dir.path().c_str(), 0711), 0);
  FakeDaemon d;
  ControlServerConfig cfg = config_at(dir);
  cfg.group = 65533;  // 0660 root:65533
  ServerThread s(cfg, d.handler());
  EXPECT_EQ(run_child(cfg.path, 65534, std::nullopt), 12);  // connect(): EACCES from the file mode
  EXPECT_EQ(run_child(cfg.path, 65534, gid_t{65533}), 11);  // a member gets through both layers
}

TEST(ControlServer, StaleSocketIsReplacedLiveOneAndOtherFilesAreNot) {
  TempDir dir;
  FakeDaemon d;
  const std::string path = dir.file("pkmd.sock");
  {
    // A socket file left behind by a crashed daemon: bound, never unlinked.
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    const sockaddr_un a = address_of(path);
    ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a), 0);
    ::close(fd);
  }
  ASSERT_TRUE(std::filesystem::exists(path));
  {
    ServerThread s(config_at(dir), d.handler());
    TimedClient c(path);
    EXPECT_EQ(c.request(R"({"cmd":"status"})")["ok"], true);
    // A second server on the same path is refused while the first one listens.
    auto second = ControlServer::open(config_at(dir), d.handler());
    ASSERT_FALSE(second.ok());
    EXPECT_NE(second.error().find("another server is listening"), std::string::npos) << second.error();
    // ... and the first one still works and still owns the file.
    TimedClient c2(path);
    EXPECT_EQ(c2.request(R"({"cmd":"status"})")["ok"], true);
  }
  {
    // A regular file is never removed.
    std::FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_TRUE(f);
    std::fputs("precious", f);
    std::fclose(f);
    auto r = ControlServer::open(config_at(dir), d.handler());
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().find("not a socket"), std::string::npos) << r.error();
    EXPECT_TRUE(std::filesystem::is_regular_file(path));
  }
}

TEST(ControlServer, BadPathsAreReported) {
  FakeDaemon d;
  ControlServerConfig cfg;
  cfg.path = "/tmp/" + std::string(200, 'x');
  auto r = ControlServer::open(cfg, d.handler());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("shorter than"), std::string::npos);
  cfg.path = "/nonexistent-dir-pkmd/pkmd.sock";
  r = ControlServer::open(cfg, d.handler());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("/nonexistent-dir-pkmd/pkmd.sock"), std::string::npos) << r.error();
}

TEST(ControlServer, CleanShutdownUnlinksOnlyItsOwnSocket) {
  TempDir dir;
  FakeDaemon d;
  const std::string path = dir.file("pkmd.sock");
  {
    ServerThread s(config_at(dir), d.handler());
    TimedClient c(path);
    ASSERT_TRUE(c.connected());
    EXPECT_EQ(c.request(R"({"cmd":"status"})")["ok"], true);
    s.stop();
    EXPECT_FALSE(std::filesystem::exists(path));
    EXPECT_TRUE(c.closed_by_server());  // clients are closed too
  }
  {
    // Someone replaced the path meanwhile (e.g. a second daemon after a manual unlink): the
    // first one's shutdown leaves the newcomer's socket alone.
    auto r = ControlServer::open(config_at(dir), d.handler());
    ASSERT_TRUE(r.ok());
    ASSERT_EQ(::unlink(path.c_str()), 0);
    auto r2 = ControlServer::open(config_at(dir), d.handler());
    ASSERT_TRUE(r2.ok()) << r2.error();
    auto first = std::move(r).value();
    first.reset();
    EXPECT_TRUE(std::filesystem::exists(path));
    auto second = std::move(r2).value();
    second.reset();
    EXPECT_FALSE(std::filesystem::exists(path));
  }
}

TEST(ControlServer, RunOnceWithZeroTimeoutDoesNotWait) {
  TempDir dir;
  FakeDaemon d;
  auto r = ControlServer::open(config_at(dir), d.handler());
  ASSERT_TRUE(r.ok());
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 100; ++i) EXPECT_EQ(r.value()->run_once(0), 0u);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
}

// Whatever text the daemon puts in a reply (a file name with byte 0xff, a message quoting it,
// as a value or a key, cut mid-sequence), the client gets one well-formed JSON line.
TEST(ControlServer, RepliesWithTextThatIsNotUtf8AreStillWellFormed) {
  TempDir dir;
  auto handler = [](const Request&) -> json {
    json data = {{"message", "cannot record to /tmp/\xff.csv"}, {"motion", {{"name", "/srv/\xc3"}}}};
    data["\xfe key"] = "\xe2\x82";
    return ok_reply(data);
  };
  ServerThread s(config_at(dir), handler);
  TimedClient c(dir.file("pkmd.sock"));
  ASSERT_TRUE(c.send(R"({"cmd":"status","id":1})"
                     "\n"));
  const auto line = c.read_line();
  ASSERT_TRUE(line);
  ASSERT_TRUE(json::accept(*line)) << *line;
  const json r = json::parse(*line);
  EXPECT_EQ(r["ok"], true);
  EXPECT_EQ(r["id"], 1);
  EXPECT_EQ(r["message"], "cannot record to /tmp/\xef\xbf\xbd.csv");  // U+FFFD for the byte
  // And the connection goes on.
  EXPECT_EQ(c.request(R"({"cmd":"status"})")["ok"], true);
}

// ---- requests that must not wait behind a long one (issue 14, defect 1) --------------------

// While the handler works on a long request (the daemon checks a trajectory file for a second,
// calling its keep-alive), serve_urgent() answers stop, disable and status from the other
// connections, a new one (pkmctl stop connects anew) and an existing session alike, in the first
// call after they were sent; a connection whose next request is anything else keeps its order
// (its status is answered, then its move and stop wait for the long request's reply). Nothing is
// nested: serve_urgent() inside a request it answers does nothing. Single-threaded: the
// handler sends the other clients' requests itself, so "sent before the call" is certain.
TEST(ControlServer, StopAndDisableFromOtherConnectionsAreAnsweredDuringALongRequest) {
  TempDir dir;
  const std::string path = dir.file("pkmd.sock");
  std::vector<std::string> order;
  ControlServer* srv = nullptr;
  std::unique_ptr<TimedClient> fresh, session, pipelined;
  int rounds_to_answer = -1;
  std::size_t nested = 99;
  const ControlServer::Handler handler = [&](const Request& r) -> json {
    const std::string name = command_name(r.command);
    if (!std::holds_alternative<cmd::Run>(r.command)) {
      order.push_back(name + ":" + r.id.dump());
      if (std::holds_alternative<cmd::Stop>(r.command)) nested = srv->serve_urgent();
      return ok_reply({{"cmd", name}});
    }
    order.push_back("run");
    fresh = std::make_unique<TimedClient>(path, 2000);
    EXPECT_TRUE(fresh->send(R"({"cmd":"stop","id":"fresh"})"
                            "\n"));
    EXPECT_TRUE(session->send(R"({"cmd":"disable","id":"session"})"
                              "\n"));
    EXPECT_TRUE(pipelined->send(R"({"cmd":"status","id":"p1"})"
                                "\n"
                                R"({"cmd":"move","pose":[0,0,0.8,0,0,0],"id":"p2"})"
                                "\n"
                                R"({"cmd":"stop","id":"p3"})"
                                "\n"));
    // The check's keep-alive intervals, each with one serve_urgent().
    for (int k = 1; k <= 10; ++k) {
      srv->serve_urgent();
      if (order.size() >= 4) {
        rounds_to_answer = k;
        break;
      }
    }
    order.push_back("run done");
    return ok_reply({{"cmd", name}});
  };
  auto opened = ControlServer::open(config_at(dir), handler);
  ASSERT_TRUE(opened.ok()) << opened.error();
  const std::unique_ptr<ControlServer> server = std::move(opened).value();
  srv = server.get();
  TimedClient runner(path, 2000);
  session = std::make_unique<TimedClient>(path, 2000);
  pipelined = std::make_unique<TimedClient>(path, 2000);
  for (int i = 0; i < 3; ++i) srv->run_once(0);
  ASSERT_EQ(srv->client_count(), 3u);
  ASSERT_TRUE(runner.send(R"({"cmd":"run","trajectory":"benchmark","id":"run"})"
                          "\n"));
  for (int i = 0; i < 5; ++i) srv->run_once(0);

  EXPECT_EQ(rounds_to_answer, 1) << "answered in the first keep-alive interval after they were sent";
  ASSERT_GE(order.size(), 7u);
  EXPECT_EQ(order[0], "run");
  const std::vector<std::string> during(order.begin() + 1, order.begin() + 4);
  for (const char* k : {"stop:\"fresh\"", "disable:\"session\"", "status:\"p1\""})
    EXPECT_NE(std::find(during.begin(), during.end(), k), during.end()) << k << " answered during the long request";
  EXPECT_EQ(order[4], "run done");
  EXPECT_EQ(order[5], "move:\"p2\"") << "the pipelined move waited, in order";
  EXPECT_EQ(order[6], "stop:\"p3\"") << "and the stop behind it too";
  EXPECT_EQ(nested, 0u) << "serve_urgent() inside a request it answers does nothing";
  EXPECT_EQ(json::parse(fresh->read_line().value_or("{}")).value("id", ""), "fresh");
  EXPECT_EQ(json::parse(session->read_line().value_or("{}")).value("id", ""), "session");
  for (const char* id : {"p1", "p2", "p3"})
    EXPECT_EQ(json::parse(pipelined->read_line().value_or("{}")).value("id", ""), id) << "replies in request order";
  EXPECT_EQ(json::parse(runner.read_line().value_or("{}")).value("id", ""), "run");
}

// ---- a connect-and-close flood (issue 14, defect 3) -----------------------------------------

namespace {
ControlServerConfig flood_config(const TempDir& dir) {
  ControlServerConfig c = config_at(dir);
  c.backlog = 128;  // the test's connections wait in it, none blocks
  return c;
}
}  // namespace

// Connections whose peer has hung up hold no slot: those accepted and closed since (all 16
// sessions and 4 spares), and those closed before they were even accepted (connect and close).
// A stop after them is answered. (The dead ones counted until the end of the round, and closed
// ones were accepted into the slots: two connect/close loops turned 14 stops in a row away.)
TEST(ControlServer, ConnectionsClosedByTheirPeersHoldNoSlot) {
  TempDir dir;
  FakeDaemon d;
  EventLog log;
  FakeClockServer s(flood_config(dir), d.handler(), log.sink());
  const std::string path = dir.file("pkmd.sock");
  {
    std::vector<std::unique_ptr<TimedClient>> held;
    for (int i = 0; i < 20; ++i) held.push_back(std::make_unique<TimedClient>(path, 1000));
    s.pump();
    ASSERT_EQ(s.server->client_count(), 20u);
  }  // all 20 closed by their peers
  TimedClient stop1(path, 1000);
  ASSERT_TRUE(stop1.send(R"({"cmd":"stop","id":1})"
                         "\n"));
  s.pump();
  EXPECT_EQ(json::parse(stop1.read_line().value_or("{}")).value("ok", false), true) << "after 20 hung-up sessions";

  for (int i = 0; i < 40; ++i) TimedClient(path, 1000);  // connect and close, never accepted
  TimedClient stop2(path, 1000);
  ASSERT_TRUE(stop2.send(R"({"cmd":"stop","id":2})"
                         "\n"));
  s.pump();
  EXPECT_EQ(json::parse(stop2.read_line().value_or("{}")).value("ok", false), true) << "after 40 connect-and-close";
  EXPECT_EQ(log.count(ServerEventKind::busy), 0u);
  EXPECT_LE(s.server->client_count(), 2u);
}

// Within one round: every slot is taken when a connection comes in, but the peers of most of
// them hung up after the round's poll. They are found (and let go) before it is turned away.
TEST(ControlServer, HungUpClientsAreFoundBeforeAConnectionIsTurnedAway) {
  TempDir dir;
  EventLog log;
  const std::string path = dir.file("pkmd.sock");
  std::vector<std::unique_ptr<TimedClient>> others;
  std::unique_ptr<TimedClient> late;
  FakeDaemon d;
  const ControlServer::Handler inner = d.handler();
  // The first session's request closes the others' side and connects `late`, which asks for a
  // stop: after the poll, before the round's accepts.
  const ControlServer::Handler handler = [&](const Request& r) -> json {
    if (std::holds_alternative<cmd::Home>(r.command)) {
      others.clear();
      late = std::make_unique<TimedClient>(path, 1000);
      EXPECT_TRUE(late->send(R"({"cmd":"stop","id":"late"})"
                             "\n"));
    }
    return inner(r);
  };
  FakeClockServer s(flood_config(dir), handler, log.sink());
  TimedClient first(path, 1000);
  s.pump();
  for (int i = 0; i < 19; ++i) others.push_back(std::make_unique<TimedClient>(path, 1000));
  s.pump();
  ASSERT_EQ(s.server->client_count(), 20u) << "16 sessions and 4 spares";
  TimedClient pending(path, 1000);  // waits in the backlog: the round's poll sees the socket readable
  ASSERT_TRUE(first.send(R"({"cmd":"home","id":"home"})"
                         "\n"));
  s.server->run_once(0);
  s.pump();
  EXPECT_EQ(json::parse(first.read_line().value_or("{}")).value("id", ""), "home");
  ASSERT_TRUE(late);
  const json r = json::parse(late->read_line().value_or("{}"));
  EXPECT_EQ(r.value("ok", false), true) << r.dump();
  EXPECT_EQ(log.count(ServerEventKind::busy), 0u) << "nobody turned away";
}

// Refusals a client causes at will are logged five times per kind in 10 s, then counted and
// summed up once the window is over (86,885 warnings in 8 s came from a connect flood).
TEST(ControlServer, TurnedAwayConnectionsAreToldAFewTimesThenSummedUp) {
  TempDir dir;
  FakeDaemon d;
  EventLog log;
  ControlServerConfig cfg = flood_config(dir);
  cfg.max_clients = 1;
  cfg.spare_clients = 0;
  FakeClockServer s(cfg, d.handler(), log.sink());
  const std::string path = dir.file("pkmd.sock");
  TimedClient session(path, 1000);
  s.pump();
  std::vector<std::unique_ptr<TimedClient>> turned;
  for (int i = 0; i < 30; ++i) turned.push_back(std::make_unique<TimedClient>(path, 1000));
  s.pump();
  for (const auto& c : turned) {
    const json r = json::parse(c->read_line().value_or("{}"));
    EXPECT_EQ(r["error"].value("code", ""), "busy") << r.dump();
    EXPECT_EQ(r.value("protocol", 0), kProtocolVersion) << "the server's own replies say the protocol too";
  }
  EXPECT_EQ(log.count(ServerEventKind::busy), 5u) << "five told";
  s.advance(std::chrono::seconds(11));
  EXPECT_EQ(log.count(ServerEventKind::busy), 6u) << "and one line for the rest";
  EXPECT_TRUE(log.has(ServerEventKind::busy, "25 more like this in the last 11.0 s")) << "the count of the rest";
  EXPECT_TRUE(log.has(ServerEventKind::busy, "refused 30 connections or requests in all"));
  // A new window: told again.
  TimedClient again(path, 1000);
  s.pump();
  EXPECT_EQ(log.count(ServerEventKind::busy), 7u);
}

// Every reply says the protocol (the server's own answers too) and none is unbounded: a reply
// the handler built over kMaxReplyBytes becomes an internal error naming its size (a refused
// file once answered a 167,771,799-byte line).
TEST(ControlServer, EveryReplySaysTheProtocolAndNoneIsLongerThanTheLimit) {
  TempDir dir;
  const ControlServer::Handler handler = [](const Request& r) -> json {
    if (std::holds_alternative<cmd::Run>(r.command)) return error_reply(ErrorCode::refused, std::string(1u << 20, 'x'));
    return ok_reply();
  };
  FakeClockServer s(config_at(dir), handler);
  TimedClient c(dir.file("pkmd.sock"), 1000);
  s.pump();
  ASSERT_TRUE(c.send(R"({"cmd":"run","trajectory":"benchmark","id":7})"
                     "\n"
                     "not json\n"
                     R"({"cmd":"status"})"
                     "\n"));
  s.pump();
  const auto big = c.read_line();
  ASSERT_TRUE(big);
  EXPECT_LE(big->size() + 1, kMaxReplyBytes);
  const json r = json::parse(*big);
  EXPECT_EQ(r["error"].value("code", ""), "internal") << r.dump();
  EXPECT_NE(r["error"].value("message", "").find("a reply may have"), std::string::npos) << r.dump();
  EXPECT_EQ(r["id"], 7);
  // The server's own reply (to a line that is no request) says the protocol; a handler's is
  // sent as the handler built it (pkmd's handler adds it), so a stand-in of an older pkmd
  // stays one.
  const json bad = json::parse(c.read_line().value_or("{}"));
  EXPECT_EQ(bad.value("protocol", 0), kProtocolVersion) << bad.dump();
  const json handled = json::parse(c.read_line().value_or("{}"));
  EXPECT_TRUE(handled.value("ok", false)) << handled.dump();
  EXPECT_FALSE(handled.contains("protocol")) << handled.dump();
}
