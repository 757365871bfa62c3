// SPDX-License-Identifier: Apache-2.0
// LineClient against a listening Unix socket of the test's own: the peer's bytes are written
// by the test, so every framing case (split lines, several lines in one write, a partial line
// before EOF, an endless line, a signal in the wait) is produced exactly.
#include "pkmd/daemon/line_client.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <string>
#include <thread>

#include "server_fixture.hpp"

namespace pkmd::daemon::test {
namespace {

using namespace std::chrono_literals;
using Read = LineClient::Read;

// A listening socket and the server end of the one connection made to it.
class Peer {
 public:
  explicit Peer(const std::string& path) {
    listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const sockaddr_un a = address_of(path);
    if (::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_fd_, 4) != 0)
      ADD_FAILURE() << "bind/listen " << path << ": " << std::strerror(errno);
  }
  ~Peer() {
    close_conn();
    if (listen_fd_ >= 0) ::close(listen_fd_);
  }
  Peer(const Peer&) = delete;
  Peer& operator=(const Peer&) = delete;

  // After the client's connect() (a Unix connect completes into the backlog).
  void accept() { conn_ = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC); }
  void write(const std::string& s) {
    ASSERT_EQ(::send(conn_, s.data(), s.size(), MSG_NOSIGNAL), static_cast<ssize_t>(s.size()));
  }
  std::string read_some() {
    char buf[256];
    const ssize_t n = ::recv(conn_, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
  }
  void close_conn() {
    if (conn_ >= 0) ::close(conn_);
    conn_ = -1;
  }

 private:
  int listen_fd_ = -1;
  int conn_ = -1;
};

class LineClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    peer_ = std::make_unique<Peer>(dir_.file("s.sock"));
    ASSERT_EQ(c_.connect(dir_.file("s.sock")), 0);
    peer_->accept();
  }
  TempDir dir_;
  std::unique_ptr<Peer> peer_;
  LineClient c_;
};

TEST(LineClientConnect, ReportsTheErrnoOfAFailedConnect) {
  TempDir dir;
  LineClient c;
  EXPECT_EQ(c.connect(dir.file("nobody-listens.sock")), ENOENT);
  EXPECT_FALSE(c.connected());
  EXPECT_EQ(c.connect(std::string(200, 'x')), ENAMETOOLONG);  // longer than sun_path
  EXPECT_EQ(c.connect(""), ENAMETOOLONG);
  std::string line;
  EXPECT_EQ(c.read_line(line, 10ms), Read::closed);  // not connected: nothing to wait for
  EXPECT_EQ(c.send_all("x\n"), EBADF);
}

TEST_F(LineClientTest, SendsEverythingAndSplitsLinesWhereverTheBytesBreak) {
  ASSERT_EQ(c_.send_all("{\"cmd\":\"status\"}\n"), 0);
  EXPECT_EQ(peer_->read_some(), "{\"cmd\":\"status\"}\n");
  peer_->write("a\nb");  // one whole line and the start of the next
  std::string line;
  ASSERT_EQ(c_.read_line(line, 5s), Read::line);
  EXPECT_EQ(line, "a");
  EXPECT_EQ(c_.buffered(), 1U);
  EXPECT_EQ(c_.read_line(line, 20ms), Read::timeout);  // "b" alone is not a line
  peer_->write("c\n\nd\n");
  ASSERT_EQ(c_.read_line(line, 5s), Read::line);
  EXPECT_EQ(line, "bc");
  ASSERT_EQ(c_.read_line(line, 5s), Read::line);
  EXPECT_EQ(line, "");  // an empty line is a line
  ASSERT_EQ(c_.read_line(line, 5s), Read::line);
  EXPECT_EQ(line, "d");
  EXPECT_EQ(c_.buffered(), 0U);
}

TEST_F(LineClientTest, APartialLineBeforeTheCloseIsClosedNotALine) {
  peer_->write("{\"ok\":tr");
  peer_->close_conn();
  std::string line = "untouched";
  EXPECT_EQ(c_.read_line(line, 5s), Read::closed);
  EXPECT_EQ(line, "untouched");
  EXPECT_TRUE(c_.closed_by_peer(0ms));  // already seen: no wait
  EXPECT_EQ(c_.read_line(line, 0ms), Read::closed);
}

TEST_F(LineClientTest, ClosedByPeerKeepsWhatArrivedFirst) {
  EXPECT_FALSE(c_.closed_by_peer(0ms));  // open, nothing there: looks once, no wait
  peer_->write("last words\n");
  peer_->close_conn();
  EXPECT_TRUE(c_.closed_by_peer(5s));
  std::string line;
  ASSERT_EQ(c_.read_line(line, 0ms), Read::line);
  EXPECT_EQ(line, "last words");
}

TEST_F(LineClientTest, ALineLongerThanTheLimitIsTooLongAndStaysSo) {
  c_.set_max_line_bytes(16);
  peer_->write(std::string(40, 'x'));
  std::string line;
  EXPECT_EQ(c_.read_line(line, 5s), Read::too_long);
  EXPECT_EQ(c_.read_line(line, 0ms), Read::too_long);  // the caller closes; nothing is dropped silently
}

// A peer that keeps sending without a '\n' (or without closing) cannot stretch a wait: the
// deadline is checked after every receive, not only when the socket runs dry. Shown with a
// wait of 0 ms on 64 KiB already queued: it takes one receive and returns, it does not drain
// the socket (which, from a peer that never stops, would never end).
TEST_F(LineClientTest, DataKeptComingDoesNotStretchTheWait) {
  peer_->write(std::string(65536, 'x'));
  std::string line;
  EXPECT_EQ(c_.read_line(line, 0ms), Read::timeout);
  EXPECT_GT(c_.buffered(), 0U);
  EXPECT_LT(c_.buffered(), 65536U);
  const std::size_t after_read = c_.buffered();
  EXPECT_FALSE(c_.closed_by_peer(0ms));
  EXPECT_LT(c_.buffered(), 65536U);
  EXPECT_GT(c_.buffered(), after_read);  // it did look, and kept what came
}

TEST_F(LineClientTest, SendingToAClosedPeerIsEpipeNotSigpipe) {
  peer_->close_conn();
  int e = 0;
  for (int i = 0; i < 100 && e == 0; ++i) e = c_.send_all(std::string(4096, 'x'));  // the first may still be buffered
  EXPECT_TRUE(e == EPIPE || e == ECONNRESET) << std::strerror(e);                   // and the test process is alive
}

TEST_F(LineClientTest, MovingKeepsTheConnectionAndTheBufferedBytes) {
  peer_->write("one\ntw");
  std::string line;
  ASSERT_EQ(c_.read_line(line, 5s), Read::line);
  LineClient moved(std::move(c_));
  EXPECT_FALSE(c_.connected());  // NOLINT(bugprone-use-after-move): the moved-from state is the point
  EXPECT_TRUE(moved.connected());
  peer_->write("o\n");
  ASSERT_EQ(moved.read_line(line, 5s), Read::line);
  EXPECT_EQ(line, "two");
}

volatile std::sig_atomic_t g_flag = 0;
extern "C" void on_usr1(int) { g_flag = 1; }

// A signal during the wait ends it with interrupted once the flag is set (pkmctl's Ctrl-C);
// without a flag the wait goes on. The signal is repeated until the reader returns, so it
// lands inside poll() whatever the scheduling.
TEST_F(LineClientTest, ASignalEndsTheWaitOnlyWhenTheInterruptFlagIsSet) {
  struct sigaction sa {};
  sa.sa_handler = on_usr1;  // no SA_RESTART: poll() returns EINTR
  struct sigaction old {};
  ASSERT_EQ(::sigaction(SIGUSR1, &sa, &old), 0);
  const pthread_t reader = ::pthread_self();
  auto pester = [&](std::atomic<bool>& done) {
    return std::thread([&done, reader] {
      while (!done.load()) {
        ::pthread_kill(reader, SIGUSR1);
        std::this_thread::sleep_for(5ms);
      }
    });
  };
  std::string line;
  {  // no flag: the signals are retried through, the wait ends at its timeout
    g_flag = 0;
    std::atomic<bool> done{false};
    std::thread t = pester(done);
    EXPECT_EQ(c_.read_line(line, 100ms), Read::timeout);
    done = true;
    t.join();
  }
  {  // with the flag
    g_flag = 0;
    c_.set_interrupt_flag(&g_flag);
    std::atomic<bool> done{false};
    std::thread t = pester(done);
    EXPECT_EQ(c_.read_line(line, 30s), Read::interrupted);
    done = true;
    t.join();
  }
  ::sigaction(SIGUSR1, &old, nullptr);
}

}  // namespace
}  // namespace pkmd::daemon::test
