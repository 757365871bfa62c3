// SPDX-License-Identifier: Apache-2.0
// SIGTERM/SIGINT during a motion: controlled stop (decelerate on the path, hold, disable),
// then exit 0; at standstill: disable, exit 0. The socket is removed.
#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

class PkmdShutdown : public PkmdTest {
 protected:
  // Signals pkmd mid-benchmark and checks the exit and the log's sequence.
  void signal_mid_motion(int sig, const char* name) {
    ASSERT_NO_FATAL_FAILURE(enable());
    const CtlResult run = ctl("run benchmark", 15);
    ASSERT_EQ(run.exit_code, 0) << run.describe();
    // Well into the motion (the approach is over by then), at speed.
    const json s = wait_status([](const json& j) {
      return is_state(j, "moving") && j["motion"].is_object() && j["motion"].value("t", 0.0) > 0.5;
    });
    ASSERT_TRUE(is_state(s, "moving")) << s.dump();

    pkmd_->signal(sig);
    const auto st = pkmd_->wait_exit(15s);
    ASSERT_TRUE(st.has_value()) << "pkmd still running 15 s after " << name << "\n" << log_excerpt();
    EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << describe_wait_status(*st) << "\n" << log_excerpt();

    const std::string log = pkmd_->log();
    const auto sig_at = log.find(std::string("signal ") + name + ": stopping");
    ASSERT_NE(sig_at, std::string::npos) << log;
    const auto stopping_at = log.find("state: stopping", sig_at);
    ASSERT_NE(stopping_at, std::string::npos) << "no controlled stop after the signal\n" << log;
    const auto holding_at = log.find("state: holding", stopping_at);
    EXPECT_NE(holding_at, std::string::npos) << "did not hold after the stop\n" << log;
    const auto disabled_at = log.find("state: disabled", stopping_at);
    ASSERT_NE(disabled_at, std::string::npos) << "drives not disabled after the stop\n" << log;
    if (holding_at != std::string::npos) {
      EXPECT_LT(holding_at, disabled_at) << log;
    }
    EXPECT_EQ(log.find("FAULT"), std::string::npos) << log;
    EXPECT_EQ(log.find("did not finish in time"), std::string::npos) << log;
    EXPECT_NE(log.find("motion 1 'benchmark' stopped"), std::string::npos) << log;
    EXPECT_NE(log.find("loop statistics at shutdown"), std::string::npos) << log;
    EXPECT_FALSE(std::filesystem::exists(socket_)) << "socket left behind";
  }
};

TEST_F(PkmdShutdown, SigtermDuringBenchmarkIsAControlledStopThenExit0) { signal_mid_motion(SIGTERM, "SIGTERM"); }

TEST_F(PkmdShutdown, SigintDuringBenchmarkIsAControlledStopThenExit0) { signal_mid_motion(SIGINT, "SIGINT"); }

TEST_F(PkmdShutdown, SigtermWhileHoldingDisablesAndExits0) {
  ASSERT_NO_FATAL_FAILURE(enable());
  pkmd_->signal(SIGTERM);
  const auto st = pkmd_->wait_exit(15s);
  ASSERT_TRUE(st.has_value()) << log_excerpt();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << describe_wait_status(*st) << "\n" << log_excerpt();
  const std::string log = pkmd_->log();
  const auto sig_at = log.find("signal SIGTERM: stopping");
  ASSERT_NE(sig_at, std::string::npos) << log;
  EXPECT_NE(log.find("state: disabled", sig_at), std::string::npos) << log;
  EXPECT_EQ(log.find("FAULT"), std::string::npos) << log;
  EXPECT_FALSE(std::filesystem::exists(socket_));
}

}  // namespace
}  // namespace pkmd::process_test
