// SPDX-License-Identifier: Apache-2.0
// Socket security: the socket file's mode and group, peers outside the
// group refused (by the kernel on the file's mode, by pkmd on the peer's credentials when
// the mode was widened), many clients at once, and a client that never finishes its line.
#include <grp.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <sys/un.h>

#include <atomic>
#include <cstdio>
#include <thread>

#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

constexpr gid_t kSocketGroup = 4242;  // need not exist: pkmd takes a number as it is
constexpr uid_t kNobody = 65534;
constexpr gid_t kNogroup = 65534;

class PkmdSocket : public PkmdTest {
 protected:
  // chown to a group we are not in needs root: unprivileged, no group (those tests skip).
  std::vector<std::string> extra_args() const override {
    if (::geteuid() != 0) return {};
    return {"--socket-group", std::to_string(kSocketGroup)};
  }
};

// What a child process running as (uid, gid, groups) got: "errno:<n>" when connect() failed,
// the reply line (or "eof"/"timeout") otherwise.
std::string as_other_user(const std::string& socket, uid_t uid, gid_t gid, std::vector<gid_t> groups) {
  int p[2];
  if (::pipe2(p, O_CLOEXEC) != 0) return "pipe failed";
  const pid_t pid = ::fork();
  if (pid < 0) return "fork failed";
  if (pid == 0) {
    // Child: async-signal-safe calls only.
    ::close(p[0]);
    auto say = [&](const char* s, std::size_t n) { (void)!::write(p[1], s, n); };
    if (::setgroups(groups.size(), groups.data()) != 0 || ::setgid(gid) != 0 || ::setuid(uid) != 0) {
      say("setuid failed", 13);
      ::_exit(1);
    }
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::memcpy(a.sun_path, socket.c_str(), std::min(socket.size(), sizeof a.sun_path - 1));
    if (::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
      char b[32];
      const int e = errno;
      // "errno:" + digits, by hand (snprintf is not async-signal-safe).
      std::memcpy(b, "errno:", 6);
      int n = 6, v = e;
      char d[12];
      int k = 0;
      do {
        d[k++] = static_cast<char>('0' + v % 10);
        v /= 10;
      } while (v && k < 11);
      while (k) b[n++] = d[--k];
      say(b, static_cast<std::size_t>(n));
      ::_exit(0);
    }
    const char req[] = "{\"cmd\":\"status\",\"id\":1}\n";
    (void)!::send(fd, req, sizeof req - 1, MSG_NOSIGNAL);
    char buf[8192];
    std::size_t got = 0;
    for (;;) {
      pollfd pf{fd, POLLIN, 0};
      if (::poll(&pf, 1, 5000) <= 0) {
        if (got == 0) say("timeout", 7);
        break;
      }
      const ssize_t n = ::recv(fd, buf + got, sizeof buf - got, 0);
      if (n <= 0) {
        if (got == 0) say("eof", 3);
        break;
      }
      got += static_cast<std::size_t>(n);
      if (std::memchr(buf, '\n', got) || got == sizeof buf) {
        say(buf, got);
        break;
      }
    }
    ::_exit(0);
  }
  ::close(p[1]);
  std::string out;
  const auto end = Clock::now() + 15s;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count();
    if (left <= 0) break;
    pollfd pf{p[0], POLLIN, 0};
    if (::poll(&pf, 1, static_cast<int>(left)) <= 0) break;
    char b[4096];
    const ssize_t n = ::read(p[0], b, sizeof b);
    if (n <= 0) break;
    out.append(b, static_cast<std::size_t>(n));
  }
  ::close(p[0]);
  int st = 0;
  if (::waitpid(pid, &st, WNOHANG) != pid) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &st, 0);
  }
  return out;
}

TEST_F(PkmdSocket, SocketFileIsMode0660InTheGroup) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root (to give the socket to another group)";
  struct stat st {};
  ASSERT_EQ(::lstat(socket_.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 07777, 0660u) << std::oct << (st.st_mode & 07777);
  EXPECT_EQ(st.st_gid, kSocketGroup);
  EXPECT_EQ(st.st_uid, ::geteuid());
}

TEST(PkmdSocketDefault, SocketFileIsMode0660WithoutAGroup) {
  TempDir dir;
  write_file(dir.file("pkmd.yaml"), read_file(PKMD_CONFIG));
  // A restrictive umask must not narrow the mode, a loose one must not widen it.
  const mode_t old = ::umask(0077);
  PkmdProcess p(dir.file("pkmd.yaml"), dir.file("pkmd.sock"), dir.file("pkmd.log"));
  p.start();
  ::umask(old);
  ASSERT_TRUE(p.wait_until_answering(10s)) << p.log();
  struct stat st {};
  ASSERT_EQ(::lstat(dir.file("pkmd.sock").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0660u) << std::oct << (st.st_mode & 07777);
  p.terminate();
  EXPECT_FALSE(p.was_killed());
}

TEST_F(PkmdSocket, PeersOutsideTheGroupAreRefused) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root (to run a client as nobody)";
  // Let others reach the socket through the temp directory (mkdtemp makes it 0700).
  ASSERT_EQ(::chmod(dir_.path().c_str(), 0711), 0);

  // In the group (as primary or as a supplementary group): served.
  std::string r = as_other_user(socket_, kNobody, kSocketGroup, {});
  EXPECT_TRUE(json::parse(r, nullptr, false).value("ok", false)) << r << "\n" << log_excerpt();
  r = as_other_user(socket_, kNobody, kNogroup, {kSocketGroup});
  EXPECT_TRUE(json::parse(r, nullptr, false).value("ok", false)) << r << "\n" << log_excerpt();

  // Outside: the kernel refuses on the file's mode.
  r = as_other_user(socket_, kNobody, kNogroup, {});
  EXPECT_EQ(r, "errno:" + std::to_string(EACCES)) << r;

  // Someone widened the mode: pkmd refuses on the peer's credentials.
  ASSERT_EQ(::chmod(socket_.c_str(), 0666), 0);
  r = as_other_user(socket_, kNobody, kNogroup, {});
  const json j = json::parse(r.substr(0, r.find('\n')), nullptr, false);
  EXPECT_FALSE(j.value("ok", true)) << r;
  EXPECT_EQ(j.value("error", json::object()).value("code", ""), "permission_denied") << r;
  // A root peer is still served, and nothing changed.
  const json s = raw_status();
  EXPECT_TRUE(s.value("ok", false)) << s.dump();
  EXPECT_EQ(s.value("state", ""), "disabled") << s.dump();
  const auto end = Clock::now() + 10s;
  while (Clock::now() < end && pkmd_->log().find("control socket: pid") == std::string::npos)
    std::this_thread::sleep_for(20ms);
  EXPECT_NE(pkmd_->log().find("control socket: pid"), std::string::npos) << "refusal not logged\n" << log_excerpt();
  ::chmod(socket_.c_str(), 0660);
}

TEST_F(PkmdSocket, TwentyClientsAtOnceAllGetAnswers) {
  constexpr int kClients = 20;
  // The fixture's readiness probe has closed; give the server a round to notice.
  std::this_thread::sleep_for(200ms);
  // All connected before any sends: 20 connections open at the same time.
  std::vector<RawClient> clients(kClients);
  for (auto& c : clients) ASSERT_EQ(c.connect_to(socket_), 0);
  for (int i = 0; i < kClients; ++i)
    clients[static_cast<std::size_t>(i)].send_all(R"({"cmd":"status","id":)" + std::to_string(i) + "}\n");
  int ok = 0, busy = 0;
  for (int i = 0; i < kClients; ++i) {
    auto& c = clients[static_cast<std::size_t>(i)];
    const auto line = c.read_line(10s);
    ASSERT_TRUE(line.has_value()) << "client " << i << " got no answer\n" << log_excerpt();
    const json r = json::parse(*line, nullptr, false);
    ASSERT_TRUE(r.is_object()) << *line;
    if (r.value("ok", false)) {
      ++ok;
      EXPECT_EQ(r["id"], i) << *line;
    } else {
      // Over the server's session and spare limits: told so, and closed (a documented answer).
      EXPECT_EQ(r.value("error", json::object()).value("code", ""), "busy") << *line;
      EXPECT_TRUE(c.closed_by_peer(10s));
      ++busy;
    }
  }
  std::cout << "[ measured ] " << kClients << " clients at once: " << ok << " served, " << busy << " told busy\n";
  EXPECT_EQ(ok + busy, kClients);
  // The server serves 16 sessions and answers a status on 4 spare connections; a connection
  // closed just before (a probe) may still be counted for a round.
  EXPECT_GE(ok, 19) << "fewer served than the server's 16 sessions and 4 spare connections";
  // Every served client can go on asking.
  for (auto& c : clients)
    if (c.connected() && !c.closed_by_peer(0ms)) {
      const json r = c.request(R"({"cmd":"stats"})");
      if (r.is_object()) {
        EXPECT_TRUE(r.value("ok", false)) << r.dump();
      }
    }
  clients.clear();

  // 20 pkmctl processes at once (each one short connection): all answered ok or busy,
  // never a hang or a connection failure.
  std::vector<std::thread> threads;
  std::atomic<int> served{0}, refused_busy{0}, other{0};
  for (int i = 0; i < kClients; ++i)
    threads.emplace_back([&, i] {
      const CtlResult r = pkmctl(socket_, "--json status", 30, dir_.file("err" + std::to_string(i)));
      if (r.exit_code == 0)
        ++served;
      else if (r.exit_code == 1 && r.err.find("[busy]") != std::string::npos)
        ++refused_busy;
      else
        ++other;
    });
  for (auto& t : threads) t.join();
  std::cout << "[ measured ] " << kClients << " pkmctl at once: " << served << " served, " << refused_busy << " busy\n";
  EXPECT_EQ(other.load(), 0);
  EXPECT_GE(served.load(), 16);
  EXPECT_TRUE(pkmd_->running());
}

// Sixteen forgotten connections hold every session: `pkmctl stop` and `pkmctl disable` still
// reach the machine mid-motion; other requests are told busy, and that is logged as a warning.
TEST_F(PkmdSocket, StopAndDisableGetThroughSixteenIdleConnectionsDuringAMotion) {
  ASSERT_NO_FATAL_FAILURE(enable());
  std::this_thread::sleep_for(200ms);  // the fixture's own connections are gone
  std::vector<RawClient> idle(15);
  for (auto& c : idle) ASSERT_EQ(c.connect_to(socket_), 0);
  RawClient mover(socket_);  // the 16th session: starts the motion, then sits idle too
  const json run = mover.request(R"({"cmd":"run","trajectory":"benchmark"})");
  ASSERT_TRUE(run.value("ok", false)) << run.dump() << "\n" << log_excerpt();
  ASSERT_GT(run["motion"].value("duration", 0.0), 1.5) << run.dump();

  const CtlResult busy = ctl("home", 15);
  EXPECT_EQ(busy.exit_code, 1) << busy.describe();
  EXPECT_NE(busy.err.find("[busy]"), std::string::npos) << busy.describe();
  const CtlResult stop = ctl("stop", 15);
  ASSERT_EQ(stop.exit_code, 0) << stop.describe() << "\n" << log_excerpt();
  EXPECT_NE(stop.out.find("stopping on the path"), std::string::npos) << stop.describe();
  json s = wait_status([](const json& j) { return is_state(j, "enabled"); }, 15s);
  ASSERT_TRUE(is_state(s, "enabled")) << s.dump();
  EXPECT_EQ(s["last_motion"].value("outcome", ""), "stopped") << s.dump();

  const CtlResult disable = ctl("disable", 15);
  ASSERT_EQ(disable.exit_code, 0) << disable.describe();
  s = wait_status([](const json& j) { return is_state(j, "disabled"); }, 15s);
  EXPECT_TRUE(is_state(s, "disabled")) << s.dump();
  const std::string log = pkmd_->log();
  EXPECT_NE(log.find("[warning] control socket: pid"), std::string::npos) << "busy not logged as a warning\n" << log;
  // The sessions themselves still work.
  EXPECT_TRUE(idle[0].request(R"({"cmd":"status"})").value("ok", false));
}

TEST_F(PkmdSocket, APartialLineDoesNotBlockOthers) {
  RawClient slow(socket_);
  ASSERT_TRUE(slow.connected());
  ASSERT_TRUE(slow.send_all(R"({"cmd":"sta)"));  // and nothing more for now
  // Others are served meanwhile, through pkmctl and raw.
  for (int i = 0; i < 3; ++i) {
    const CtlResult r = ctl("--json status", 10);
    EXPECT_EQ(r.exit_code, 0) << r.describe();
  }
  RawClient other(socket_);
  EXPECT_TRUE(other.request(R"({"cmd":"stats"})", 5s).value("ok", false));
  // A motion command works too: the supervisor is not stuck.
  ASSERT_NO_FATAL_FAILURE(enable());
  // The slow client finishes its line: its request is answered as a whole.
  EXPECT_FALSE(slow.read_line(100ms).has_value());  // nothing was answered early
  ASSERT_TRUE(slow.send_all("tus\",\"id\":\"slow\"}\n"));
  const auto line = slow.read_line(5s);
  ASSERT_TRUE(line.has_value()) << log_excerpt();
  const json r = json::parse(*line, nullptr, false);
  EXPECT_TRUE(r.value("ok", false)) << *line;
  EXPECT_EQ(r["id"], "slow") << *line;
  EXPECT_EQ(r.value("state", ""), "enabled") << *line;

  // Many silent clients (connected, nothing sent) and half-lines do not starve a client.
  std::vector<RawClient> idle(8);
  for (auto& c : idle) {
    ASSERT_EQ(c.connect_to(socket_), 0);
    c.send_all("{\"cmd\":");
  }
  const CtlResult r2 = ctl("--json status", 10);
  EXPECT_EQ(r2.exit_code, 0) << r2.describe();
}

// A connect-and-close flood (two loops, connect and close as fast as they can; one more that
// sends a status and closes) during a motion: every stop is answered (14 in a row were told
// "busy: too many clients" while closed connections filled the slots), the motion's own
// requests too, and the refusals the flood causes do not fill the log one line each (86,885
// warnings in 8 s, enough for journald's rate limit to drop a FAULT line).
TEST_F(PkmdSocket, AConnectAndCloseFloodTurnsNoStopAwayAndIsNotLoggedLineByLine) {
  ASSERT_NO_FATAL_FAILURE(enable());
  std::atomic<bool> done{false};
  std::atomic<long> connects{0};
  const sockaddr_un addr = [&] {
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", socket_.c_str());
    return a;
  }();
  const auto flood = [&](bool with_request) {
    for (long i = 0; i < 2'000'000 && !done; ++i) {
      const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
      if (fd < 0) continue;
      if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0) {
        ++connects;
        if (with_request) (void)!::send(fd, "{\"cmd\":\"status\"}\n", 17, MSG_NOSIGNAL);
      }
      ::close(fd);
    }
  };
  std::vector<std::thread> floods;
  floods.emplace_back(flood, false);
  floods.emplace_back(flood, false);
  floods.emplace_back(flood, true);
  const auto end_flood = [&] {
    done = true;
    for (auto& t : floods) t.join();
    floods.clear();
  };
  std::this_thread::sleep_for(200ms);
  // The move may be turned away while the flood's requesting connections hold every session
  // (it is retried; only stop, disable and status are promised an answer then): its refusals
  // are not the stops'.
  int answered = 0, busy = 0, move_busy = 0;
  for (int k = 0; k < 4; ++k) {
    RawClient m(socket_);
    const json mv = m.request(R"({"cmd":"move","pose":[0.01,0,0.8,0,0,0],"speed_scale":0.05})");
    if (mv.value("ok", false)) break;
    if (mv.is_object() && mv["error"].value("code", "") == "busy") ++move_busy;
  }
  for (int i = 0; i < 15; ++i) {
    RawClient c(socket_);
    const json r = c.request(R"({"cmd":"stop"})");
    if (r.value("ok", false)) ++answered;
    if (r.is_object() && r.contains("error") && r["error"].value("code", "") == "busy") ++busy;
    std::this_thread::sleep_for(50ms);
  }
  end_flood();
  std::cout << "[ measured ] " << connects.load() << " connections of the flood\n";
  EXPECT_EQ(answered, 15) << busy << " turned away busy\n" << log_excerpt().substr(0, 4000);
  EXPECT_EQ(busy, 0) << "stops turned away (and " << move_busy << " moves before them)";
  const json s = wait_status([](const json& j) { return is_state(j, "enabled") && j["motion"].is_null(); });
  EXPECT_TRUE(is_state(s, "enabled")) << s.dump();
  std::this_thread::sleep_for(200ms);
  const std::string log = pkmd_->log();
  std::size_t lines = 0;
  for (std::size_t at = log.find("turned away"); at != std::string::npos; at = log.find("turned away", at + 1)) ++lines;
  EXPECT_LE(lines, 12u) << "refusals logged one by one";
}

}  // namespace
}  // namespace pkmd::process_test
