// SPDX-License-Identifier: Apache-2.0
// The telemetry stream and the flight recorder of a real pkmd (docs/telemetry.md), on the
// loopback default in lockstep: machine time is the cycle count, so rates, decimation and the
// flight record's window are exact facts, whatever the host's load. What the stream must never
// do is slow the supervisor: the RT side counts every sample it could not hand over
// (stats.telemetry_dropped), which stays 0 while a client stalls.
#include <mutex>
#include <set>
#include <yaml-cpp/yaml.h>

#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

constexpr double kRate = 2000.0;  // control.rate_hz of config/palida.yaml

bool is_stream(const json& j, const char* kind) { return j.is_object() && j.value("stream", "") == kind; }

// A subscriber reading on its own thread: every line it receives, in order.
class Subscriber {
 public:
  Subscriber(const std::string& socket, double rate_hz) : c_(socket) {
    reply_ = c_.request(json{{"cmd", "subscribe"}, {"rate_hz", rate_hz}}.dump());
  }
  ~Subscriber() { stop(); }
  const json& reply() const { return reply_; }
  void start() {
    thread_ = std::thread([this] {
      while (!stop_) {
        const auto l = c_.read_line(200ms);
        if (!l) {
          if (c_.closed_by_peer(0ms)) break;
          continue;
        }
        std::lock_guard<std::mutex> g(m_);
        lines_.push_back(json::parse(*l, nullptr, false));
      }
    });
  }
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  void close() {
    stop();
    c_.close();
  }
  std::vector<json> lines() const {
    std::lock_guard<std::mutex> g(m_);
    return lines_;
  }
  // Waits until some line satisfies pred (bounded); whether one did.
  bool wait_for(const std::function<bool(const json&)>& pred, std::chrono::milliseconds timeout = 30s) const {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      {
        std::lock_guard<std::mutex> g(m_);
        for (const json& j : lines_)
          if (pred(j)) return true;
      }
      std::this_thread::sleep_for(10ms);
    }
    return false;
  }
  // Waits until at least n samples have come (bounded); whether they did.
  bool wait_samples(std::size_t n, std::chrono::milliseconds timeout = 30s) const {
    for (const auto end = Clock::now() + timeout; sample_cycles().size() < n && Clock::now() < end;)
      std::this_thread::sleep_for(10ms);
    return sample_cycles().size() >= n;
  }
  std::vector<std::uint64_t> sample_cycles() const {
    std::vector<std::uint64_t> v;
    for (const json& j : lines())
      if (is_stream(j, "sample")) v.push_back(j.value("cycle", 0ULL));
    return v;
  }
  RawClient& client() { return c_; }

 private:
  RawClient c_;
  json reply_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  mutable std::mutex m_;
  std::vector<json> lines_;
};

// Every sample cycle a multiple of d, each the one after the previous (no gap), and at least n.
void expect_every_decimated_cycle(const std::vector<std::uint64_t>& cycles, std::uint64_t d, std::size_t n,
                                  const std::string& who) {
  ASSERT_GE(cycles.size(), n) << who;
  std::size_t gaps = 0;
  for (std::size_t i = 0; i < cycles.size(); ++i) {
    EXPECT_EQ(cycles[i] % d, 0u) << who << ": sample " << i << " of cycle " << cycles[i];
    if (i > 0 && cycles[i] != cycles[i - 1] + d) ++gaps;
  }
  EXPECT_EQ(gaps, 0u) << who << ": " << cycles.size() << " samples from cycle " << cycles.front() << " to "
                      << cycles.back() << " every " << d;
}

std::size_t count_lost(const std::vector<json>& lines) {
  std::size_t n = 0;
  for (const json& j : lines)
    if (is_stream(j, "lost")) n += j.value("samples", 0ULL);
  return n;
}

class PkmdTelemetry : public PkmdTest {
 protected:
  json stats() {
    RawClient c(socket_);
    return c.request(R"({"cmd":"stats"})", 10s);
  }
};

TEST_F(PkmdTelemetry, SubscribeRepliesWithTheDeliveredRateAndRefusesOneAboveTheCycleRate) {
  RawClient c(socket_);
  const json r = c.request(R"({"cmd":"subscribe","rate_hz":300})");
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  // 2000 / 300 = 6.67 -> every 7th cycle: 285.7 Hz, as the reply says.
  EXPECT_EQ(r["subscribed"]["decimation"], 7) << r.dump();
  EXPECT_DOUBLE_EQ(r["subscribed"]["rate_hz"].get<double>(), kRate / 7) << r.dump();
  EXPECT_DOUBLE_EQ(r["subscribed"]["cycle_rate_hz"].get<double>(), kRate) << r.dump();
  RawClient d(socket_);
  const json above = d.request(R"({"cmd":"subscribe","rate_hz":2001})");
  EXPECT_EQ(above["error"]["code"], "bad_request") << above.dump();
  // Refused: not subscribed, so the next line is the reply to the next request.
  const json st = d.request(R"({"cmd":"status"})");
  EXPECT_TRUE(st.value("ok", false)) << st.dump();
  // Unsubscribe: the stream ends; the connection keeps answering.
  const json un = c.request(R"({"cmd":"unsubscribe"})");
  // Samples queued before the reply may come first: read until the reply.
  json reply = un;
  for (int i = 0; i < 2000 && reply.is_object() && reply.contains("stream"); ++i) {
    const auto l = c.read_line(5s);
    ASSERT_TRUE(l);
    reply = json::parse(*l, nullptr, false);
  }
  EXPECT_TRUE(reply.value("ok", false)) << reply.dump();
  EXPECT_FALSE(c.read_line(300ms)) << "a stream line after unsubscribe";
}

// A client resubscribing in a loop changes its rate each time but is logged once: it cannot
// flood the log.
TEST_F(PkmdTelemetry, ResubscribingChangesTheRateAndIsLoggedOnce) {
  RawClient c(socket_);
  std::string batch;
  for (int i = 0; i < 500; ++i) {
    batch += R"({"cmd":"subscribe","rate_hz":)" + std::to_string(1 + i % 7) + "}\n";
    if (i % 2 == 0)
      batch += R"({"cmd":"unsubscribe"})"
               "\n";  // alternating: still one log line
  }
  batch += R"({"cmd":"subscribe","rate_hz":2000,"id":"last"})"
           "\n";
  ASSERT_TRUE(c.send_all(batch));
  json last;
  for (int i = 0; i < 100000 && !last.is_object(); ++i) {
    const auto l = c.read_line(10s);
    ASSERT_TRUE(l);
    const json j = json::parse(*l, nullptr, false);
    if (j.value("id", json()) == "last") last = j;
  }
  EXPECT_EQ(last["subscribed"]["decimation"], 1) << last.dump();
  // The full rate from here on: consecutive cycles.
  std::vector<std::uint64_t> cycles;
  while (cycles.size() < 200) {
    const auto l = c.read_line(10s);
    ASSERT_TRUE(l);
    const json j = json::parse(*l, nullptr, false);
    if (is_stream(j, "sample")) cycles.push_back(j["cycle"]);
  }
  for (std::size_t i = 1; i < cycles.size(); ++i) EXPECT_EQ(cycles[i], cycles[i - 1] + 1);
  std::size_t logged = 0;
  for (std::size_t at = 0; (at = pkmd_->log().find("subscribed at", at)) != std::string::npos; ++at) ++logged;
  EXPECT_EQ(logged, 1u) << log_excerpt();
}

TEST_F(PkmdTelemetry, GeometryIsTheConfigsJoints) {
  RawClient c(socket_);
  const json r = c.request(R"({"cmd":"geometry"})");
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  const YAML::Node doc = YAML::Load(config_text_);
  const YAML::Node g = doc["machine"]["geometry"];
  ASSERT_TRUE(g) << "machine.geometry in the config";
  for (int j = 0; j < 6; ++j)
    for (int k = 0; k < 3; ++k) {
      EXPECT_DOUBLE_EQ(r["geometry"]["base_joints"][j][k].get<double>(), g["base_joints"][j][k].as<double>());
      EXPECT_DOUBLE_EQ(r["geometry"]["platform_joints"][j][k].get<double>(), g["platform_joints"][j][k].as<double>());
    }
  EXPECT_EQ(r["geometry"]["home_pose"].size(), 6u);
  EXPECT_EQ(r["geometry"]["stroke"].size(), 2u);
}

// Rates and decimation at two rates, and the events of an enable and a motion in the order
// they happened, each before the first sample that shows its effect.
TEST_F(PkmdTelemetry, EveryDecimatedCycleAndTheEventsInOrder) {
  Subscriber slow(socket_, 100), full(socket_, kRate);
  ASSERT_EQ(slow.reply()["subscribed"]["decimation"], 20) << slow.reply().dump();
  ASSERT_EQ(full.reply()["subscribed"]["decimation"], 1) << full.reply().dump();
  slow.start();
  full.start();
  ASSERT_NO_FATAL_FAILURE(enable());
  const CtlResult m = ctl("move 0.01 -0.005 0.8 0 0 0.01 --wait", 30);
  ASSERT_EQ(m.exit_code, 0) << m.describe();
  ASSERT_TRUE(slow.wait_for([](const json& j) { return is_stream(j, "event") && j["event"] == "motion_ended"; }))
      << log_excerpt();
  // Enough samples at the slow rate, however fast the host got through the motion (waiting on
  // a count, not a time).
  ASSERT_TRUE(slow.wait_samples(60));
  slow.stop();
  full.stop();

  for (Subscriber* s : {&slow, &full}) {
    const std::vector<json> lines = s->lines();
    const std::uint64_t d = s == &slow ? 20 : 1;
    const std::string who = s == &slow ? "100 Hz subscriber" : "2 kHz subscriber";
    EXPECT_EQ(count_lost(lines), 0u) << who;
    expect_every_decimated_cycle(s->sample_cycles(), d, 50, who);
    // The events as they came: names, cycles non-decreasing, each before the samples of its cycle.
    std::vector<std::string> events;
    std::uint64_t last_event_cycle = 0, last_sample_cycle = 0;
    for (const json& j : lines) {
      if (is_stream(j, "sample")) last_sample_cycle = j["cycle"].get<std::uint64_t>();
      if (!is_stream(j, "event")) continue;
      const std::string e = j["event"].get<std::string>();
      events.push_back(e == "state" ? "state " + j["state"].get<std::string>() : e);
      const auto c = j["cycle"].get<std::uint64_t>();
      EXPECT_GE(c, last_event_cycle) << who << ": " << j.dump();
      // The RT side's events come before the first sample of their cycle; the supervisor's own
      // (a motion accepted, ended) carry the cycle of the last sample it had seen.
      // An event comes before every sample of a later cycle (one taken between cycles, with a
      // command, carries the cycle before it); the supervisor's own (a motion accepted, ended)
      // carry the cycle of the last sample it had seen.
      EXPECT_GE(c, last_sample_cycle) << who << ": an event after a sample of a later cycle: " << j.dump();
      last_event_cycle = c;
      EXPECT_DOUBLE_EQ(j["t"].get<double>(), static_cast<double>(c) / kRate) << j.dump();
    }
    const std::vector<std::string> expected = {"state enabling", "state enabled", "motion_started",
                                               "state moving",   "motion_ended",  "state enabled"};
    EXPECT_EQ(events, expected) << who;
  }
  // What a sample carries: the motion while it ran, then none; the pose once measured.
  bool saw_motion = false;
  for (const json& j : full.lines()) {
    if (!is_stream(j, "sample")) continue;
    ASSERT_EQ(j["q"].size(), 6u) << j.dump();
    ASSERT_EQ(j["current"].size(), 6u) << j.dump();
    ASSERT_EQ(j["inertia"].size(), 6u) << j.dump();
    if (j["motion"].is_object()) saw_motion = true;
    if (j["state"] == "moving") {
      EXPECT_TRUE(j["motion"].is_object() && j["pose"].is_array()) << j.dump();
    }
  }
  EXPECT_TRUE(saw_motion);
  for (const json& j : full.lines())
    if (is_stream(j, "event") && j["event"] == "motion_ended") {
      EXPECT_EQ(j["outcome"], "completed") << j.dump();
    }
  const json st = stats();
  EXPECT_EQ(st.value("telemetry_dropped", 1ULL), 0u) << st.dump();
}

// A client that subscribes at the full rate and never reads: it loses its own samples (and is
// told how many once it reads again), while another subscriber gets every one of its cycles
// and the supervisor hands over every sample (nothing dropped by the RT side).
TEST_F(PkmdTelemetry, AStalledSubscriberLosesOnlyItsOwnSamples) {
  Subscriber stalled(socket_, kRate);
  ASSERT_TRUE(stalled.reply().value("ok", false)) << stalled.reply().dump();
  Subscriber other(socket_, 100);
  other.start();
  ASSERT_NO_FATAL_FAILURE(enable());
  // 2 kHz of ~900-byte samples: the kernel's socket buffer and the 128 KiB queue fill within a
  // second of machine time; wait until the daemon says it is losing samples.
  json st;
  const auto end = Clock::now() + 30s;
  while (Clock::now() < end) {
    st = stats();
    bool losing = false;
    for (const json& s : st.value("subscribers", json::array()))
      if (s.value("lost_samples", 0ULL) > 2000) losing = true;
    if (losing) break;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(st.contains("subscribers")) << st.dump();
  std::uint64_t lost = 0;
  for (const json& s : st["subscribers"]) lost = std::max<std::uint64_t>(lost, s.value("lost_samples", 0ULL));
  ASSERT_GT(lost, 2000u) << st.dump();
  for (const json& s : st["subscribers"])
    EXPECT_LE(s.value("queued_bytes", 0ULL), 200u * 1024) << "a subscriber's queue is bounded: " << s.dump();
  EXPECT_EQ(st.value("telemetry_dropped", 1ULL), 0u) << st.dump();
  // The stalled one reads again: a lost line first (after what was queued), then samples.
  stalled.start();
  ASSERT_TRUE(stalled.wait_for([](const json& j) { return is_stream(j, "lost"); }, 20s));
  other.stop();
  stalled.stop();
  EXPECT_EQ(count_lost(other.lines()), 0u);
  expect_every_decimated_cycle(other.sample_cycles(), 20, 50, "the subscriber beside the stalled one");
  std::size_t lost_told = 0;
  for (const json& j : stalled.lines())
    if (is_stream(j, "lost")) {
      lost_told += j["samples"].get<std::size_t>();
      EXPECT_GE(j["total_samples"].get<std::size_t>(), lost_told) << j.dump();
    }
  EXPECT_GE(lost_told, lost) << "the stalled subscriber is told at least what stats counted then";
  EXPECT_EQ(stats().value("telemetry_dropped", 1ULL), 0u);
}

// Sixteen subscribers at once (every session), each at its own rate; one leaves mid-stream;
// the spare connections still answer stop and status.
TEST_F(PkmdTelemetry, SixteenSubscribersEachAtItsRateOneLeavingMidStream) {
  const double rates[] = {2000, 1000, 500, 400, 250, 200, 100, 100, 100, 50, 50, 40, 20, 10, 10, 5};
  std::vector<std::unique_ptr<Subscriber>> subs;
  for (double r : rates) {
    subs.push_back(std::make_unique<Subscriber>(socket_, r));
    ASSERT_TRUE(subs.back()->reply().value("ok", false)) << r << " Hz: " << subs.back()->reply().dump();
    subs.back()->start();
  }
  // Every session is taken: a 17th connection is a spare one, for stop, disable and status.
  {
    RawClient spare(socket_);
    EXPECT_TRUE(spare.request(R"({"cmd":"status"})").value("ok", false));
  }
  {
    RawClient spare(socket_);
    const json r = spare.request(R"({"cmd":"subscribe"})");
    EXPECT_EQ(r["error"]["code"], "busy") << r.dump();
  }
  {
    RawClient spare(socket_);
    EXPECT_TRUE(spare.request(R"({"cmd":"stop"})").value("ok", false)) << "stop must always reach the machine";
  }
  // The slowest (5 Hz) sees three samples.
  ASSERT_TRUE(subs.back()->wait_samples(3));
  subs[6]->close();  // a 100 Hz one leaves mid-stream
  const std::size_t before = subs[7]->sample_cycles().size();
  ASSERT_TRUE(subs[7]->wait_samples(before + 100));
  for (std::size_t i = 0; i < subs.size(); ++i) {
    if (i == 6) continue;
    subs[i]->stop();
    const auto d = static_cast<std::uint64_t>(kRate / rates[i]);
    EXPECT_EQ(count_lost(subs[i]->lines()), 0u) << rates[i] << " Hz";
    expect_every_decimated_cycle(subs[i]->sample_cycles(), d, 2, std::to_string(rates[i]) + " Hz subscriber");
  }
  const json st = stats();
  EXPECT_EQ(st.value("subscribers", json::array()).size(), 15u) << st.dump();
  EXPECT_EQ(st.value("telemetry_dropped", 1ULL), 0u) << st.dump();
}

// A fault in the benchmark: the flight record holds the 2 s before it and 0.3 s after, at the
// full cycle rate, is named in the log, the stream and the status, and the directory keeps only
// the newest max_files fault files (never a symlink or another file).
class PkmdFlightRecorder : public PkmdTelemetry {
 protected:
  static constexpr double kFaultAt = 10.0;  // [s] machine time since power-on
  std::string adjust_config(std::string text) const override {
    char entry[256];
    std::snprintf(entry, sizeof entry,
                  "plant:\n  faults:\n    - {at: %.2f, kind: drive_fault, drive: 3, value: 0x2310}\n", kFaultAt);
    return replace_once(std::move(text), "plant:\n", entry) + "\nflight_recorder:\n  max_files: 3\n";
  }
};

TEST_F(PkmdFlightRecorder, AFaultInTheBenchmarkLeavesTheSecondsBeforeIt) {
  // Earlier fault files (older names), a symlink named like one, another file: only the
  // oldest real fault files may go.
  for (const char* n :
       {"fault-20200101T000000.000Z-a.csv", "fault-20200102T000000.000Z-b.csv", "fault-20200103T000000.000Z-c.csv"})
    write_file(dir_.file(n), "t_s\n");
  write_file(dir_.file("outside.csv"), "keep me\n");
  ASSERT_EQ(::symlink(dir_.file("outside.csv").c_str(), dir_.file("fault-20190101T000000.000Z-link.csv").c_str()), 0);
  write_file(dir_.file("notes.txt"), "keep me too\n");

  Subscriber sub(socket_, 50);
  sub.start();
  ASSERT_NO_FATAL_FAILURE(enable());
  auto machine_time = [](const json& j) { return static_cast<double>(j.value("cycles", 0ULL)) / kRate; };
  // The benchmark (2 s) started 1.0-1.6 s of machine time before the fault: the window holds
  // the hold before it and the motion into the fault.
  const json s0 = wait_status([&](const json& j) { return machine_time(j) >= kFaultAt - 1.6; }, 30s);
  ASSERT_LT(machine_time(s0), kFaultAt - 1.0) << "too late to run 2 s before the fault: " << s0.dump();
  RawClient c(socket_);
  ASSERT_TRUE(c.request(R"({"cmd":"run","trajectory":"benchmark"})").value("ok", false));
  ASSERT_TRUE(sub.wait_for([](const json& j) { return is_stream(j, "event") && j["event"] == "flight_record"; }, 30s))
      << log_excerpt();
  sub.stop();
  std::uint64_t fault_cycle = 0, moving_cycle = 0;
  std::string file;
  for (const json& j : sub.lines()) {
    if (is_stream(j, "event") && j["event"] == "state" && j["state"] == "moving") moving_cycle = j["cycle"];
    if (is_stream(j, "event") && j["event"] == "fault") {
      fault_cycle = j["cycle"].get<std::uint64_t>();
      EXPECT_EQ(j["code"], "drive_fault") << j.dump();
      EXPECT_NE(j["message"].get<std::string>().find("drive 4"), std::string::npos) << j.dump();
    }
    if (is_stream(j, "event") && j["event"] == "flight_record") file = j.value("file", "");
  }
  ASSERT_GT(fault_cycle, 0u);
  ASSERT_FALSE(file.empty());
  EXPECT_EQ(std::filesystem::path(file).parent_path(), std::filesystem::path(dir_.path()));
  EXPECT_NE(file.find("-drive_fault.csv"), std::string::npos) << file;
  EXPECT_NE(pkmd_->log().find("flight record: " + file), std::string::npos) << log_excerpt();
  const json st = raw_status();
  EXPECT_EQ(st.value("last_flight_record", ""), file) << st.dump();
  EXPECT_EQ(st["fault"].value("flight_record", ""), file) << st.dump();

  // The file: a recording (header, one row per cycle), 2 s before the fault to 0.3 s after.
  std::istringstream in(read_file(file));
  std::string header, line;
  ASSERT_TRUE(std::getline(in, header));
  EXPECT_EQ(header.rfind("t_s,state,mode,", 0), 0u) << header;
  std::vector<std::uint64_t> cycles;
  std::set<std::string> states_after;
  std::size_t moving_before = 0;
  ASSERT_GT(moving_cycle, 0u);
  while (std::getline(in, line)) {
    const auto last_comma = line.rfind(',');
    const std::uint64_t cyc = std::stoull(line.substr(last_comma + 1));
    const auto c1 = line.find(','), c2 = line.find(',', c1 + 1);
    const std::string state = line.substr(c1 + 1, c2 - c1 - 1);
    // Before the fault: holding until the benchmark began (its planning took machine time
    // too), moving from then on.
    if (cyc < fault_cycle) {
      EXPECT_EQ(state, cyc <= moving_cycle ? "holding" : "moving")
          << "cycle " << cyc << ", moving from " << moving_cycle;
      moving_before += state == "moving" ? 1 : 0;
    } else {
      states_after.insert(state);
    }
    cycles.push_back(cyc);
  }
  EXPECT_GT(moving_before, 400u) << "the benchmark ran into the fault";
  EXPECT_LT(moving_cycle, fault_cycle);
  ASSERT_FALSE(cycles.empty());
  EXPECT_EQ(cycles.front(), fault_cycle - 4000) << "2 s at 2 kHz before the fault";
  EXPECT_EQ(cycles.back(), fault_cycle + 600) << "0.3 s after it";
  EXPECT_EQ(cycles.size(), 4601u) << "every cycle, nothing more";
  for (std::size_t i = 1; i < cycles.size(); ++i) ASSERT_EQ(cycles[i], cycles[i - 1] + 1) << i;
  EXPECT_TRUE(states_after.count("faulted")) << "the fault and after it";

  // Bounded count: the new file and the two newest older ones; the symlink, its target and
  // the other file untouched.
  std::vector<std::string> fault_files;
  for (const auto& e : std::filesystem::directory_iterator(dir_.path())) {
    const std::string n = e.path().filename().string();
    if (n.rfind("fault-", 0) == 0 && !e.is_symlink()) fault_files.push_back(n);
  }
  std::sort(fault_files.begin(), fault_files.end());
  ASSERT_EQ(fault_files.size(), 3u);
  EXPECT_EQ(fault_files[0], "fault-20200102T000000.000Z-b.csv");
  EXPECT_EQ(fault_files[1], "fault-20200103T000000.000Z-c.csv");
  EXPECT_TRUE(std::filesystem::is_symlink(dir_.file("fault-20190101T000000.000Z-link.csv")));
  EXPECT_EQ(read_file(dir_.file("outside.csv")), "keep me\n");
  EXPECT_EQ(read_file(dir_.file("notes.txt")), "keep me too\n");
}

// The recording directory given with "." and ".." (as `--record-dir .` from a shell): the
// flight record still goes there (the writer refuses such components in a path, so the
// directory is normalised first; it was not, and the record was refused).
class PkmdFlightRecorderDotDir : public PkmdTelemetry {
 protected:
  std::vector<std::string> extra_args() const override {
    std::filesystem::create_directories(dir_.file("sub"));
    return {"--record-dir", dir_.path() + "/sub/../."};
  }
  std::string adjust_config(std::string text) const override {
    return replace_once(std::move(text), "plant:\n",
                        "plant:\n  faults:\n    - {at: 3.0, kind: drive_fault, drive: 0, value: 0x2310}\n");
  }
};

TEST_F(PkmdFlightRecorderDotDir, TheRecordGoesToTheNormalisedDirectory) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const json s = wait_status([](const json& j) { return j.value("last_flight_record", json()).is_string(); }, 30s);
  ASSERT_TRUE(s.value("last_flight_record", json()).is_string()) << s.dump() << "\n" << log_excerpt();
  const std::string file = s["last_flight_record"];
  EXPECT_EQ(std::filesystem::path(file).parent_path(), std::filesystem::path(dir_.path())) << file;
  EXPECT_TRUE(std::filesystem::is_regular_file(file)) << file;
}

// The recording directory moved away while pkmd runs and its name made a symlink to another
// directory holding fault-*.csv files of its own (max_files 1): the record goes into the
// directory pkmd opened (where it is now), is named there in the log and in status, and the trim
// goes through that directory's descriptor: the other directory's files all stay. (The trim
// went by name: four of its five files were deleted, and status named rec/... which led there.)
class PkmdFlightRecorderMovedDir : public PkmdTelemetry {
 protected:
  std::vector<std::string> extra_args() const override {
    std::filesystem::create_directories(dir_.file("rec"));
    std::filesystem::create_directories(dir_.file("victim"));
    return {"--record-dir", dir_.file("rec")};
  }
  std::string adjust_config(std::string text) const override {
    return replace_once(std::move(text), "plant:\n",
                        "plant:\n  faults:\n    - {at: 6.0, kind: drive_fault, drive: 2, value: 0x2310}\n") +
           "\nflight_recorder:\n  max_files: 1\n";
  }
};

TEST_F(PkmdFlightRecorderMovedDir, TheTrimNeverReachesTheDirectoryNowAtItsName) {
  std::vector<std::string> theirs;
  for (int d = 1; d <= 5; ++d) {
    theirs.push_back(dir_.file("victim/fault-2000010" + std::to_string(d) + "T000000.000Z-x.csv"));
    write_file(theirs.back(), "theirs\n");
  }
  ASSERT_NO_FATAL_FAILURE(enable());
  const json s0 = raw_status();
  std::filesystem::rename(dir_.file("rec"), dir_.file("rec.old"));
  ASSERT_EQ(::symlink(dir_.file("victim").c_str(), dir_.file("rec").c_str()), 0);
  ASSERT_LT(s0.value("cycles", 0ULL), 5 * 2000ULL) << "moved before the fault at 6 s";
  const json s = wait_status([](const json& j) { return j.value("last_flight_record", json()).is_string(); }, 30s);
  ASSERT_TRUE(s.value("last_flight_record", json()).is_string()) << s.dump() << "\n" << log_excerpt();
  const std::string file = s["last_flight_record"];
  EXPECT_EQ(std::filesystem::path(file).parent_path(), std::filesystem::path(dir_.file("rec.old"))) << file;
  EXPECT_TRUE(std::filesystem::is_regular_file(file)) << file;
  for (const std::string& t : theirs) {
    EXPECT_TRUE(std::filesystem::exists(t)) << t << " deleted";
    EXPECT_EQ(read_file(t), "theirs\n") << t;
  }
  std::this_thread::sleep_for(200ms);
  EXPECT_NE(pkmd_->log().find("was moved since pkmd opened it"), std::string::npos) << log_excerpt();
}

}  // namespace
}  // namespace pkmd::process_test
