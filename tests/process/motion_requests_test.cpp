// SPDX-License-Identifier: Apache-2.0
// Motion requests through pkmd and pkmctl: every check of a request is bounded before it
// samples anything (a trajectory file spanning 1e15 s held the supervisor, and with it every
// client, stop, SIGTERM and the watchdog), messages say what is wrong with the value, and a
// machine beyond the pitch bound (left there by a fault, moved by hand) can be enabled and
// sent home. The loopback plant runs in lockstep; no assertion on wall-clock time (the
// durations are printed as measurements).
#include <sys/socket.h>
#include <sys/un.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

// A file near the largest the limits allow, slow to check: 475,600 rows 0.25 ms apart, 118.9 s
// of one pose (a motion may last 120 s).
std::string largest_allowed_file() {
  std::string text = "t,x,y,z,a,b,c\n";
  text.reserve(16u << 20);
  char row[96];
  for (int i = 0; i < 475'600; ++i) {
    std::snprintf(row, sizeof row, "%.5f,0,0,0.8,0,0,0\n", i * 0.00025);
    text += row;
  }
  return text;
}

class PkmdMotionRequests : public PkmdTest {
 protected:
  // `pkmctl run --file F`, timed (printed, never asserted).
  CtlResult run_file(const std::string& path, const char* label) {
    const auto t0 = Clock::now();
    CtlResult r = ctl("run --file " + shell_quote(path), 60);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    std::cout << "[ measured ] run --file (" << label << ") answered in " << ms << " ms\n";
    return r;
  }
  std::string write_csv(const std::string& name, const std::string& text) {
    const std::string path = dir_.file(name);
    write_file(path, text);
    return path;
  }
};

// A file whose last row is at 1e15 s (or 1e4 s) is refused at that row, naming the limit;
// while it is handled another client is answered; a recording running meanwhile keeps its
// rows; nothing moves.
TEST_F(PkmdMotionRequests, FilesSpanningLongerThanAMotionAreRefusedAndTheDaemonKeepsAnswering) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string rec = dir_.file("rec.csv");
  const CtlResult start = ctl("record start " + shell_quote(rec), 15);
  ASSERT_EQ(start.exit_code, 0) << start.describe();
  const json before = essential(raw_status());

  for (const char* last : {"1e15", "1e4"}) {
    const std::string path =
        write_csv(std::string("span_") + last + ".csv",
                  "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n1,0.01,0,0.8,0,0,0\n" + std::string(last) + ",0.01,0,0.8,0,0,0\n");
    // Another client asks for status while the request is handled.
    std::atomic<bool> answered{false};
    std::thread other([&] {
      RawClient c(socket_);
      const json j = c.request(R"({"cmd":"status"})", 10s);
      answered = j.is_object() && j.value("ok", false);
    });
    const CtlResult r = run_file(path, last);
    other.join();
    EXPECT_TRUE(answered) << "status not answered while the file was checked";
    EXPECT_EQ(r.exit_code, 1) << r.describe();
    EXPECT_NE(r.err.find("[refused]"), std::string::npos) << r.describe();
    EXPECT_NE(r.err.find("span_" + std::string(last) + ".csv:4:"), std::string::npos)
        << "names the row: " << r.describe();
    EXPECT_NE(r.err.find("more than the 120 s a motion may last"), std::string::npos) << r.describe();
  }
  EXPECT_EQ(essential(raw_status()), before);
  EXPECT_EQ(raw_status().value("state", ""), "enabled");

  // The recording went on: more rows than its header once it is stopped.
  std::this_thread::sleep_for(100ms);
  const CtlResult stop = ctl("record stop", 15);
  ASSERT_EQ(stop.exit_code, 0) << stop.describe();
  const std::string text = read_file(rec);
  EXPECT_GT(std::count(text.begin(), text.end(), '\n'), 10) << text.substr(0, 300);
}

// The largest request the limits allow, checked in full and refused only at its end: a file
// of 119.9 s with rows a check period apart (4 kHz, 475,604 rows) whose last row keeps a
// strut inside its stroke but closer to the end than the motion check's margin. Both checks
// sample everything; the time it took is printed (the figure for the README).
TEST_F(PkmdMotionRequests, TheLargestFileTheLimitsAllowIsCheckedInFullAndRefusedAtItsEnd) {
  ASSERT_NO_FATAL_FAILURE(enable());
  std::string text = "t,x,y,z,a,b,c\n";
  text.reserve(16u << 20);
  char row[96];
  const int rows = 475'600;
  for (int i = 0; i < rows; ++i) {
    std::snprintf(row, sizeof row, "%.5f,0,0,0.8,0,0,0\n", i * 0.00025);
    text += row;
  }
  // 0.25 m up over the last second, to z = 1.05 m: the struts reach 1.1428 m, inside the
  // 1.15 m stroke (the file's check) but past the motion check's 10 mm margin (1.14 m).
  for (int k = 1; k <= 4; ++k) {
    std::snprintf(row, sizeof row, "%.5f,0,0,%.4f,0,0,0\n", (rows - 1) * 0.00025 + 0.25 * k, 0.8 + 0.25 * k / 4.0);
    text += row;
  }
  const std::string path = write_csv("largest.csv", text);
  const CtlResult r = run_file(path, "119.9 s at 4 kHz, refused at its end");
  EXPECT_EQ(r.exit_code, 1) << r.describe();
  EXPECT_NE(r.err.find("strut longer than its stroke limit"), std::string::npos) << r.describe();
  EXPECT_NE(r.err.find("t = 119."), std::string::npos) << "refused at its end: " << r.describe();
  EXPECT_EQ(raw_status().value("state", ""), "enabled");
}

// The same largest file under systemd's watchdog (WATCHDOG_USEC 40 ms: a ping every 10 ms
// while the loop advances). The check runs on the supervisor's thread for most of a second
// of CPU; the watchdog is pinged throughout, so that the service is not killed as hung
// while it checks a request its limits allow. (Before, no ping came until the reply: under
// WatchdogSec=2s and load, 3 s without one.) Counts pings, not times: at least 5 while the
// request is handled, where a blocked supervisor sends at most the ones already queued.
class PkmdMotionRequestsUnderTheWatchdog : public PkmdMotionRequests {
 protected:
  void SetUp() override {
    notify_path_ = dir_.file("notify.sock");
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    ASSERT_GE(fd_, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", notify_path_.c_str());
    ASSERT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0) << std::strerror(errno);
    // Read from the start, as systemd does: a full datagram queue would block pkmd's
    // sd_notify() and with it the supervisor.
    reader_ = std::thread([this] {
      char buf[512];
      while (!done_) {
        const ssize_t got = ::recv(fd_, buf, sizeof buf - 1, 0);
        if (got < 0) {
          std::this_thread::sleep_for(1ms);
          continue;
        }
        buf[got] = '\0';
        if (std::strstr(buf, "WATCHDOG=1")) {
          ++pings_;
          if (in_request_) ++during_;
        }
      }
    });
    ::setenv("NOTIFY_SOCKET", notify_path_.c_str(), 1);
    ::setenv("WATCHDOG_USEC", "40000", 1);
    PkmdMotionRequests::SetUp();
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
  }
  void TearDown() override {
    PkmdMotionRequests::TearDown();
    done_ = true;
    if (reader_.joinable()) reader_.join();
    if (fd_ >= 0) ::close(fd_);
  }
  std::string notify_path_;
  int fd_ = -1;
  std::thread reader_;
  std::atomic<bool> done_{false}, in_request_{false};
  std::atomic<int> pings_{0}, during_{0};
};

TEST_F(PkmdMotionRequestsUnderTheWatchdog, TheWatchdogIsPingedWhileTheLargestFileIsChecked) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string path = write_csv("largest.csv", largest_allowed_file());
  const auto until = Clock::now() + 10s;
  while (pings_ == 0 && Clock::now() < until) std::this_thread::sleep_for(10ms);
  ASSERT_GT(pings_.load(), 0) << "pkmd never pinged the watchdog";
  std::this_thread::sleep_for(50ms);  // pings queued before the request are counted before it
  in_request_ = true;
  const CtlResult r = run_file(path, "119.9 s at 4 kHz, under the watchdog");
  in_request_ = false;
  std::cout << "[ measured ] WATCHDOG=1 pings while the file was checked: " << during_.load() << "\n";
  EXPECT_EQ(r.exit_code, 0) << r.describe();
  EXPECT_GE(during_.load(), 5) << "the supervisor stopped pinging the watchdog while it checked the file";
  EXPECT_EQ(ctl("stop", 15).exit_code, 0);
}

// 1e308 is finite: out of range, said with the value, never "non-finite": by pkmd's request
// parser (sent raw, as another client might) and by pkmctl before it sends anything.
TEST_F(PkmdMotionRequests, AMoveTo1e308IsOutOfRangeWithTheValue) {
  ASSERT_NO_FATAL_FAILURE(enable());
  for (const char* pose : {"[1e308,0,0.8,0,0,0]", "[0,0,0.8,0,0,1e308]"}) {
    RawClient c(socket_);
    const json r = c.request(std::string(R"({"cmd":"move","pose":)") + pose + "}");
    ASSERT_TRUE(r.is_object()) << pose;
    EXPECT_FALSE(r.value("ok", true)) << r.dump();
    const std::string m = r.contains("error") ? r["error"].value("message", std::string()) : std::string();
    EXPECT_NE(m.find("= 1e+308"), std::string::npos) << m;
    EXPECT_NE(m.find("is outside"), std::string::npos) << m;
    EXPECT_EQ(m.find("non-finite"), std::string::npos) << m;
  }
  for (const char* pose : {"1e308 0 0.8 0 0 0", "0 0 0.8 0 0 1e308"}) {
    const CtlResult r = ctl(std::string("move ") + pose, 15);
    EXPECT_EQ(r.exit_code, 2) << r.describe();
    EXPECT_NE(r.err.find("1e308 is out of range"), std::string::npos) << r.describe();
    EXPECT_EQ(r.err.find("non-finite"), std::string::npos) << r.describe();
  }
  // Inside the parser's range but outside every stroke: the strut and its length; farther
  // than any strut reaches: the coordinate and the reach.
  const CtlResult up = ctl("move 0 0 2.0 0 0 0", 15);
  EXPECT_NE(up.err.find("target pose refused: z = 2 m is out of range"), std::string::npos) << up.describe();
  const CtlResult far = ctl("move 0 0 1.4 0 0 0", 15);
  EXPECT_EQ(far.exit_code, 1) << far.describe();
  EXPECT_NE(far.err.find("target pose refused: strut longer than its stroke limit (strut 1: q = "), std::string::npos)
      << far.describe();
}

// `move 0 0 0.8 0 1.5 0` was accepted and faulted on the way (FK at 84.5 deg); refused now,
// naming the pitch, and nothing moves.
TEST_F(PkmdMotionRequests, AMovePastThePitchBoundIsRefusedNamingTheAngle) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const json before = essential(raw_status());
  const CtlResult r = ctl("move 0 0 0.8 0 1.5 0", 15);
  EXPECT_EQ(r.exit_code, 1) << r.describe();
  EXPECT_NE(r.err.find("pitch |b| too close to 90 deg"), std::string::npos) << r.describe();
  EXPECT_NE(r.err.find("limit 80 deg"), std::string::npos) << r.describe();
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(essential(raw_status()), before);
}

// A NUL in a file: named with its line and column, and the whole message arrives (it was cut
// at the NUL where pkmctl printed it).
TEST_F(PkmdMotionRequests, ANulByteInAFileIsNamedAndTheMessageArrivesWhole) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string path =
      write_csv("nul.csv", std::string("t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n1,0.01,\0,0.8,0,0,0\n", 49));
  const CtlResult r = run_file(path, "NUL byte");
  EXPECT_EQ(r.exit_code, 1) << r.describe();
  EXPECT_NE(r.err.find("nul.csv:3:8: control byte 0x00 (NUL) in the file: a trajectory file is text"),
            std::string::npos)
      << r.describe();
}

// pkmd's peak resident memory [kB] (VmHWM: with mlockall every page it ever touched).
long peak_rss_kb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

// Files just under the 32 MiB limit that are refused at once: a first line of 'a' and 0xff
// bytes (quoted whole it was a 167,771,799-byte reply, which pkmctl refused as "not pkmd?",
// and seconds of the supervisor), a line of commas (16 million fields split before counting
// them), 32 million empty lines (2 GB reserved for rows the limits never allow). The replies are
// a few hundred bytes, the daemon's memory stays far below what the files would have taken.
TEST_F(PkmdMotionRequests, HugeFilesRefusedAtTheirFirstLineGetShortRepliesAndTakeLittleMemory) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::size_t size = 32u * 1024 * 1024 - 100;
  std::string ff(1, 'a');
  ff.append(size - 20, '\xff').append("\n0,0,0,0.8,0,0,0\n");
  std::string commas(size, ',');
  commas.back() = '\n';
  std::string empty(size, '\n');
  const struct {
    const char* name;
    std::string* text;
    std::string says;
  } files[] = {{"ff.csv", &ff, "ff.csv:1: header must be 't,x,y,z,a,b,c', got 'a\\xFF"},
               {"commas.csv", &commas, "commas.csv:1: expected 7 columns t,x,y,z,a,b,c, found " + std::to_string(size)},
               {"empty.csv", &empty, "empty.csv: needs at least two rows, found 0"}};
  for (const auto& f : files) {
    const std::string path = write_csv(f.name, *f.text);
    f.text->clear();
    f.text->shrink_to_fit();
    const CtlResult r = run_file(path, f.name);
    EXPECT_EQ(r.exit_code, 1) << r.describe().substr(0, 2000);
    EXPECT_NE(r.err.find("[refused]"), std::string::npos) << r.describe().substr(0, 2000);
    EXPECT_NE(r.err.find(f.says), std::string::npos) << r.describe().substr(0, 2000);
    EXPECT_LT(r.err.size(), 600u) << r.describe().substr(0, 2000);
    const json reply = RawClient(socket_).request(json{{"cmd", "run"}, {"file", path}}.dump(), 60s);
    EXPECT_LT(reply.dump().size(), 600u) << reply.dump().substr(0, 2000);
  }
  const long peak = peak_rss_kb(pkmd_->pid());
  std::cout << "[ measured ] pkmd's peak resident memory after the files: " << peak << " kB\n";
  EXPECT_GT(peak, 0);
  EXPECT_LT(peak, 1'000'000) << "kB: memory for rows the limits never allow";
  EXPECT_EQ(raw_status().value("state", ""), "enabled");
}

// A stop or a disable from another client while a long file is checked (the largest the limits
// allow, about a second here) is answered at once, reaches the machine, and the motion being
// checked is refused, never started. Status is answered meanwhile too and names the file being
// checked, which is how this test knows the check runs: it waits for that, however slow the
// host. (Before, every other client waited for the check: 8 such files held a disable off for
// 26.5 s, and a stop sent meanwhile was judged before the motion it was meant for started.)
TEST_F(PkmdMotionRequests, AStopOrDisableDuringALongCheckIsAnsweredAndTheMotionNeverStarts) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string path = write_csv("long-check.csv", largest_allowed_file());
  for (const std::string which : {"stop", "disable"}) {
    if (which == "disable") {
      ASSERT_NO_FATAL_FAILURE(enable());
    }
    bool seen = false;
    // A host so loaded that no status got in during the check: tried again (the file passes
    // every check, so such a motion is stopped first).
    for (int attempt = 0; attempt < 3 && !seen; ++attempt) {
      const json before = raw_status();
      std::atomic<bool> replied{false};
      json reply;
      std::thread runner([&] {
        RawClient c(socket_);
        reply = c.request(json{{"cmd", "run"}, {"file", path}, {"id", "long"}}.dump(), 60s);
        replied = true;
      });
      const auto until = Clock::now() + 60s;
      while (!replied && Clock::now() < until) {
        const json s = raw_status();
        if (s["checking"].is_object() && s["checking"].value("name", "") == path) {
          seen = true;
          break;
        }
        std::this_thread::sleep_for(5ms);
      }
      CtlResult r;
      if (seen) r = ctl(which, 30);
      runner.join();
      if (!seen) {
        std::cout << "[ note ] the check ended before a status was answered during it; again\n";
        ASSERT_EQ(ctl("stop", 15).exit_code, 0);
        wait_status([](const json& j) { return is_state(j, "enabled") && j["motion"].is_null(); }, 30s);
        continue;
      }
      EXPECT_EQ(r.exit_code, 0) << r.describe();
      EXPECT_NE(r.out.find("will not start"), std::string::npos) << r.describe();
      ASSERT_TRUE(reply.is_object()) << "no reply to the run";
      EXPECT_EQ(reply.value("ok", true), false) << reply.dump();
      EXPECT_EQ(reply["error"].value("code", ""), "refused") << reply.dump();
      EXPECT_NE(reply["error"].value("message", "").find("not started: a " + which + " was answered while it was"),
                std::string::npos)
          << reply.dump();
      const json after =
          wait_status([&](const json& j) { return is_state(j, which == "stop" ? "enabled" : "disabled"); }, 15s);
      EXPECT_TRUE(after["motion"].is_null()) << after.dump();
      EXPECT_TRUE(after["checking"].is_null()) << after.dump();
      EXPECT_EQ(after["last_motion"], before["last_motion"]) << "no motion started: " << after.dump();
    }
    EXPECT_TRUE(seen) << "status was never answered while the file was checked\n" << log_excerpt();
  }
}

// The plant starts pitched 86 deg (beyond the bound: as a fault or a hand may leave the
// machine): enable works (FK at enable failed there, and every enable faulted at once), and
// `home` is accepted and brings the machine home.
class PkmdBeyondThePitchBound : public PkmdTest {
 protected:
  std::string adjust_config(std::string text) const override {
    return replace_once(text, "plant:\n", "plant:\n  initial_pose: [0.0, 0.0, 0.8, 0.0, 1.5, 0.0]\n");
  }
};

TEST_F(PkmdBeyondThePitchBound, EnablesThereAndIsSentHome) {
  ASSERT_NO_FATAL_FAILURE(enable());
  json s = raw_status();
  ASSERT_TRUE(s["pose"].is_array()) << s.dump();
  EXPECT_NEAR(s["pose"][4].get<double>(), 1.5, 1e-3) << s.dump();
  // Further out is refused; home is accepted and completes.
  const CtlResult out = ctl("move 0 0 0.8 0 1.52 0", 15);
  EXPECT_EQ(out.exit_code, 1) << out.describe();
  EXPECT_NE(out.err.find("pitch"), std::string::npos) << out.describe();
  const CtlResult home = ctl("home --wait", 60);
  ASSERT_EQ(home.exit_code, 0) << home.describe() << "\n" << log_excerpt();
  s = wait_status([](const json& j) { return is_state(j, "enabled") && j["motion"].is_null(); });
  ASSERT_TRUE(s["last_motion"].is_object()) << s.dump();
  EXPECT_EQ(s["last_motion"].value("outcome", ""), "completed") << s.dump();
  ASSERT_TRUE(s["pose"].is_array()) << s.dump();
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(s["pose"][i].get<double>(), i == 2 ? 0.8 : 0.0, 1e-3) << s.dump();
  EXPECT_TRUE(s["fault"].is_null()) << s.dump();
}

}  // namespace
}  // namespace pkmd::process_test
