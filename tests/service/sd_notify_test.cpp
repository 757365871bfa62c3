// SPDX-License-Identifier: Apache-2.0
// The sd_notify wrapper against a notification socket of the test's own (what systemd does for a
// Type=notify service: a datagram socket named by NOTIFY_SOCKET), and without one (every call a
// harmless no-op). The watchdog period comes from WATCHDOG_USEC/WATCHDOG_PID as systemd sets them.
#include "pkmd/daemon/sd_notify.hpp"

#include <gtest/gtest.h>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

namespace {

using namespace pkmd::daemon;
using std::chrono::microseconds;

// The variables the wrapper reads; each test starts without them and leaves none behind.
class SdNotify : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* v : kVars) {
      const char* old = std::getenv(v);
      saved_.push_back(old != nullptr ? std::optional<std::string>(old) : std::nullopt);
      ::unsetenv(v);
    }
  }
  void TearDown() override {
    for (std::size_t i = 0; i < std::size(kVars); ++i) {
      if (saved_[i]) {
        ::setenv(kVars[i], saved_[i]->c_str(), 1);
      } else {
        ::unsetenv(kVars[i]);
      }
    }
    if (fd_ >= 0) ::close(fd_);
    if (!path_.empty()) ::unlink(path_.c_str());
  }

  // A datagram socket bound at a fresh path (or, with `abstract`, an abstract name), exported
  // as NOTIFY_SOCKET. Receives time out after 2 s so that a missing message fails, not hangs.
  void listen(bool abstract = false) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    ASSERT_GE(fd_, 0) << std::strerror(errno);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    const std::string name = "pkmd-notify-test-" + std::to_string(::getpid()) + "-" +
                             ::testing::UnitTest::GetInstance()->current_test_info()->name();
    socklen_t len = 0;
    std::string env;
    if (abstract) {
      addr.sun_path[0] = '\0';
      std::memcpy(addr.sun_path + 1, name.data(), name.size());
      len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + name.size());
      env = "@" + name;
    } else {
      const char* tmp = std::getenv("TMPDIR");
      path_ = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/" + name + ".sock";
      ASSERT_LT(path_.size(), sizeof addr.sun_path);
      ::unlink(path_.c_str());
      std::memcpy(addr.sun_path, path_.c_str(), path_.size() + 1);
      len = sizeof addr;
      env = path_;
    }
    ASSERT_EQ(::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), len), 0) << std::strerror(errno);
    timeval tv{2, 0};
    ASSERT_EQ(::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv), 0);
    ::setenv("NOTIFY_SOCKET", env.c_str(), 1);
  }

  // The next datagram, or "<timeout>".
  std::string receive() {
    char buf[4096];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    if (n < 0) return "<timeout>";
    return std::string(buf, static_cast<std::size_t>(n));
  }

  // Nothing further queued (a call must send exactly one datagram).
  bool queue_empty() {
    char buf[16];
    return ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT) < 0 && (errno == EAGAIN || errno == EWOULDBLOCK);
  }

  static constexpr const char* kVars[] = {"NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID", "JOURNAL_STREAM"};
  std::vector<std::optional<std::string>> saved_;
  int fd_ = -1;
  std::string path_;
};

void expect_sent(const NotifyResult& r) {
  EXPECT_EQ(r.status, NotifyStatus::sent) << to_string(r.status) << ", errno " << r.error;
  EXPECT_TRUE(r.sent());
  EXPECT_TRUE(r.ok());
  EXPECT_EQ(r.error, 0);
}

TEST_F(SdNotify, WithoutNotifySocketEveryCallIsAHarmlessNoOp) {
  EXPECT_FALSE(under_systemd());
  for (const NotifyResult& r :
       {notify_ready(), notify_ready("up"), notify_watchdog(), notify_reloading(), notify_stopping(),
        notify_status("hello"), notify_extend_timeout(microseconds(1000000))}) {
    EXPECT_EQ(r.status, NotifyStatus::not_under_systemd);
    EXPECT_FALSE(r.sent());
    EXPECT_TRUE(r.ok());
    EXPECT_EQ(r.error, 0);
  }
  EXPECT_FALSE(watchdog_interval().has_value());
  EXPECT_FALSE(watchdog_config().enabled);
}

TEST_F(SdNotify, EmptyNotifySocketCountsAsUnset) {
  ::setenv("NOTIFY_SOCKET", "", 1);
  EXPECT_FALSE(under_systemd());
  EXPECT_EQ(notify_ready().status, NotifyStatus::not_under_systemd);
}

TEST_F(SdNotify, ReadySendsReady) {
  listen();
  EXPECT_TRUE(under_systemd());
  expect_sent(notify_ready());
  EXPECT_EQ(receive(), "READY=1");
  EXPECT_TRUE(queue_empty());
}

TEST_F(SdNotify, ReadyWithStatusIsOneDatagram) {
  listen();
  expect_sent(notify_ready("drives up, loop running"));
  EXPECT_EQ(receive(), "READY=1\nSTATUS=drives up, loop running");
  EXPECT_TRUE(queue_empty());
}

TEST_F(SdNotify, ReadyReachesAnAbstractSocket) {
  listen(/*abstract=*/true);
  expect_sent(notify_ready());
  EXPECT_EQ(receive(), "READY=1");
}

TEST_F(SdNotify, WatchdogStoppingStatusAndExtendTimeout) {
  listen();
  expect_sent(notify_watchdog());
  EXPECT_EQ(receive(), "WATCHDOG=1");
  expect_sent(notify_stopping());
  EXPECT_EQ(receive(), "STOPPING=1");
  expect_sent(notify_status("bringing up drives: 4 of 6"));
  EXPECT_EQ(receive(), "STATUS=bringing up drives: 4 of 6");
  expect_sent(notify_extend_timeout(microseconds(5000000)));
  EXPECT_EQ(receive(), "EXTEND_TIMEOUT_USEC=5000000");
  expect_sent(notify_extend_timeout(microseconds(-3)));
  EXPECT_EQ(receive(), "EXTEND_TIMEOUT_USEC=0");
  EXPECT_TRUE(queue_empty());
}

TEST_F(SdNotify, ReloadingCarriesTheMonotonicTime) {
  listen();
  timespec before{};
  ::clock_gettime(CLOCK_MONOTONIC, &before);
  expect_sent(notify_reloading());
  const std::string m = receive();
  const std::string head = "RELOADING=1\nMONOTONIC_USEC=";
  ASSERT_EQ(m.substr(0, head.size()), head) << m;
  const std::string digits = m.substr(head.size());
  ASSERT_FALSE(digits.empty());
  EXPECT_EQ(digits.find_first_not_of("0123456789"), std::string::npos) << digits;
  const long long usec = std::stoll(digits);
  const long long before_usec = static_cast<long long>(before.tv_sec) * 1000000LL + before.tv_nsec / 1000;
  EXPECT_GE(usec, before_usec);
  EXPECT_LT(usec - before_usec, 10000000LL);  // within 10 s of the call
}

// A line break would start a second assignment: a status text must not be able to send READY=1.
TEST_F(SdNotify, StatusTextCannotInjectAssignments) {
  listen();
  expect_sent(notify_status("fault\nREADY=1\r\nWATCHDOG=1"));
  EXPECT_EQ(receive(), "STATUS=fault READY=1  WATCHDOG=1");
  expect_sent(notify_ready("a\nSTOPPING=1"));
  EXPECT_EQ(receive(), "READY=1\nSTATUS=a STOPPING=1");
}

TEST_F(SdNotify, UnreachableSocketIsAFailureWithErrno) {
  ::setenv("NOTIFY_SOCKET", "/nonexistent-pkmd-dir/notify.sock", 1);
  const NotifyResult r = notify_ready();
  EXPECT_EQ(r.status, NotifyStatus::failed);
  EXPECT_FALSE(r.ok());
  EXPECT_GT(r.error, 0);
  EXPECT_STRNE(to_string(r.status), "");
}

TEST_F(SdNotify, WatchdogIntervalIsAQuarterOfTheTimeout) {
  ::setenv("WATCHDOG_USEC", "2000000", 1);
  ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
  const WatchdogConfig c = watchdog_config();
  EXPECT_TRUE(c.enabled);
  EXPECT_EQ(c.error, 0);
  EXPECT_EQ(c.timeout, microseconds(2000000));
  ASSERT_TRUE(watchdog_interval().has_value());
  EXPECT_EQ(*watchdog_interval(), microseconds(500000));
  // Reading it does not consume it (the supervisor may ask again).
  EXPECT_TRUE(watchdog_interval().has_value());
  EXPECT_NE(std::getenv("WATCHDOG_USEC"), nullptr);
}

TEST_F(SdNotify, WatchdogWithoutPidIsForThisProcess) {
  ::setenv("WATCHDOG_USEC", "500000", 1);
  ASSERT_TRUE(watchdog_interval().has_value());
  EXPECT_EQ(*watchdog_interval(), microseconds(125000));
}

// WATCHDOG_PID names another process (the variables were inherited from a parent that is the
// service): not our watchdog.
TEST_F(SdNotify, WatchdogForAnotherPidIsNotOurs) {
  ::setenv("WATCHDOG_USEC", "2000000", 1);
  ::setenv("WATCHDOG_PID", std::to_string(::getpid() + 1).c_str(), 1);
  EXPECT_FALSE(watchdog_config().enabled);
  EXPECT_FALSE(watchdog_interval().has_value());
}

TEST_F(SdNotify, NoOrBadWatchdogVariablesMeanNoWatchdog) {
  EXPECT_FALSE(watchdog_interval().has_value());
  ::setenv("WATCHDOG_USEC", "two seconds", 1);
  EXPECT_FALSE(watchdog_interval().has_value());
  EXPECT_FALSE(watchdog_config().enabled);
  EXPECT_NE(watchdog_config().error, 0);
  ::setenv("WATCHDOG_USEC", "0", 1);
  EXPECT_FALSE(watchdog_interval().has_value());
  ::setenv("WATCHDOG_USEC", "2000000", 1);
  ::setenv("WATCHDOG_PID", "not-a-pid", 1);
  EXPECT_FALSE(watchdog_interval().has_value());
}

TEST_F(SdNotify, StderrIsJournalOnlyWhenJournalStreamNamesStderr) {
  EXPECT_FALSE(stderr_is_journal());
  struct stat st {};
  ASSERT_EQ(::fstat(2, &st), 0);
  const std::string mine = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
  ::setenv("JOURNAL_STREAM", mine.c_str(), 1);
  EXPECT_TRUE(stderr_is_journal());
  const std::string other = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino + 1);
  ::setenv("JOURNAL_STREAM", other.c_str(), 1);
  EXPECT_FALSE(stderr_is_journal());
  for (const char* bad : {"", "garbage", "12", "12:", ":34", "12:34x"}) {
    ::setenv("JOURNAL_STREAM", bad, 1);
    EXPECT_FALSE(stderr_is_journal()) << bad;
  }
}

}  // namespace
