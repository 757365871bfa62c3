// SPDX-License-Identifier: Apache-2.0
// Signals pkmd must not die of: a recording at the file-size limit (SIGXFSZ killed pkmd
// mid-motion, with no controlled stop and its socket left behind), stderr a pipe whose reader
// went away (SIGPIPE), a stray SIGUSR1, SIGUSR2 or SIGTSTP (the default ends or stops the
// process, RT loop and all). Each: the daemon answers afterwards, says what happened, and
// SIGTERM still ends it with the controlled stop (exit 0).
#include <fcntl.h>
#include <unistd.h>

#include <csignal>

#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

// RLIMIT_FSIZE 1 MiB: a recording reaches it in about a second of machine time (~470 bytes a
// row at 2 kHz); pkmd's own log stays far below it.
class PkmdAtTheFileSizeLimit : public PkmdTest {
 protected:
  void configure(PkmdProcess& p) override { p.set_file_size_limit(1u << 20); }
};

TEST_F(PkmdAtTheFileSizeLimit, ARecordingThatReachesItFailsSaidSoAndPkmdRunsOn) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string rec = dir_.file("r1.csv");
  ASSERT_EQ(ctl("record start " + shell_quote(rec), 15).exit_code, 0);
  const CtlResult run = ctl("run --wait benchmark", 120);
  EXPECT_EQ(run.exit_code, 0) << run.describe();
  // Enough rows for 1 MiB whatever the benchmark's length.
  const std::uint64_t c0 = raw_status().value("cycles", 0ULL);
  for (const auto until = Clock::now() + 60s; Clock::now() < until && pkmd_->running();) {
    if (raw_status().value("cycles", 0ULL) > c0 + 3000) break;
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(pkmd_->running()) << "pkmd died: " << describe_wait_status(pkmd_->exit_status().value_or(0)) << "\n"
                                << log_excerpt();
  const CtlResult stop = ctl("record stop", 15);
  EXPECT_EQ(stop.exit_code, 1) << stop.describe();
  EXPECT_NE(stop.err.find("File too large"), std::string::npos) << stop.describe();
  EXPECT_NE(stop.err.find("[io_error]"), std::string::npos) << stop.describe();
  EXPECT_TRUE(is_state(raw_status(), "enabled"));
  std::this_thread::sleep_for(200ms);  // the log is asynchronous
  EXPECT_NE(pkmd_->log().find("File too large"), std::string::npos) << log_excerpt();
  pkmd_->terminate();
  ASSERT_TRUE(pkmd_->exit_status());
  EXPECT_EQ(describe_wait_status(*pkmd_->exit_status()), "exit 0");
  EXPECT_FALSE(std::filesystem::exists(socket_)) << "the socket is removed at a controlled exit";
}

// stdout and stderr a pipe whose reader is gone before pkmd writes its first line.
class PkmdLoggingIntoABrokenPipe : public PkmdTest {
 protected:
  void configure(PkmdProcess& p) override {
    int fds[2];
    ASSERT_EQ(::pipe2(fds, O_CLOEXEC), 0);
    ::close(fds[0]);
    write_end_ = fds[1];
    p.set_output_fd(write_end_);
  }
  void SetUp() override {
    PkmdTest::SetUp();
    if (write_end_ >= 0) ::close(write_end_);
    write_end_ = -1;
  }
  int write_end_ = -1;
};

TEST_F(PkmdLoggingIntoABrokenPipe, RunsAndAnswersAsUsual) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const CtlResult home = ctl("home --wait", 60);
  EXPECT_EQ(home.exit_code, 0) << home.describe();
  EXPECT_TRUE(pkmd_->running());
  pkmd_->terminate();
  ASSERT_TRUE(pkmd_->exit_status());
  EXPECT_EQ(describe_wait_status(*pkmd_->exit_status()), "exit 0");
}

class PkmdSignals : public PkmdTest {};

// SIGUSR1, SIGUSR2 and SIGTSTP are logged and ignored: the machine stays enabled and answering.
TEST_F(PkmdSignals, StraySignalsAreLoggedAndIgnored) {
  ASSERT_NO_FATAL_FAILURE(enable());
  for (const int sig : {SIGUSR1, SIGUSR2, SIGTSTP, SIGTTOU, SIGTTIN}) {
    pkmd_->signal(sig);
    const json s = wait_status([](const json& j) { return !j.empty(); }, 10s);
    EXPECT_TRUE(is_state(s, "enabled")) << strsignal(sig) << ": " << s.dump() << "\n" << log_excerpt();
    ASSERT_TRUE(pkmd_->running()) << strsignal(sig)
                                  << " ended pkmd: " << describe_wait_status(pkmd_->exit_status().value_or(0));
  }
  std::this_thread::sleep_for(200ms);
  const std::string log = pkmd_->log();
  for (const char* name : {"SIGUSR1", "SIGUSR2", "SIGTSTP"})
    EXPECT_NE(log.find(std::string("signal ") + name), std::string::npos) << name << "\n" << log;
  EXPECT_EQ(ctl("home --wait", 60).exit_code, 0);
}

}  // namespace
}  // namespace pkmd::process_test
