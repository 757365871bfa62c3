// SPDX-License-Identifier: Apache-2.0
// `pkmctl watch` against a real pkmd: frames from the telemetry stream (--plain: one line
// each), the motion's name from status, exit 0 after --count and on SIGINT, exit 1 when pkmd
// goes away; and the stream against the recording of the same cycles: every double alike.
#include "../support/csv_rows.hpp"
#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

using PkmdWatch = PkmdTest;

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

TEST_F(PkmdWatch, PlainFramesThenExitZero) {
  const CtlResult r = ctl("watch --count 5 --plain", 30);
  ASSERT_EQ(r.exit_code, 0) << r.describe();
  const auto l = lines(r.out);
  ASSERT_EQ(l.size(), 5u) << r.describe();
  for (const std::string& f : l) {
    EXPECT_TRUE(f.starts_with("t=")) << f;
    EXPECT_NE(f.find(" state=disabled mode=decoupled fault=- motion=-"), std::string::npos) << f;
    EXPECT_NE(f.find(" e_um="), std::string::npos) << f;
    EXPECT_NE(f.find(" skipped=0"), std::string::npos) << f;  // pkmd's every line understood
  }
  EXPECT_TRUE(r.err.empty()) << r.err;
}

// Enabled and in a motion: the pose, the motion by the name status gave before the first
// sample, the state as status names it; the stream at another rate.
TEST_F(PkmdWatch, AMotionByItsNameAndThePose) {
  ASSERT_NO_FATAL_FAILURE(enable());
  ASSERT_EQ(ctl("run benchmark", 15).exit_code, 0) << log_excerpt();
  const CtlResult r = ctl("watch --count 3 --plain --rate 50", 30);
  ASSERT_EQ(r.exit_code, 0) << r.describe();
  const auto l = lines(r.out);
  ASSERT_EQ(l.size(), 3u) << r.describe();
  EXPECT_NE(l.back().find(" state=moving "), std::string::npos) << l.back();
  EXPECT_NE(l.back().find(":benchmark@"), std::string::npos) << l.back();
  EXPECT_NE(l.back().find(" pose_mm_deg="), std::string::npos) << l.back();
  ASSERT_EQ(ctl("stop", 15).exit_code, 0);
}

// A rate above pkmd's cycle rate is pkmd's refusal, said as pkmd says it: exit 1, no frame.
TEST_F(PkmdWatch, ARateAboveTheCycleRateIsRefused) {
  const CtlResult r = ctl("watch --rate 5000 --count 1 --plain", 30);
  EXPECT_EQ(r.exit_code, 1) << r.describe();
  EXPECT_NE(r.err.find("pkmctl: watch: subscribe: rate_hz 5000 is above the cycle rate (2000 Hz)"), std::string::npos)
      << r.describe();
  EXPECT_TRUE(r.out.empty()) << r.describe();
}

// SIGINT (Ctrl-C) ends it with exit 0; pkmd ending ends it with exit 1, saying so.
TEST_F(PkmdWatch, CtrlCIsExitZeroAndPkmdGoneIsExitOne) {
  const CtlResult i = run_bounded(
      "timeout",
      "--preserve-status -s INT 2 " + shell_quote(PKMCTL_BIN) + " --socket " + shell_quote(socket_) + " watch --plain",
      30, dir_.file("int.err"));
  EXPECT_EQ(i.exit_code, 0) << i.describe();
  EXPECT_GE(lines(i.out).size(), 2u) << i.describe();
  std::thread stopper([&] {
    std::this_thread::sleep_for(1500ms);
    pkmd_->terminate();
  });
  const CtlResult g = ctl("watch --plain", 60);
  stopper.join();
  EXPECT_EQ(g.exit_code, 1) << g.describe();
  EXPECT_NE(g.err.find("pkmctl: watch: pkmd closed the connection"), std::string::npos) << g.describe();
}

// The stream's samples and the recording of the same cycles carry the same doubles, bit for
// bit: both are pkmd's values in their shortest round-trip form.
TEST_F(PkmdWatch, StreamAndRecordingAgreeOnEveryDouble) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string f = dir_.file("run.csv");
  ASSERT_EQ(ctl("record start " + shell_quote(f), 15).exit_code, 0);
  ASSERT_EQ(ctl("run benchmark", 15).exit_code, 0) << log_excerpt();
  const CtlResult w = ctl("--json watch --rate 2000 --count 600", 60);
  ASSERT_EQ(ctl("stop", 15).exit_code, 0);
  ASSERT_EQ(ctl("record stop", 15).exit_code, 0);
  ASSERT_EQ(w.exit_code, 0) << w.describe();
  const auto rows = test_support::csv_rows(read_file(f));
  ASSERT_GT(rows.size(), 100u);
  std::map<std::uint64_t, const std::vector<std::string>*> by_cycle;
  for (std::size_t i = 1; i < rows.size(); ++i) by_cycle[std::stoull(rows[i][28])] = &rows[i];
  std::size_t compared = 0;
  for (const std::string& l : lines(w.out)) {
    const json s = json::parse(l, nullptr, false);
    ASSERT_TRUE(s.is_object()) << l;
    if (s.value("stream", "") != "sample") continue;
    const auto it = by_cycle.find(s["cycle"].get<std::uint64_t>());
    if (it == by_cycle.end()) continue;
    const auto& r = *it->second;
    EXPECT_EQ(s["t"].get<double>(), std::stod(r[0])) << l;
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_EQ(s["q_d"][j].get<double>(), std::stod(r[3 + j])) << l;
      EXPECT_EQ(s["q"][j].get<double>(), std::stod(r[9 + j])) << l;
      EXPECT_EQ(s["error"][j].get<double>(), std::stod(r[15 + j])) << l;
      EXPECT_EQ(s["current"][j].get<double>(), std::stod(r[21 + j])) << l;
    }
    EXPECT_EQ(s["fresh"].get<std::uint64_t>(), std::stoull(r[27])) << l;
    ++compared;
  }
  EXPECT_GT(compared, 300u) << w.describe();
}

}  // namespace
}  // namespace pkmd::process_test
