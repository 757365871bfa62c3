// SPDX-License-Identifier: Apache-2.0
// pkmctl watch: the view of the telemetry stream (tools/watch_view.hpp) folded from the lines
// pkmd's own builders make (daemon/telemetry_stream.hpp) and from hostile ones, its frames
// bounded to 100 columns of printable text; and the real binary against a fake pkmd on a Unix
// socket of the test: what it sends, its frames on a pipe and on a pseudo-terminal (cursor
// hidden and restored, redrawn in place, resized), its exits.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <optional>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "pkmd/daemon/protocol.hpp"
#include "pkmd/daemon/telemetry_stream.hpp"
#include "pkmd/rt/timing_report.hpp"
#include "temp_dir.hpp"
#include "watch_view.hpp"

using namespace std::chrono_literals;
using nlohmann::json;
namespace w = pkmd::tools::watch;
using pkmd::test::TempDir;

namespace {

// A telemetry sample as the RT side publishes it: moving, drive 3 stale, drive 5 saturated.
pkmd::core::Telemetry telemetry(std::uint64_t cycle) {
  pkmd::core::Telemetry t;
  t.cycle = cycle;
  t.t = static_cast<double>(cycle) * 5e-4;
  t.state = pkmd::core::MachineState::moving;
  t.mode = pkmd::ControlMode::decoupled;
  t.motion_id = 3;
  t.motion_t = 5.5;
  t.motion_duration = 11.0;
  for (std::size_t j = 0; j < 6; ++j) {
    t.q_d[j] = 0.9 + 0.001 * static_cast<double>(j);
    t.q[j] = t.q_d[j] - 1e-6 * static_cast<double>(j + 1);
    t.error[j] = 1e-6 * static_cast<double>(j + 1);
    t.current[j] = 0.25 * static_cast<double>(j + 1);
  }
  t.pose = {0.012, -0.003, 0.8, 0.01, -0.02, 0.03};
  t.pose_measured = true;
  t.fresh_mask = 0x3f & ~0x04;
  t.saturated = 0x10;
  return t;
}

std::string sample(std::uint64_t cycle) {
  std::string s;
  pkmd::daemon::sample_line(s, telemetry(cycle));
  s.pop_back();  // the '\n': the client's reader strips it
  return s;
}

std::string strip_nl(std::string s) {
  if (!s.empty() && s.back() == '\n') s.pop_back();
  return s;
}

// The event's cycle from its time at 2 kHz; an absurd time (the test feeds 1e300) gets the
// largest cycle, not a conversion out of range (undefined: UBSan aborts).
std::string event(const std::string& kind, double t, json fields) {
  const double c = t * 2000;
  const std::uint64_t cycle = c >= 1.8e19 ? std::numeric_limits<std::uint64_t>::max()
                              : c > 0     ? static_cast<std::uint64_t>(c)
                                          : 0;
  return strip_nl(pkmd::daemon::event_line(kind, cycle, t, std::move(fields)));
}

std::string timing() {
  pkmd::rt::TimingReport r;
  r.period_us = 500;
  r.cycles = 40000;
  r.wake_latency = {40000, 1.5, 4.25, 87.5};
  r.latency_p99_us = 12;
  r.overruns = 2;
  r.receive_deadline_misses = 1;
  json j;
  pkmd::rt::to_json(j, r);
  return strip_nl(pkmd::daemon::timing_line(j));
}

bool printable_ascii(const std::string& s) {
  for (const char c : s)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) return false;
  return true;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string s;
  for (const auto& l : lines) s += l + "\n";
  return s;
}

// Runs of spaces as one: the expectations below say what a frame shows, not its padding.
std::string squeeze(const std::string& s) {
  std::string out;
  for (const char c : s)
    if (!(c == ' ' && !out.empty() && out.back() == ' ')) out += c;
  return out;
}

std::string frame_text(const w::View& v, int width = 100) { return squeeze(joined(w::render(v, width))); }

// ---- the view ----------------------------------------------------------------------------------

TEST(WatchView, TheDaemonsLinesAreFoldedIn) {
  w::View v;
  EXPECT_EQ(w::apply(v, event("motion_started", 61.0, {{"id", 3}, {"name", "benchmark"}, {"duration", 11.0}})),
            w::Line::event);
  EXPECT_EQ(w::apply(v, sample(123400)), w::Line::sample);
  EXPECT_EQ(w::apply(v, timing()), w::Line::timing);
  EXPECT_EQ(w::apply(v, R"({"stream":"lost","samples":12,"events":1,"total_samples":40,"total_events":2})"),
            w::Line::lost);
  EXPECT_EQ(w::apply(v, R"({"ok":true,"id":7})"), w::Line::reply);
  EXPECT_EQ(v.skipped, 0u);
  EXPECT_EQ(v.samples, 1u);
  EXPECT_EQ(v.cycle, 123400u);
  EXPECT_DOUBLE_EQ(v.t, 61.7);
  EXPECT_EQ(v.state, "moving");
  EXPECT_EQ(v.mode, "decoupled");
  ASSERT_TRUE(v.motion);
  EXPECT_EQ(v.motion->name, "benchmark");  // from its event: a sample has the id only
  EXPECT_EQ(v.motion->t, 5.5);
  EXPECT_DOUBLE_EQ(v.drives[2].error_m, 3e-6);
  EXPECT_EQ(v.drives[5].current_A, 1.5);
  EXPECT_FALSE(v.drives[2].fresh);
  EXPECT_TRUE(v.drives[4].saturated);
  EXPECT_EQ(v.lost_samples, 40u);
  EXPECT_EQ(v.lost_events, 2u);
  ASSERT_TRUE(v.timing);
  EXPECT_EQ(*v.timing->p99_us, 12.0);
  EXPECT_EQ(*v.timing->max_us, 87.5);
  EXPECT_EQ(*v.timing->overruns, 2u);

  v.socket = "/run/pkmd/pkmd.sock";
  v.rate_hz = 100;
  const std::string frame = frame_text(v);
  for (const char* part :
       {"pkmctl watch /run/pkmd/pkmd.sock 100.0 Hz cycle 123400 t 61.700 s\n", "state moving mode decoupled\n",
        "fault none\n", "motion 3 benchmark 50 % 5.50 / 11.00 s [##########..........]\n",
        "pose x +12.000 y -3.000 z +800.000 mm a +0.573 b -1.146 c +1.719 deg\n", "drive 1 2 3 4 5 6\n",
        "error um 1.0 2.0 3.0 4.0 5.0 6.0\n", "current A 0.250 0.500 0.750 1.000 1.250 1.500\n", " STALE SAT\n",
        "loop wake-up latency p99 <= 12.0 us, max 87.5 us; overruns 2; receive deadline missed 1\n",
        "stream 1 samples; lost 40 samples, 2 events; skipped 0 lines\n",
        "events\n 61.000 s motion 3 'benchmark' started (11.00 s)\n"})
    EXPECT_NE(frame.find(part), std::string::npos) << part << "\n" << frame;
  const std::string line = w::render_line(v);
  for (const char* part : {"t=61.7000 cycle=123400 state=moving mode=decoupled fault=- motion=3:benchmark@5.50/11.00s",
                           " e_um=1.0,2.0,3.0,4.0,5.0,6.0", " i_A=0.250,", " stale=3 sat=5", " p99_us=12.0",
                           " max_us=87.5", " overruns=2", " lost=40 skipped=0"})
    EXPECT_NE(line.find(part), std::string::npos) << part << "\n" << line;
}

// The fault: its cause from the sample, its message and stop category from its event (or from
// status before it); the banner goes when the sample has no fault again (after enable).
TEST(WatchView, AFaultIsABannerWithItsCause) {
  w::View v;
  pkmd::core::Telemetry t = telemetry(1000);
  t.state = pkmd::core::MachineState::faulted;
  t.fault = pkmd::core::FaultCause::controller;
  t.controller_status = pkmd::ControllerStatus::following_error;
  std::string s;
  pkmd::daemon::sample_line(s, t);
  ASSERT_EQ(w::apply(v, strip_nl(s)), w::Line::sample);
  ASSERT_TRUE(v.fault);
  EXPECT_EQ(v.fault->code, "following_error");
  EXPECT_NE(frame_text(v).find("*** FAULT following_error ***"), std::string::npos);
  ASSERT_EQ(w::apply(v, event("fault", 0.5,
                              {{"code", "following_error"},
                               {"message", "following error 10.2 mm on drive 3"},
                               {"stop", "immediate"}})),
            w::Line::event);
  ASSERT_EQ(w::apply(v, strip_nl(s)), w::Line::sample);  // the same cause: the message stays
  const std::string frame = frame_text(v);
  EXPECT_NE(frame.find("*** FAULT following_error: following error 10.2 mm on drive 3 (stop: immediate) ***"),
            std::string::npos)
      << frame;
  EXPECT_NE(w::render_line(v).find(" fault=following_error "), std::string::npos);
  ASSERT_EQ(w::apply(v, sample(1001)), w::Line::sample);
  EXPECT_FALSE(v.fault);
  EXPECT_NE(frame_text(v).find("fault none"), std::string::npos);
}

TEST(WatchView, TheLastFiveEventsWithTheirTime) {
  w::View v;
  for (int k = 0; k < 8; ++k) w::apply(v, event("mode", 10.0 + k, {{"mode", k % 2 ? "pid" : "decoupled"}}));
  w::apply(v, event("state", 20.0, {{"state", "enabled"}}));
  w::apply(v, event("bus", 21.0, {{"bus", "can1"}, {"link", "error-passive"}}));
  w::apply(v, event("flight_record", 22.0, {{"file", "/var/log/pkmd/fault-x-bus.csv"}}));
  w::apply(v,
           event("motion_ended", 23.0,
                 {{"id", 4}, {"name", "home"}, {"outcome", "completed"}, {"motion_t", 1.25}, {"max_error_um", 7.5}}));
  w::apply(v, event("a_newer_kind", 24.0, {{"x", 1}}));
  ASSERT_EQ(v.events.size(), 5u);
  EXPECT_EQ(v.state, "enabled");
  EXPECT_EQ(v.mode, "pid");
  const std::string frame = frame_text(v);
  EXPECT_NE(frame.find("events\n 20.000 s state enabled\n 21.000 s bus can1: error-passive\n"
                       " 22.000 s flight record /var/log/pkmd/fault-x-bus.csv\n"
                       " 23.000 s motion 4 'home' completed at 1.25 s, e_max 7.50 um\n 24.000 s a_newer_kind\n"),
            std::string::npos)
      << frame;
  EXPECT_EQ(frame.find("17.000 s"), std::string::npos) << frame;  // the sixth from the end is gone
}

// Whatever a line holds, it is applied whole or skipped whole (counted), and never throws.
TEST(WatchView, MalformedLinesAreSkippedWholeAndCounted) {
  w::View v;
  ASSERT_EQ(w::apply(v, sample(10)), w::Line::sample);
  ASSERT_EQ(w::apply(v, timing()), w::Line::timing);
  const std::string before = w::render_line(v);
  const std::string good = sample(11);
  const auto with = [&](const std::string& key, const std::string& value) {
    json j = json::parse(good);
    j[key] = json::parse(value);
    return j.dump();
  };
  std::vector<std::string> bad = {"",
                                  "not json",
                                  "[1,2]",
                                  "42",
                                  "null",
                                  "{}",
                                  R"({"stream":42})",
                                  R"({"stream":null})",
                                  R"({"stream":"bogus"})",
                                  R"({"stream":"sample"})",
                                  good.substr(0, good.size() / 2),
                                  with("error", R"("x")"),
                                  with("error", "[1,2,3,4,5]"),
                                  with("error", R"([1,2,3,4,5,"6"])"),
                                  with("current", "[1,2,3,4,5,6,7]"),
                                  with("t", R"("61.7")"),
                                  with("state", "7"),
                                  with("pose", R"("home")"),
                                  with("motion", "5"),
                                  with("motion", R"({"id":"3"})"),
                                  with("fault", "5"),
                                  with("fresh", "1.5"),
                                  with("cycle", "-1.5"),
                                  R"({"stream":"event"})",
                                  R"({"stream":"event","event":5})",
                                  R"({"stream":"event","event":"mode","t":"x"})",
                                  R"({"stream":"timing"})",
                                  R"({"stream":"timing","overruns":"many"})",
                                  R"({"stream":"timing","wake_latency":{"max_us":"x"},"overruns":1})",
                                  R"({"stream":"lost"})",
                                  R"({"stream":"lost","samples":"x"})",
                                  std::string(100000, '[') + std::string(100000, ']'),
                                  "{\"stream\":\"sample\",\"x\":" + std::string(20, '[') + std::string(20, ']') + "}",
                                  std::string("{\"stream\":\"sample\"\0}", 20),
                                  "\xff\xfe{"};
  std::uint64_t skipped = v.skipped;
  for (const std::string& line : bad) {
    w::Line got = w::Line::sample;
    EXPECT_NO_THROW(got = w::apply(v, line)) << line.substr(0, 80);
    EXPECT_EQ(got, w::Line::skipped) << line.substr(0, 80);
    EXPECT_EQ(v.skipped, ++skipped) << line.substr(0, 80);
    const std::string now = w::render_line(v);
    EXPECT_EQ(now.substr(0, now.find(" skipped=")), before.substr(0, before.find(" skipped="))) << line.substr(0, 80);
  }
  // A brace or bracket in a string is no nesting.
  EXPECT_EQ(w::apply(v, event("reload", 1.0, {{"message", std::string(50, '[')}})), w::Line::event);
  // Non-finite values come as null: shown as nan, the line still a sample.
  EXPECT_EQ(w::apply(v, with("error", "[null,1,2,3,4,5]")), w::Line::sample);
  EXPECT_NE(frame_text(v).find("error um nan 1000000.0"), std::string::npos) << frame_text(v);
  // What rounds to zero has no minus: -0.0, -1e-9.
  EXPECT_EQ(w::cell(-0.0, 10, 1), "0.0");
  EXPECT_EQ(w::cell(-1e-9, 10, 3), "0.000");
  EXPECT_EQ(w::cell(-1e-9, 10, 3, true), "+0.000");
  EXPECT_EQ(w::cell(-0.04, 10, 1), "0.0");
  EXPECT_EQ(w::cell(-0.05001, 10, 1), "-0.1");
}

// Absurd values, hostile text: every line of a frame at most the width (never more than 100),
// printable ASCII only (no byte of the stream reaches the terminal as a control sequence).
TEST(WatchView, EveryLineFitsTheWidthAndIsPrintable) {
  w::View v;
  json s = json::parse(sample(1));
  s["cycle"] = std::numeric_limits<std::uint64_t>::max();
  s["t"] = 1e300;
  s["state"] = std::string(300, 's') + "\x1b[2J";
  s["mode"] = "\x1b]0;title\x07mode\u00e9";
  s["error"] = {1e300, -1e300, 1e-320, nullptr, -0.0, 123456789.0};
  s["current"] = {-1e308, 1e308, 1e30, -1e30, 0.0, 1e-9};
  s["pose"] = {1e308, -1e308, 1e10, 1e308, -1e308, 1e300};
  s["motion"] = {{"id", std::numeric_limits<std::uint64_t>::max()}, {"t", 1e308}, {"duration", -5.0}};
  s["fault"] = std::string(500, 'f') + "\r\n\x1b[31m";
  ASSERT_EQ(w::apply(v, s.dump()), w::Line::sample);
  ASSERT_EQ(w::apply(v, event("fault", 1e300,
                              {{"code", s["fault"]}, {"message", std::string(10000, 'm') + "\x1b[H"}, {"stop", "\t"}})),
            w::Line::event);
  for (int k = 0; k < 5; ++k)
    w::apply(v, event("motion_started", -1e300,
                      {{"id", k}, {"name", "/very/long/\x1b[6n/" + std::string(1000, 'p')}, {"duration", 1e308}}));
  w::apply(
      v,
      R"({"stream":"timing","latency_p99_us":1e308,"wake_latency":{"max_us":-1e308},"overruns":18446744073709551615})");
  w::apply(v, R"({"stream":"lost","total_samples":18446744073709551615,"total_events":18446744073709551615})");
  v.socket = std::string(300, '/') + "\x1b";
  v.rate_hz = 1e308;
  v.sample_age_s = 1e308;
  for (const int width : {100, 120, 1000, 80, 60, 20, 5, 1, 0, -1}) {
    const auto lines = w::render(v, width);
    const std::size_t bound = static_cast<std::size_t>(std::clamp(width, 1, 100));
    ASSERT_GE(lines.size(), 12u);
    for (const std::string& l : lines) {
      EXPECT_LE(l.size(), bound) << width << ": " << l;
      EXPECT_TRUE(printable_ascii(l)) << width << ": " << l;
    }
  }
  EXPECT_TRUE(printable_ascii(w::render_line(v)));
  EXPECT_NE(joined(w::render(v, 100)).find("*** FAULT ffff"), std::string::npos);
  // The numbers keep their columns: 1e306 um of error in its 11.
  EXPECT_NE(joined(w::render(v, 100)).find("error um       1.0e+306  -1.0e+306        0.0        nan"),
            std::string::npos)
      << joined(w::render(v, 100));
}

TEST(WatchView, StatusBeforeTheFirstSample) {
  w::View v;
  w::apply_status(v, json::parse(R"({"ok":true,"state":"faulted","mode":"pid",
      "fault":{"code":"tpdo_missing","message":"drive 2: 3 position TPDOs missing","stop":"immediate"},
      "motion":{"id":9,"name":"/data/excite.csv","t":1.5,"duration":60,"progress":0.025},
      "pose":[0,0,0.8,0,0,0]})"));
  const std::string frame = frame_text(v);
  for (const char* part : {"state faulted mode pid (waiting for the first sample)",
                           "*** FAULT tpdo_missing: drive 2: 3 position TPDOs missing (stop: immediate) ***",
                           "motion 9 /data/excite.csv 2 %", "z +800.000 mm", "error um - - - - - -\n"})
    EXPECT_NE(frame.find(part), std::string::npos) << part << "\n" << frame;
  // The first sample of the same motion keeps its name; a stale stream says how stale.
  w::apply(v, [] {
    json s = json::parse(sample(5));
    s["motion"]["id"] = 9;
    return s.dump();
  }());
  v.sample_age_s = 3.25;
  const std::string later = frame_text(v);
  EXPECT_NE(later.find("motion 9 /data/excite.csv"), std::string::npos) << later;
  EXPECT_NE(later.find("(no sample for 3.2 s)"), std::string::npos) << later;
}

// ---- the binary against a fake pkmd ------------------------------------------------------------

// A stand-in for pkmd on a Unix socket: answers status and subscribe (the reply as given),
// then sends `lines`, then (endless) a sample every 5 ms until the client goes, or closes.
// Sends never block (a client that does not read loses lines, as with pkmd).
class FakePkmd {
 public:
  struct Script {
    json subscribe_reply = {{"ok", true}, {"subscribed", {{"rate_hz", 100.0}, {"decimation", 20}}}};
    std::vector<std::string> lines;
    bool endless = true;
  };

  FakePkmd(const TempDir& dir, Script s) : script_(std::move(s)), path_(dir.file("pkmd.sock")) {
    listen_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path_.c_str());
    if (listen_ < 0 || ::bind(listen_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_, 4) != 0)
      throw std::runtime_error("cannot listen on " + path_);
    thread_ = std::thread([this] { serve(); });
  }
  ~FakePkmd() {
    stop_ = true;
    thread_.join();
    ::close(listen_);
  }
  const std::string& path() const { return path_; }
  std::vector<json> requests() {
    std::lock_guard<std::mutex> l(m_);
    return requests_;
  }
  // Closes the client's connection now (pkmd went away).
  void hang_up() { hang_up_ = true; }

 private:
  void send(int fd, const std::string& line) {
    const std::string l = line + "\n";
    (void)::send(fd, l.data(), l.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  }
  void serve() {
    int fd = -1;
    while (!stop_ && fd < 0) {
      pollfd p{listen_, POLLIN, 0};
      if (::poll(&p, 1, 10) == 1) fd = ::accept4(listen_, nullptr, nullptr, SOCK_CLOEXEC);
    }
    std::string buf;
    bool streaming = false;
    std::uint64_t cycle = 100000;
    auto next = std::chrono::steady_clock::now();
    while (!stop_ && fd >= 0) {
      if (hang_up_) break;
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 2) == 1) {
        char tmp[4096];
        const ssize_t n = ::recv(fd, tmp, sizeof tmp, 0);
        if (n <= 0) break;
        buf.append(tmp, static_cast<std::size_t>(n));
      }
      for (std::size_t nl; (nl = buf.find('\n')) != std::string::npos;) {
        const json r = json::parse(buf.substr(0, nl), nullptr, false);
        buf.erase(0, nl + 1);
        {
          std::lock_guard<std::mutex> l(m_);
          requests_.push_back(r);
        }
        const json id = r.is_object() && r.contains("id") ? r["id"] : json(nullptr);
        const std::string c = r.is_object() ? r.value("cmd", "") : "";
        if (c == "status") {
          json st = json::parse(R"({"ok":true,"state":"moving","mode":"decoupled","fault":null,
              "motion":{"id":3,"name":"benchmark","t":1.0,"duration":11.0,"progress":0.09},"pose":[0,0,0.8,0,0,0]})");
          st["protocol"] = pkmd::daemon::kProtocolVersion;  // a pkmd of this pkmctl's protocol
          st["id"] = id;
          send(fd, st.dump());
        } else if (c == "subscribe") {
          json rep = script_.subscribe_reply;
          rep["id"] = id;
          send(fd, rep.dump());
          if (rep.value("ok", false)) {
            for (const auto& l : script_.lines) send(fd, l);
            streaming = script_.endless;
            if (!script_.endless) {
              ::close(fd);
              fd = -1;
            }
          }
        }
      }
      if (streaming && fd >= 0 && std::chrono::steady_clock::now() >= next) {
        send(fd, sample(cycle += 20));
        next += 5ms;
      }
    }
    if (fd >= 0) ::close(fd);
  }

  Script script_;
  std::string path_;
  int listen_ = -1;
  std::thread thread_;
  std::atomic<bool> stop_{false}, hang_up_{false};
  std::mutex m_;
  std::vector<json> requests_;
};

struct Proc {
  int status = -1;
  std::string out, err;
};

// pkmctl --socket S <args>, stdout through a pipe (not a terminal), bounded by timeout(1).
Proc pkmctl(const TempDir& dir, const std::string& socket, const std::string& args) {
  const std::string err_file = dir.file("stderr.txt");
  const std::string cmd =
      "timeout -k 5 60 " + std::string(PKMCTL) + " --socket " + socket + " " + args + " 2>" + err_file + " </dev/null";
  Proc r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int rc = ::pclose(p);
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::ifstream e(err_file);
  std::stringstream ss;
  ss << e.rdbuf();
  r.err = ss.str();
  return r;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

TEST(PkmctlWatch, PlainFramesFromTheStreamThenExitZero) {
  const TempDir dir("pkmctl-watch");
  FakePkmd::Script s;
  s.lines = {event("motion_started", 61.0, {{"id", 3}, {"name", "benchmark"}, {"duration", 11.0}}), timing(),
             "this is not json", R"({"stream":"bogus"})", sample(99990)};
  FakePkmd fake(dir, s);
  const Proc r = pkmctl(dir, fake.path(), "watch --count 5 --rate 250");
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  const auto l = lines_of(r.out);
  ASSERT_EQ(l.size(), 5u) << r.out;
  for (const auto& f : l) {
    EXPECT_NE(f.find(" state=moving mode=decoupled fault=- motion=3:benchmark@5.50/11.00s"), std::string::npos) << f;
    EXPECT_NE(f.find(" skipped=2"), std::string::npos) << f;  // the two bad lines, counted; nothing else
    EXPECT_NE(f.find(" p99_us=12.0"), std::string::npos) << f;
  }
  const auto req = fake.requests();
  ASSERT_GE(req.size(), 2u);
  EXPECT_EQ(req[0]["cmd"], "status");
  EXPECT_EQ(req[1]["cmd"], "subscribe");
  EXPECT_EQ(req[1]["rate_hz"], 250.0);
  EXPECT_TRUE(pkmd::daemon::parse_request(req[1].dump()).ok()) << req[1].dump();  // a request pkmd reads
}

TEST(PkmctlWatch, JsonPrintsTheStreamLines) {
  const TempDir dir("pkmctl-watch");
  FakePkmd::Script s;
  s.lines = {timing()};
  FakePkmd fake(dir, s);
  const Proc r = pkmctl(dir, fake.path(), "--json watch --count 4");
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  const auto l = lines_of(r.out);
  ASSERT_EQ(l.size(), 4u) << r.out;
  EXPECT_EQ(json::parse(l[0])["stream"], "timing");
  EXPECT_EQ(json::parse(l[3])["stream"], "sample");
  EXPECT_EQ(fake.requests()[1]["rate_hz"], 100.0);  // the default rate
}

TEST(PkmctlWatch, PkmdGoingAwayIsExitOneAndSaysSo) {
  const TempDir dir("pkmctl-watch");
  FakePkmd::Script s;
  s.lines = {sample(1), sample(2)};
  s.endless = false;
  FakePkmd fake(dir, s);
  const Proc r = pkmctl(dir, fake.path(), "watch");
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("pkmctl: watch: pkmd closed the connection (stopped or restarted?), after 2 samples"),
            std::string::npos)
      << r.err;
}

TEST(PkmctlWatch, AnOlderPkmdWithoutTheStreamIsExitOne) {
  const TempDir dir("pkmctl-watch");
  FakePkmd::Script s;
  s.subscribe_reply =
      pkmd::daemon::error_reply(pkmd::daemon::ErrorCode::unknown_command, "unknown command \"subscribe\"");
  FakePkmd fake(dir, s);
  const Proc r = pkmctl(dir, fake.path(), "watch --count 3");
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("this pkmd has no telemetry stream"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("[unknown_command]"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(PkmctlWatch, UsageErrorsAreExitTwo) {
  const TempDir dir("pkmctl-watch");
  for (const char* args : {"watch --rate 0", "watch --rate -5", "watch --rate nan", "watch --rate 1e9",
                           "watch --count 0", "watch --count -1", "watch --count x", "watch extra"}) {
    const Proc r = pkmctl(dir, dir.file("none.sock"), args);
    EXPECT_EQ(r.status, 2) << args << ": " << r.err;
  }
  const Proc r = pkmctl(dir, dir.file("none.sock"), "watch");
  EXPECT_EQ(r.status, 69) << r.err;  // cannot connect (EX_UNAVAILABLE), as every subcommand
}

// ---- on a terminal -------------------------------------------------------------------------

// pkmctl on the slave side of a pseudo-terminal of `cols` x `rows`; the test reads the master.
class OnATerminal {
 public:
  OnATerminal(const std::string& socket, const std::string& args, unsigned short cols, unsigned short rows,
              const std::string& err_file) {
    winsize ws{};
    ws.ws_col = cols;
    ws.ws_row = rows;
    int slave = -1;
    if (::openpty(&master_, &slave, nullptr, nullptr, &ws) != 0) throw std::runtime_error("openpty failed");
    pid_ = ::fork();
    if (pid_ == 0) {
      ::setsid();
      ::ioctl(slave, TIOCSCTTY, 0);
      ::dup2(slave, STDIN_FILENO);
      ::dup2(slave, STDOUT_FILENO);
      const int err = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
      ::dup2(err, STDERR_FILENO);
      ::execl(PKMCTL, PKMCTL, "--socket", socket.c_str(), "watch", args.empty() ? nullptr : args.c_str(),
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::close(slave);
  }
  ~OnATerminal() {
    if (pid_ > 0 && !status_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(master_);
  }
  // Reads until `pred(output)` or the timeout.
  bool read_until(const std::function<bool(const std::string&)>& pred, std::chrono::milliseconds timeout = 20s) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (!pred(out_) && std::chrono::steady_clock::now() < end) pump(50);
    return pred(out_);
  }
  void pump(int ms) {
    pollfd p{master_, POLLIN, 0};
    if (::poll(&p, 1, ms) != 1) return;
    char b[8192];
    const ssize_t n = ::read(master_, b, sizeof b);
    if (n > 0) out_.append(b, static_cast<std::size_t>(n));
  }
  void resize(unsigned short cols, unsigned short rows) {
    winsize ws{};
    ws.ws_col = cols;
    ws.ws_row = rows;
    ::ioctl(master_, TIOCSWINSZ, &ws);  // the kernel sends SIGWINCH to the terminal's process group
  }
  void signal(int sig) { ::kill(pid_, sig); }
  // The exit status once it has ended (bounded), the output read to its end.
  std::optional<int> wait(std::chrono::milliseconds timeout = 20s) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      pump(20);
      int st = 0;
      if (::waitpid(pid_, &st, WNOHANG) == pid_) {
        for (int k = 0; k < 20; ++k) pump(10);
        status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        return status_;
      }
    }
    return std::nullopt;
  }
  const std::string& out() const { return out_; }

 private:
  int master_ = -1;
  pid_t pid_ = -1;
  std::optional<int> status_;
  std::string out_;
};

std::size_t count_of(const std::string& s, const std::string& part) {
  std::size_t n = 0;
  for (std::size_t at = s.find(part); at != std::string::npos; at = s.find(part, at + part.size())) ++n;
  return n;
}

// The frames drawn: each clear-to-end-of-screen ends one, which begins at the cursor-home
// before it; split into its lines (each ended by clear-to-end-of-line; the terminal made '\n'
// "\r\n").
std::vector<std::vector<std::string>> frames_of(const std::string& out) {
  std::vector<std::vector<std::string>> frames;
  for (std::size_t end = out.find("\x1b[J"); end != std::string::npos; end = out.find("\x1b[J", end + 3)) {
    const std::size_t at = out.rfind("\x1b[H", end);
    if (at == std::string::npos) continue;
    std::string body = out.substr(at + 3, end - at - 3);
    if (body.starts_with("\x1b[2J")) body.erase(0, 4);
    std::vector<std::string> lines;
    for (std::size_t p = 0; p < body.size();) {
      const std::size_t k = body.find("\x1b[K\r\n", p);
      if (k == std::string::npos) {
        lines.push_back(body.substr(p));
        break;
      }
      lines.push_back(body.substr(p, k - p));
      p = k + 5;
    }
    frames.push_back(lines);
  }
  return frames;
}

TEST(PkmctlWatch, OnATerminalItRedrawsInPlaceAndRestoresTheCursor) {
  const TempDir dir("pkmctl-watch");
  FakePkmd fake(dir, {});
  OnATerminal term(fake.path(), "", 140, 50, dir.file("err.txt"));
  ASSERT_TRUE(term.read_until([](const std::string& o) { return count_of(o, "\x1b[J") >= 4; })) << term.out();
  term.signal(SIGINT);
  const auto st = term.wait();
  ASSERT_TRUE(st.has_value()) << "pkmctl did not end on SIGINT";
  EXPECT_EQ(*st, 0);
  const std::string& o = term.out();
  EXPECT_TRUE(o.starts_with("\x1b[?25l")) << o.substr(0, 40);                            // the cursor hidden first
  EXPECT_TRUE(o.ends_with("\x1b[?25h")) << o.substr(o.size() > 40 ? o.size() - 40 : 0);  // and shown at the end
  const auto frames = frames_of(o);
  ASSERT_GE(frames.size(), 3u);
  for (const auto& f : frames) {
    ASSERT_GE(f.size(), 12u);
    for (const auto& l : f) {
      EXPECT_LE(l.size(), 100u) << l;  // 100 columns, though the terminal has 140
      EXPECT_TRUE(printable_ascii(l)) << l;
    }
  }
  EXPECT_NE(joined(frames.back()).find("motion 3 benchmark"), std::string::npos) << joined(frames.back());
}

// SIGTERM restores the terminal too; a resize (SIGWINCH) redraws for the new size, and a
// terminal with fewer rows than the frame gets the first rows - 1 lines (the frame stays in place).
TEST(PkmctlWatch, OnATerminalResizeAndSigterm) {
  const TempDir dir("pkmctl-watch");
  FakePkmd fake(dir, {});
  OnATerminal term(fake.path(), "", 100, 40, dir.file("err.txt"));
  ASSERT_TRUE(term.read_until([](const std::string& o) { return count_of(o, "\x1b[J") >= 3; })) << term.out();
  const std::size_t before = term.out().size();
  term.resize(50, 8);
  ASSERT_TRUE(term.read_until([&](const std::string& o) {
    return o.size() > before && count_of(o.substr(before), "\x1b[J") >= 3;
  })) << term.out().substr(before);
  term.signal(SIGTERM);
  const auto st = term.wait();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(*st, 0);
  const std::string after = term.out().substr(before);
  EXPECT_NE(after.find("\x1b[H\x1b[2J"), std::string::npos) << "no full redraw after the resize";
  EXPECT_TRUE(term.out().ends_with("\x1b[?25h"));
  const auto frames = frames_of(after);
  ASSERT_GE(frames.size(), 2u);
  const auto& last = frames.back();
  EXPECT_EQ(last.size(), 7u);  // 8 rows: 7 lines
  for (const auto& l : last) EXPECT_LE(l.size(), 50u) << l;
}

// Ctrl-Z (SIGTSTP): the cursor shown before the stop; SIGCONT: hidden again, the screen
// redrawn whole. (Here the stop itself may be discarded: pkmctl's process group has no parent
// in its session, as under no shell; what it writes is the same.)
TEST(PkmctlWatch, OnATerminalSuspendShowsTheCursorAndContinueRedraws) {
  const TempDir dir("pkmctl-watch");
  FakePkmd fake(dir, {});
  OnATerminal term(fake.path(), "", 100, 40, dir.file("err.txt"));
  ASSERT_TRUE(term.read_until([](const std::string& o) { return count_of(o, "\x1b[J") >= 2; })) << term.out();
  const std::size_t before = term.out().size();
  term.signal(SIGTSTP);
  ASSERT_TRUE(term.read_until([&](const std::string& o) { return o.find("\x1b[?25h", before) != std::string::npos; }));
  const std::size_t stopped = term.out().find("\x1b[?25h", before);
  term.signal(SIGCONT);
  ASSERT_TRUE(term.read_until([&](const std::string& o) {
    const std::size_t hidden = o.find("\x1b[?25l", stopped);
    return hidden != std::string::npos && o.find("\x1b[H\x1b[2J", hidden) != std::string::npos;
  })) << term.out().substr(stopped);
  term.signal(SIGINT);
  const auto st = term.wait();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(*st, 0);
  EXPECT_TRUE(term.out().ends_with("\x1b[?25h"));
}

// --count ends it on a terminal as well; the cursor comes back.
TEST(PkmctlWatch, OnATerminalCountEndsIt) {
  const TempDir dir("pkmctl-watch");
  FakePkmd fake(dir, {});
  OnATerminal term(fake.path(), "--count=3", 100, 40, dir.file("err.txt"));
  const auto st = term.wait();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(*st, 0);
  EXPECT_EQ(frames_of(term.out()).size(), 3u);
  EXPECT_TRUE(term.out().ends_with("\x1b[?25h"));
}

// A client that stops reading (a stopped terminal, Ctrl-S) costs pkmd nothing in this design
// (it drops for this client); when the client reads again it goes on, and frames never burst.
TEST(PkmctlWatch, AFloodOfLinesStillGivesTenFramesASecond) {
  const TempDir dir("pkmctl-watch");
  FakePkmd::Script s;
  for (int k = 0; k < 20000; ++k) s.lines.push_back(sample(static_cast<std::uint64_t>(k)));
  FakePkmd fake(dir, s);
  const auto t0 = std::chrono::steady_clock::now();
  const Proc r = pkmctl(dir, fake.path(), "watch --plain --count 10");
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(lines_of(r.out).size(), 10u);
  EXPECT_GE(took, 0.9) << "10 frames are 1 s at 10 a second, however many lines come";
}

}  // namespace
