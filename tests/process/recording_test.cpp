// SPDX-License-Identifier: Apache-2.0
// Recordings through the real daemon: only a new regular file in an allowed directory (the
// fixture passes its temp dir as --record-dir), never an existing file, a symlink's target or
// a place outside; rows at full precision with strictly increasing time and the cycle; `record
// stop` reports the rows and the gaps; names that are not UTF-8 get well-formed replies.
#include <sys/ptrace.h>

#include <charconv>
#include <cmath>

#include "../support/csv_rows.hpp"
#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

class PkmdRecording : public PkmdTest {
 protected:
  CtlResult record(const std::string& path) { return ctl("record start " + shell_quote(path), 15); }

  // The recording's rows (header first), split at ','.
  static std::vector<std::vector<std::string>> rows_of(const std::string& path) {
    return test_support::csv_rows(read_file(path));
  }

  static std::size_t column(const std::vector<std::string>& header, const std::string& name) {
    return static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  }
};

TEST_F(PkmdRecording, AnExistingFileIsRefusedAndKeepsItsContent) {
  const std::string f = dir_.file("precious.csv");
  write_file(f, "precious\n");
  const CtlResult r = record(f);
  EXPECT_EQ(r.exit_code, 1) << r.describe();
  EXPECT_NE(r.err.find("exists"), std::string::npos) << r.describe();
  std::this_thread::sleep_for(200ms);
  EXPECT_TRUE(read_file(f) == "precious\n") << "overwritten";
  EXPECT_NE(ctl("record stop", 15).out.find("not recording"), std::string::npos);
}

TEST_F(PkmdRecording, ASymlinkIsNotFollowedAndItsTargetKeepsItsContent) {
  TempDir outside;
  const std::string target = outside.file("target");
  write_file(target, "target\n");
  const std::string link = dir_.file("link.csv");
  ASSERT_EQ(::symlink(target.c_str(), link.c_str()), 0);
  const CtlResult r = record(link);
  EXPECT_EQ(r.exit_code, 1) << r.describe();
  EXPECT_NE(r.err.find("symbolic link"), std::string::npos) << r.describe();
  // A symlinked directory in the path, too.
  const std::string sub = dir_.file("sub");
  ASSERT_EQ(::symlink(outside.path().c_str(), sub.c_str()), 0);
  const CtlResult r2 = record(sub + "/run.csv");
  EXPECT_EQ(r2.exit_code, 1) << r2.describe();
  EXPECT_NE(r2.err.find("symbolic link"), std::string::npos) << r2.describe();
  std::this_thread::sleep_for(200ms);
  EXPECT_TRUE(read_file(target) == "target\n") << "the target was overwritten";
  EXPECT_FALSE(std::filesystem::exists(outside.file("run.csv")));
}

// A name a client chose goes into the log with its control bytes escaped: a newline in a
// recording's or a trajectory file's name could otherwise forge a log line of its own.
TEST_F(PkmdRecording, ANameWithANewlineCannotForgeALogLine) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string forged = "[2026-01-01 00:00:00.000] [pkmd] [info] motion 9 'home' completed";
  const std::string rec = dir_.file("a\n" + forged + ".csv");
  json req = {{"cmd", "record"}, {"action", "start"}, {"file", rec}};
  RawClient c(socket_);
  const json r = c.request(req.dump());
  ASSERT_TRUE(r.is_object()) << r;
  const json r2 = c.request(json{{"cmd", "run"}, {"file", dir_.file("b\n" + forged + ".csv")}}.dump());
  ASSERT_TRUE(r2.is_object()) << r2;
  (void)c.request(json{{"cmd", "record"}, {"action", "stop"}}.dump());
  std::this_thread::sleep_for(200ms);  // the log is asynchronous
  const std::string log = pkmd_->log();
  EXPECT_EQ(log.find("\n" + forged), std::string::npos) << log;
  EXPECT_NE(log.find("\\x0A" + forged), std::string::npos) << log;
}

TEST_F(PkmdRecording, PlacesOutsideTheAllowedDirectoryAreRefusedListingIt) {
  TempDir outside;
  // /proc/self/comm: an existing file outside, and harmless should a regression write it.
  for (const std::string& p :
       {outside.file("run.csv"), dir_.path() + "-elsewhere.csv", std::string("/proc/self/comm")}) {
    const CtlResult r = record(p);
    EXPECT_EQ(r.exit_code, 1) << r.describe();
    EXPECT_NE(r.err.find("not in a directory allowed for recordings"), std::string::npos) << r.describe();
    EXPECT_NE(r.err.find(dir_.path()), std::string::npos) << "lists the allowed one: " << r.describe();
  }
  // `..` out of the allowed directory, sent raw (pkmctl would resolve it itself).
  RawClient c(socket_);
  const std::string escape =
      dir_.path() + "/../" + std::filesystem::path(outside.path()).filename().string() + "/x.csv";
  const json r = c.request(json{{"cmd", "record"}, {"action", "start"}, {"file", escape}}.dump());
  EXPECT_EQ(r.value("ok", true), false) << r.dump();
  EXPECT_EQ(r["error"].value("code", ""), "refused") << r.dump();
  std::this_thread::sleep_for(200ms);
  EXPECT_TRUE(std::filesystem::is_empty(outside.path()));
}

TEST_F(PkmdRecording, FullPrecisionStrictlyIncreasingTimeAndTheRowsReported) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string f = dir_.file("run.csv");
  ASSERT_EQ(record(f).exit_code, 0);
  const json s0 = raw_status();
  // Half a second of machine time at least.
  wait_status([&](const json& s) { return s.value("cycles", 0ULL) > s0.value("cycles", 0ULL) + 1000; }, 20s);
  const CtlResult stop = ctl("--json record stop", 15);
  ASSERT_EQ(stop.exit_code, 0) << stop.describe();
  const json rep = stop.out_json();
  const auto rows = rows_of(f);
  ASSERT_GT(rows.size(), 1000u) << f;
  EXPECT_EQ(rep.value("rows", 0ULL), rows.size() - 1) << rep.dump();
  EXPECT_EQ(rep.value("gaps", 99ULL), 0ULL) << rep.dump();
  EXPECT_NE(rep.value("message", "").find("no gaps"), std::string::npos) << rep.dump();
  const auto& h = rows[0];
  const std::size_t t_col = column(h, "t_s"), c_col = column(h, "cycle");
  ASSERT_EQ(t_col, 0u);
  ASSERT_LT(c_col, h.size()) << "no cycle column";
  // Lockstep: each row is exactly one period (0.5 ms) after the last, to the nanosecond.
  const double t0 = std::stod(rows[1][t_col]);
  const auto c0 = std::stoull(rows[1][c_col]);
  double prev = -1;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), h.size()) << i;
    const double t = std::stod(rows[i][t_col]);
    const auto c = std::stoull(rows[i][c_col]);
    ASSERT_GT(t, prev) << "row " << i;
    ASSERT_EQ(c, c0 + (i - 1)) << "row " << i;
    ASSERT_NEAR(t - t0, static_cast<double>(c - c0) * 0.0005, 1e-9) << "row " << i << ": " << rows[i][t_col];
    prev = t;
  }
}

// The header names every unit (recording_format.hpp); each number in a row is the shortest
// text that reads back to the double pkmd had: it reads back and prints again to the same
// text, e = q_d - q holds to the last bit (a rounded q_d or q would break it), and t is an
// exact multiple of the period in nanoseconds; t strictly increases. Through a move, so
// that the values are not those of a machine at rest.
TEST_F(PkmdRecording, EveryNumberRoundTripsAndTimeStrictlyIncreases) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string f = dir_.file("move.csv");
  ASSERT_EQ(record(f).exit_code, 0);
  ASSERT_EQ(ctl("move 0.003 0.002 0.801 0.008 0.005 0.012 --wait", 60).exit_code, 0) << log_excerpt();
  ASSERT_EQ(ctl("record stop", 15).exit_code, 0);
  const auto rows = rows_of(f);
  ASSERT_GT(rows.size(), 100u);
  std::string header;
  for (const auto& c : rows[0]) header += (header.empty() ? "" : ",") + c;
  EXPECT_EQ(header,
            "t_s,state,mode,qd1_m,qd2_m,qd3_m,qd4_m,qd5_m,qd6_m,q1_m,q2_m,q3_m,q4_m,q5_m,q6_m,e1_m,e2_m,e3_m,e4_m,e5_m,"
            "e6_m,i1_A,i2_A,i3_A,i4_A,i5_A,i6_A,fresh,cycle");
  const auto shortest = [](const std::string& cell) {
    const double v = std::stod(cell);
    char b[32];
    const auto r = std::to_chars(b, b + sizeof b, v);
    return std::string(b, r.ptr) == cell;
  };
  double prev = -1;
  long long ns0 = -1;
  std::uint64_t c0 = 0;
  std::size_t checked_e = 0, moving = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const auto& r = rows[i];
    ASSERT_EQ(r.size(), 29u) << i;
    ASSERT_TRUE(shortest(r[0])) << "row " << i << ": t " << r[0];
    for (std::size_t k = 3; k < 27; ++k) ASSERT_TRUE(shortest(r[k])) << "row " << i << " column " << k << ": " << r[k];
    const double t = std::stod(r[0]);
    ASSERT_GT(t, prev) << "row " << i;
    prev = t;
    // Machine time is an integer count of nanoseconds times 1e-9, in lockstep one period a cycle.
    const long long ns = std::llround(t * 1e9);
    ASSERT_EQ(static_cast<double>(ns) * 1e-9, t) << "row " << i << ": " << r[0];
    const std::uint64_t c = std::stoull(r[28]);
    if (ns0 < 0) {
      ns0 = ns;
      c0 = c;
    }
    ASSERT_EQ(ns - ns0, static_cast<long long>(c - c0) * 500000) << "row " << i;
    moving += r[1] == "moving";
    bool any = false;
    for (std::size_t j = 0; j < 6; ++j) any = any || std::stod(r[15 + j]) != 0.0;
    if (!any) continue;  // not controlling: the error is published as 0
    for (std::size_t j = 0; j < 6; ++j)
      ASSERT_EQ(std::stod(r[15 + j]), std::stod(r[3 + j]) - std::stod(r[9 + j]))
          << "row " << i << " drive " << j + 1 << ": " << r[15 + j] << " = " << r[3 + j] << " - " << r[9 + j];
    ++checked_e;
  }
  EXPECT_GT(moving, 100u);
  EXPECT_GT(checked_e, rows.size() / 2);
}

// The supervisor stalls (its thread stopped by ptrace; the RT loop runs on) for longer than
// the telemetry ring holds (8192 samples, 4 s at 2 kHz): the samples lost are a gap, which
// `record stop` reports (and the log says), instead of a silently shorter file.
TEST_F(PkmdRecording, AStalledSupervisorShowsAsAGapInRecordStop) {
  const std::string f = dir_.file("run.csv");
  ASSERT_EQ(record(f).exit_code, 0);
  const auto c0 = raw_status().value("cycles", 0ULL);
  // The supervisor is pkmd's main thread; ptrace stops that one thread only.
  const pid_t pid = pkmd_->pid();
  if (::ptrace(PTRACE_SEIZE, pid, nullptr, nullptr) != 0) GTEST_SKIP() << "ptrace: " << std::strerror(errno);
  ASSERT_EQ(::ptrace(PTRACE_INTERRUPT, pid, nullptr, nullptr), 0) << std::strerror(errno);
  int st = 0;
  ASSERT_EQ(::waitpid(pid, &st, __WALL), pid);
  std::this_thread::sleep_for(6s);
  ASSERT_EQ(::ptrace(PTRACE_DETACH, pid, nullptr, nullptr), 0) << std::strerror(errno);
  ASSERT_TRUE(pkmd_->wait_until_answering(10s)) << log_excerpt();
  const auto c1 = wait_status([&](const json& s) { return s.value("cycles", 0ULL) > c0; }).value("cycles", 0ULL);
  const CtlResult stop = ctl("--json record stop", 15);
  ASSERT_EQ(stop.exit_code, 0) << stop.describe();
  const json rep = stop.out_json();
  if (rep.value("gaps", 0ULL) == 0 && c1 - c0 < 8192 + 2000)
    GTEST_SKIP() << "the RT loop ran only " << (c1 - c0) << " cycles in the stall: the ring did not overflow";
  EXPECT_GE(rep.value("gaps", 0ULL), 1ULL) << rep.dump();
  EXPECT_GT(rep.value("dropped_samples", 0ULL), 0ULL) << rep.dump();
  EXPECT_NE(rep.value("message", "").find("samples were lost"), std::string::npos) << rep.dump();
  // The file agrees: the cycle column jumps by exactly what was reported missing.
  const auto rows = rows_of(f);
  ASSERT_GT(rows.size(), 2u);
  const std::size_t cc = column(rows[0], "cycle");
  std::uint64_t missing = 0;
  for (std::size_t i = 2; i < rows.size(); ++i) missing += std::stoull(rows[i][cc]) - std::stoull(rows[i - 1][cc]) - 1;
  EXPECT_EQ(missing, rep.value("missing_cycles", 0ULL)) << rep.dump();
  EXPECT_EQ(rows.size() - 1, rep.value("rows", 0ULL));
  const auto end = Clock::now() + 5s;
  while (Clock::now() < end && pkmd_->log().find("[warning] recording to") == std::string::npos)
    std::this_thread::sleep_for(20ms);
  EXPECT_NE(pkmd_->log().find("[warning] recording to"), std::string::npos) << "the gap is not in the log";
}

// JSON carries UTF-8 only: a raw 0xff byte in a name cannot be a valid request; the daemon
// still answers with one well-formed line (the byte replaced in the quoted text), and goes on.
TEST_F(PkmdRecording, NamesThatAreNotUtf8GetWellFormedReplies) {
  RawClient c(socket_);
  for (const std::string& req : {"{\"cmd\":\"record\",\"action\":\"start\",\"file\":\"" + dir_.path() + "/\xff.csv\"}",
                                 "{\"cmd\":\"run\",\"file\":\"" + dir_.path() + "/\xff\xfe.csv\"}",
                                 std::string("{\"cmd\":\"record\",\"action\":\"\xff\"}")}) {
    ASSERT_TRUE(c.send_all(req + "\n"));
    const auto line = c.read_line(10s);
    ASSERT_TRUE(line.has_value()) << log_excerpt();
    EXPECT_TRUE(json::accept(*line)) << *line;
    const json r = json::parse(*line, nullptr, false);
    EXPECT_EQ(r.value("ok", true), false) << *line;
  }
  // The same names as valid JSON (U+00FF): refused or accepted with a reply that parses.
  for (const std::string& req :
       {json{{"cmd", "record"}, {"action", "start"}, {"file", dir_.path() + "/\u00ff.csv"}}.dump(),
        json{{"cmd", "record"}, {"action", "stop"}}.dump(),
        json{{"cmd", "run"}, {"file", dir_.path() + "/\u00ff.csv"}}.dump()}) {
    const json r = c.request(req);
    EXPECT_TRUE(r.is_object()) << req;
  }
  EXPECT_TRUE(raw_status().value("ok", false));
}

// "/dir//x1.csv" is recorded (it was refused as "a symbolic link"); control bytes in a name are
// refused with the reason; the policy's refusals are `refused`, a second start `busy`.
TEST_F(PkmdRecording, RepeatedSlashesAreRecordedControlBytesRefusedAndRefusalsCoded) {
  const CtlResult r = ctl("record start " + shell_quote(dir_.path() + "//x1.csv"), 15);
  EXPECT_EQ(r.exit_code, 0) << r.describe();
  RawClient c(socket_);
  const auto start = [&](const std::string& f) {
    return c.request(json{{"cmd", "record"}, {"action", "start"}, {"file", f}}.dump());
  };
  json again = start(dir_.file("x2.csv"));
  EXPECT_EQ(again["error"].value("code", ""), "busy") << again.dump();
  EXPECT_NE(again["error"].value("message", "").find("already recording to " + dir_.file("x1.csv")), std::string::npos)
      << again.dump();
  EXPECT_EQ(ctl("record stop", 15).exit_code, 0);
  EXPECT_TRUE(std::filesystem::is_regular_file(dir_.file("x1.csv")));
  for (const char* bad : {"a\x01.csv", "a\x1b[2J.csv", "a\tb.csv", "a\x7f.csv"}) {
    const json j = start(dir_.file(bad));
    EXPECT_EQ(j["error"].value("code", ""), "refused") << j.dump();
    EXPECT_NE(j["error"].value("message", "").find("control byte"), std::string::npos) << j.dump();
    EXPECT_FALSE(std::filesystem::exists(dir_.file(bad))) << j.dump();
  }
  const json outside = start("/var/tmp/x.csv");
  EXPECT_EQ(outside["error"].value("code", ""), "refused") << outside.dump();
}

// The allowed directory removed while a recording runs (rm -rf), then created again: record
// stop says the file was removed (it said "stopped: 6252 rows, no gaps"), a start meanwhile names
// the removed directory and what to do, and once it exists again it is recorded into (pkmd held
// the removed one: "a directory in the path does not exist" although it did).
class PkmdRecordingDirRemoved : public PkmdRecording {
 protected:
  std::vector<std::string> extra_args() const override {
    std::filesystem::create_directories(dir_.file("rec2"));
    return {"--record-dir", dir_.file("rec2")};
  }
};

TEST_F(PkmdRecordingDirRemoved, IsSaidByRecordStopAndOneCreatedAgainIsUsed) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string rec = dir_.file("rec2");
  ASSERT_EQ(record(rec + "/r1.csv").exit_code, 0);
  std::filesystem::remove_all(rec);
  std::this_thread::sleep_for(300ms);
  const CtlResult stop = ctl("record stop", 15);
  EXPECT_EQ(stop.exit_code, 1) << stop.describe();
  EXPECT_NE(stop.err.find("was removed while it was recorded"), std::string::npos) << stop.describe();
  EXPECT_NE(stop.err.find("[io_error]"), std::string::npos) << stop.describe();
  const CtlResult refused = record(rec + "/r2.csv");
  EXPECT_EQ(refused.exit_code, 1) << refused.describe();
  EXPECT_NE(refused.err.find("the recording directory " + rec + " was removed"), std::string::npos)
      << refused.describe();
  EXPECT_NE(refused.err.find("mkdir " + rec), std::string::npos) << refused.describe();
  std::filesystem::create_directory(rec);
  const CtlResult again = record(rec + "/r3.csv");
  EXPECT_EQ(again.exit_code, 0) << again.describe();
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(ctl("record stop", 15).exit_code, 0);
  EXPECT_GT(rows_of(rec + "/r3.csv").size(), 1u);
}

}  // namespace
}  // namespace pkmd::process_test
