// SPDX-License-Identifier: Apache-2.0
// Requests that are malformed, oversized or out of order: each gets its documented error
// code (protocol.hpp) and changes nothing.
#include "pkmd_process.hpp"

#include <sys/stat.h>

namespace pkmd::process_test {
namespace {

struct Bad {
  std::string line;
  std::string code;
};

// Malformed requests whose well-formed neighbours would change something.
const std::vector<Bad>& malformed() {
  static const std::vector<Bad> v = {
      {"hello", "bad_request"},                                                          // not JSON
      {"{\"cmd\":\"enable\"", "bad_request"},                                            // truncated JSON
      {"[\"enable\"]", "bad_request"},                                                   // not an object
      {"{}", "bad_request"},                                                             // no cmd
      {"{\"cmd\":7}", "bad_request"},                                                    // cmd of the wrong type
      {"{\"cmd\":\"fly\"}", "unknown_command"},                                          // unknown command
      {"{\"cmd\":\"ENABLE\"}", "unknown_command"},                                       // names are case-sensitive
      {"{\"cmd\":\"enable\",\"force\":true}", "bad_request"},                            // extra key
      {"{\"cmd\":\"disable\",\"now\":1}", "bad_request"},                                // extra key
      {"{\"cmd\":\"enable\",\"cmd\":\"enable\"}", "bad_request"},                        // duplicate key
      {"{\"cmd\":\"mode\",\"mode\":\"pid\",\"x\":1}", "bad_request"},                    // extra key on a valid mode
      {"{\"cmd\":\"mode\",\"mode\":\"fast\"}", "bad_request"},                           // unknown mode
      {"{\"cmd\":\"mode\",\"mode\":1}", "bad_request"},                                  // wrong type
      {"{\"cmd\":\"mode\"}", "bad_request"},                                             // missing argument
      {"{\"cmd\":\"move\",\"pose\":\"home\"}", "bad_request"},                           // wrong type
      {"{\"cmd\":\"move\",\"pose\":[0,0,0.8,0,0]}", "bad_request"},                      // five numbers
      {"{\"cmd\":\"move\",\"pose\":[0,0,800,0,0,0]}", "bad_request"},                    // mm, not m
      {"{\"cmd\":\"move\",\"pose\":[0,0,0.8,0,0,0],\"speed_scale\":2}", "bad_request"},  // out of range
      {"{\"cmd\":\"run\"}", "bad_request"},                                              // neither source
      {"{\"cmd\":\"run\",\"trajectory\":\"circle\"}", "bad_request"},                    // unknown trajectory
      {"{\"cmd\":\"run\",\"trajectory\":\"benchmark\",\"file\":\"/x.csv\"}", "bad_request"},  // both
      {"{\"cmd\":\"run\",\"file\":\"rel.csv\"}", "bad_request"},                              // relative path
      {"{\"cmd\":\"record\",\"action\":\"start\"}", "bad_request"},                           // no file
      {"{\"cmd\":\"reload\",\"file\":\"/etc/passwd\"}", "bad_request"},                       // extra key
      {"{\"cmd\":\"status\",\"id\":{\"a\":1}}", "bad_request"},                               // id of the wrong type
      {"{\"cmd\":\"enable\",\"id\":1.5}", "bad_request"},                                     // id not an integer
      {std::string("{\"cmd\":\"enable\"}\0", 15) + "x", "bad_request"},                       // NUL in the line
      {std::string(20, '[') + std::string(20, ']'), "bad_request"},                           // deeper than kMaxDepth
  };
  return v;
}

class PkmdRequests : public PkmdTest {
 protected:
  // Sends each line on one connection; checks the error code and that status is unchanged.
  void expect_refused(const std::vector<Bad>& bad) {
    const json before = essential(raw_status());
    ASSERT_FALSE(before.empty());
    RawClient c(socket_);
    ASSERT_TRUE(c.connected());
    for (const Bad& b : bad) {
      SCOPED_TRACE("request: " + json(b.line).dump(-1, ' ', false, json::error_handler_t::replace));
      const json r = c.request(b.line);
      ASSERT_TRUE(r.is_object()) << "no JSON reply\n" << log_excerpt();
      EXPECT_FALSE(r.value("ok", true)) << r.dump();
      EXPECT_TRUE(r.contains("id")) << r.dump();
      ASSERT_TRUE(r.contains("error") && r["error"].is_object()) << r.dump();
      EXPECT_EQ(r["error"].value("code", ""), b.code) << r.dump();
      EXPECT_FALSE(r["error"].value("message", "").empty()) << r.dump();
    }
    // Let the RT side act on anything wrongly sent, then compare.
    std::this_thread::sleep_for(200ms);
    EXPECT_EQ(essential(raw_status()), before);
    ASSERT_TRUE(pkmd_->running()) << log_excerpt();
  }
};

TEST_F(PkmdRequests, MalformedWhileDisabledGetErrorsAndChangeNothing) {
  ASSERT_NO_FATAL_FAILURE(expect_refused(malformed()));
  EXPECT_EQ(raw_status().value("state", ""), "disabled");
}

TEST_F(PkmdRequests, MalformedWhileEnabledGetErrorsAndChangeNothing) {
  ASSERT_NO_FATAL_FAILURE(enable());
  ASSERT_NO_FATAL_FAILURE(expect_refused(malformed()));
  const json s = raw_status();
  EXPECT_EQ(s.value("state", ""), "enabled") << s.dump();
  EXPECT_EQ(s.value("mode", ""), "decoupled") << s.dump();
}

TEST_F(PkmdRequests, IdIsEchoedOnErrorsAndSuccess) {
  RawClient c(socket_);
  json r = c.request(R"({"cmd":"status","id":"abc"})");
  EXPECT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_EQ(r["id"], "abc") << r.dump();
  r = c.request(R"({"cmd":"fly","id":42})");
  EXPECT_EQ(r["id"], 42) << r.dump();
  EXPECT_EQ(r.value("error", json::object()).value("code", ""), "unknown_command") << r.dump();
  r = c.request(R"({"cmd":"move","id":7,"pose":[0,0,0.8,0,0,0]})");
  EXPECT_EQ(r["id"], 7) << r.dump();
  EXPECT_EQ(r.value("error", json::object()).value("code", ""), "not_enabled") << r.dump();
  r = c.request("nonsense");
  EXPECT_TRUE(r.contains("id") && r["id"].is_null()) << r.dump();
}

TEST_F(PkmdRequests, OversizedLineIsRefusedAndTheConnectionClosed) {
  const json before = essential(raw_status());
  {
    RawClient c(socket_);
    // A valid request padded with spaces past 64 KiB: refused without being parsed.
    std::string line = R"({"cmd":"enable")" + std::string(70 * 1024, ' ') + "}";
    c.send_all(line + "\n");
    const auto reply = c.read_line(10s);
    ASSERT_TRUE(reply.has_value()) << "no reply to an oversized line\n" << log_excerpt();
    const json r = json::parse(*reply, nullptr, false);
    EXPECT_FALSE(r.value("ok", true)) << *reply;
    EXPECT_EQ(r.value("error", json::object()).value("code", ""), "line_too_long") << *reply;
    EXPECT_TRUE(c.closed_by_peer(10s)) << "connection not closed after line_too_long";
  }
  {
    // 1 MiB without any newline: refused once the limit is passed, without waiting for '\n'.
    RawClient c(socket_);
    c.send_all(std::string(1024 * 1024, 'x'));  // may stop early when the server closes
    const auto reply = c.read_line(10s);
    ASSERT_TRUE(reply.has_value()) << "no reply to an endless line\n" << log_excerpt();
    EXPECT_EQ(json::parse(*reply, nullptr, false).value("error", json::object()).value("code", ""), "line_too_long")
        << *reply;
    EXPECT_TRUE(c.closed_by_peer(10s));
  }
  {
    // Exactly at the limit: read and parsed (and refused as not JSON, not as too long).
    RawClient c(socket_);
    const json r = c.request(std::string(64 * 1024, 'y'));
    EXPECT_EQ(r.value("error", json::object()).value("code", ""), "bad_request") << r.dump();
    // The connection stays usable.
    EXPECT_TRUE(c.request(R"({"cmd":"status"})").value("ok", false));
  }
  EXPECT_EQ(essential(raw_status()), before);
  EXPECT_EQ(raw_status().value("state", ""), "disabled");
}

TEST_F(PkmdRequests, MotionBeforeEnableIsNotEnabled) {
  const json before = essential(raw_status());
  for (const char* args : {"run benchmark", "move 0 0 0.8 0 0 0", "home"}) {
    const CtlResult r = ctl(args, 15);
    EXPECT_EQ(r.exit_code, 1) << args << ": " << r.describe();
    EXPECT_NE(r.err.find("[not_enabled]"), std::string::npos) << args << ": " << r.describe();
  }
  RawClient c(socket_);
  const json r = c.request(R"({"cmd":"run","trajectory":"benchmark"})");
  EXPECT_EQ(r.value("error", json::object()).value("code", ""), "not_enabled") << r.dump();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(essential(raw_status()), before);
  // Never enabled: no pose was measured, and the status says so rather than show 0 0 0.
  EXPECT_TRUE(raw_status()["pose"].is_null()) << raw_status().dump();
  const CtlResult st = ctl("status", 15);
  EXPECT_NE(st.out.find("not measured yet"), std::string::npos) << st.describe();
  ASSERT_NO_FATAL_FAILURE(enable());
  const json s = raw_status();
  ASSERT_TRUE(s["pose"].is_array()) << s.dump();
  EXPECT_NEAR(s["pose"][2].get<double>(), 0.8, 1e-3) << s.dump();  // home
}

TEST_F(PkmdRequests, RequestsWhileMovingAreRefusedAndTheMotionGoesOn) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const CtlResult run = ctl("--json run benchmark", 15);
  ASSERT_EQ(run.exit_code, 0) << run.describe();
  const json accepted = run.out_json();
  const auto motion_id = accepted.value("motion", json::object()).value("id", 0ULL);
  ASSERT_GT(motion_id, 0ULL) << run.describe();
  json s = wait_status([](const json& j) { return is_state(j, "moving"); });
  ASSERT_TRUE(is_state(s, "moving")) << s.dump();

  RawClient c(socket_);
  auto code = [&](const std::string& line) {
    const json r = c.request(line);
    return r.is_object() ? r.value("error", json::object()).value("code", std::string("(ok)")) : std::string("(none)");
  };
  EXPECT_EQ(code(R"({"cmd":"mode","mode":"pid"})"), "not_at_standstill");
  EXPECT_EQ(code(R"({"cmd":"run","trajectory":"benchmark"})"), "busy");
  EXPECT_EQ(code(R"({"cmd":"move","pose":[0,0,0.8,0,0,0]})"), "busy");
  EXPECT_EQ(code(R"({"cmd":"home"})"), "busy");
  const CtlResult busy = ctl("run benchmark", 15);
  EXPECT_EQ(busy.exit_code, 1) << busy.describe();
  EXPECT_NE(busy.err.find("[busy]"), std::string::npos) << busy.describe();
  const CtlResult mode = ctl("mode pid", 15);
  EXPECT_EQ(mode.exit_code, 1) << mode.describe();
  EXPECT_NE(mode.err.find("[not_at_standstill]"), std::string::npos) << mode.describe();

  s = raw_status();
  if (is_state(s, "moving")) {  // still on the same motion, same mode
    EXPECT_EQ(s["motion"].value("id", 0ULL), motion_id) << s.dump();
    EXPECT_EQ(s.value("mode", ""), "decoupled") << s.dump();
  }
  s = wait_status([](const json& j) { return is_state(j, "enabled") && j["motion"].is_null(); }, 30s);
  ASSERT_TRUE(is_state(s, "enabled")) << s.dump() << "\n" << log_excerpt();
  ASSERT_TRUE(s["last_motion"].is_object()) << s.dump();
  EXPECT_EQ(s["last_motion"].value("id", 0ULL), motion_id) << s.dump();
  EXPECT_EQ(s["last_motion"].value("outcome", ""), "completed") << s.dump();
  EXPECT_EQ(s.value("mode", ""), "decoupled") << s.dump();
  EXPECT_LT(s["last_motion"].value("max_error_um", 1e9), 150.0) << s.dump();  // undisturbed
}

// A disable behind a flood of requests: it is acknowledged and it happens, and every mode
// request is either queued or refused ("command queue full"), none dropped silently. (Whether
// the queue fills here depends on the host; RtLoop.ADisableIsNeverLostToAFullCommandQueue
// fills it deterministically. A reviewer saw the disable lost in 8 of 11 runs before.)
TEST_F(PkmdRequests, ADisableBehindAFullCommandQueueIsNeverLost) {
  ASSERT_NO_FATAL_FAILURE(enable());
  RawClient c(socket_);
  std::string burst;
  // 1000: their replies (~105 bytes each if all refused) stay under the server's 256 KiB
  // output limit per client, whatever this host's timing makes of the queue.
  for (int i = 0; i < 1000; ++i)
    burst += R"({"cmd":"mode","mode":"decoupled"})"
             "\n";
  burst += R"({"cmd":"disable"})"
           "\n";
  ASSERT_TRUE(c.send_all(burst));
  int ok = 0, full = 0;
  json last;
  for (int i = 0; i < 1001; ++i) {
    const auto line = c.read_line(30s);
    ASSERT_TRUE(line) << "reply " << i << " missing";
    last = json::parse(*line, nullptr, false);
    if (i == 1000) break;
    if (last.value("ok", false)) ++ok;
    if (last.value("error", json::object()).value("message", "").find("command queue full") != std::string::npos)
      ++full;
  }
  EXPECT_TRUE(last.value("ok", false)) << last.dump();
  EXPECT_EQ(ok + full, 1000) << "every mode request either queued or refused, none dropped silently";
  const json s = wait_status([](const json& j) { return is_state(j, "disabled"); }, 10s);
  EXPECT_TRUE(is_state(s, "disabled")) << s.dump() << "\nqueued " << ok << ", refused " << full;
}

// Paths the supervisor must not open: a FIFO (open() would block it, and with it every
// client and the watchdog, until someone reads or writes) and a device, for a trajectory and
// for a recording alike. Refused at once with the reason; the daemon answers on.
// enable and disable pipelined in one write: both are carried out, in order, and the
// machine ends disabled (a disable judged against telemetry that does not yet show the
// queued enable must not be answered "already disabled" and dropped).
TEST_F(PkmdRequests, DisableRightAfterEnableEndsDisabled) {
  RawClient c(socket_);
  ASSERT_TRUE(c.send_all(R"({"cmd":"enable"})"
                         "\n"
                         R"({"cmd":"disable"})"
                         "\n"));
  for (int i = 0; i < 2; ++i) {
    const auto line = c.read_line(10s);
    ASSERT_TRUE(line);
    EXPECT_TRUE(json::parse(*line, nullptr, false).value("ok", false)) << *line;
  }
  std::this_thread::sleep_for(500ms);  // long enough for the enable, had the disable been lost
  const json s = wait_status([](const json& j) { return is_state(j, "disabled"); }, 10s);
  EXPECT_TRUE(is_state(s, "disabled")) << s.dump();
}

TEST_F(PkmdRequests, FifosAndDevicesAreRefusedForTrajectoriesAndRecordings) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string fifo = dir_.file("t.fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& p : {fifo, std::string("/dev/zero")}) {
    const CtlResult r = ctl("run --file " + p, 15);
    EXPECT_EQ(r.exit_code, 1) << r.describe();
    EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.describe();
  }
  for (const std::string& p : {fifo, std::string("/dev/full")}) {
    const CtlResult r = ctl("record start " + p, 15);
    EXPECT_EQ(r.exit_code, 1) << r.describe();
    EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.describe();
  }
  EXPECT_TRUE(is_state(raw_status(), "enabled"));
}

TEST_F(PkmdRequests, EnableTwiceIsOkAndChangesNothing) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const json before = essential(raw_status());
  const CtlResult r = ctl("enable", 15);
  EXPECT_EQ(r.exit_code, 0) << r.describe();
  EXPECT_NE(r.out.find("already enabled"), std::string::npos) << r.describe();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(essential(raw_status()), before);
  // Disable twice, likewise.
  ASSERT_EQ(ctl("disable", 15).exit_code, 0);
  const json dis = wait_status([](const json& j) { return is_state(j, "disabled"); });
  ASSERT_TRUE(is_state(dis, "disabled")) << dis.dump();
  const CtlResult r2 = ctl("disable", 15);
  EXPECT_EQ(r2.exit_code, 0) << r2.describe();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(essential(raw_status()), essential(dis));
}

// Motions that the checks refuse before anything moves: a target outside the workspace, one
// at a singular (flat) pose, and a trajectory file with a bad row. Each gets `refused` with
// the reason (the file's with its line), and the machine holds where it was.
TEST_F(PkmdRequests, MotionsOutsideTheWorkspaceOrFromABadFileAreRefusedWithTheReason) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const json before = essential(raw_status());
  const CtlResult far = ctl("move 0 0 2.0 0 0 0", 15);  // 1.2 m above home: past every stroke
  EXPECT_EQ(far.exit_code, 1) << far.describe();
  EXPECT_NE(far.err.find("[refused]"), std::string::npos) << far.describe();
  EXPECT_NE(far.err.find("target pose refused"), std::string::npos) << far.describe();
  const CtlResult tilted = ctl("move 0 0 0.8 1.5 0 0", 15);  // tilted 86 deg about x
  EXPECT_EQ(tilted.exit_code, 1) << tilted.describe();
  EXPECT_NE(tilted.err.find("[refused]"), std::string::npos) << tilted.describe();

  const std::string csv = dir_.file("bad.csv");
  {
    std::ofstream f(csv);
    f << "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n0.5,0.01,0,0.8,0,0,zero\n1.0,0.02,0,0.8,0,0,0\n";
  }
  const CtlResult bad = ctl("run --file " + csv, 15);
  EXPECT_EQ(bad.exit_code, 1) << bad.describe();
  EXPECT_NE(bad.err.find("[refused]"), std::string::npos) << bad.describe();
  EXPECT_NE(bad.err.find("bad.csv:3:"), std::string::npos) << "names the line: " << bad.describe();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(essential(raw_status()), before);
  EXPECT_EQ(raw_status().value("state", ""), "enabled");
}

// A disable during a motion ends it for the supervisor too: status shows no motion and the
// motion's outcome, a new motion is accepted, and a `pkmctl run --wait` following the motion
// returns (it did not complete). Three ways: disable; stop, then disable; stop and disable in
// one write. Before, the RT side dropped the motion without a word: status showed it at 0 %
// for ever, every motion was "busy", stop said there was none, --wait hung.
TEST_F(PkmdRequests, ADisableDuringAMotionEndsItAndANewMotionIsAccepted) {
  const std::vector<std::string> ways = {"disable", "stop, then disable", "stop and disable in one write"};
  for (const std::string& way : ways) {
    SCOPED_TRACE(way);
    ASSERT_NO_FATAL_FAILURE(enable());
    CtlResult waited;
    std::thread waiter([&] { waited = ctl("--json run benchmark --wait", 60); });
    json s = wait_status([](const json& j) { return is_state(j, "moving"); }, 30s);
    ASSERT_TRUE(is_state(s, "moving")) << s.dump();
    const auto id = s["motion"].value("id", 0ULL);
    if (way == "disable") {
      EXPECT_EQ(ctl("disable", 15).exit_code, 0);
    } else if (way == "stop, then disable") {
      EXPECT_EQ(ctl("stop", 15).exit_code, 0);
      EXPECT_EQ(ctl("disable", 15).exit_code, 0);
    } else {
      RawClient c(socket_);
      ASSERT_TRUE(c.send_all(R"({"cmd":"stop"})"
                             "\n"
                             R"({"cmd":"disable"})"
                             "\n"));
      for (int i = 0; i < 2; ++i) EXPECT_TRUE(c.read_line(10s).has_value()) << "reply " << i;
    }
    s = wait_status([](const json& j) { return is_state(j, "disabled") && j["motion"].is_null(); }, 15s);
    waiter.join();  // bounded: pkmctl runs under a 60 s timeout
    EXPECT_TRUE(is_state(s, "disabled")) << s.dump();
    EXPECT_TRUE(s["motion"].is_null()) << s.dump();
    ASSERT_TRUE(s["last_motion"].is_object()) << s.dump();
    EXPECT_EQ(s["last_motion"].value("id", 0ULL), id) << s.dump();
    EXPECT_EQ(s["last_motion"].value("outcome", ""), "disabled") << s.dump();
    EXPECT_EQ(waited.exit_code, 1) << "run --wait returns, not completed: " << waited.describe();
    EXPECT_NE(waited.err.find("did not complete: disabled"), std::string::npos) << waited.describe();
    const CtlResult stop = ctl("stop", 15);
    EXPECT_NE(stop.out.find("no motion to stop"), std::string::npos) << stop.describe();
    ASSERT_NO_FATAL_FAILURE(enable());
    const CtlResult home = ctl("home --wait", 60);
    EXPECT_EQ(home.exit_code, 0) << home.describe();
    ASSERT_EQ(ctl("disable", 15).exit_code, 0);
    ASSERT_TRUE(is_state(wait_status([](const json& j) { return is_state(j, "disabled"); }), "disabled"));
  }
}

// Answers never claim an effect the RT side will not produce. Each request below is judged
// against the state the requests before it leave (several in one write included).
class PkmdAnswers : public PkmdRequests {
 protected:
  // The replies to `lines`, sent in one write (null where one is missing).
  std::vector<json> pipelined(const std::vector<std::string>& lines) {
    RawClient c(socket_);
    std::vector<json> replies = c.requests(lines);
    EXPECT_EQ(replies.size(), lines.size()) << "replies missing\n" << log_excerpt();
    replies.resize(lines.size());
    return replies;
  }
  static std::string message(const json& r) { return r.is_object() ? r.value("message", std::string()) : ""; }
  json start_benchmark() {
    EXPECT_EQ(ctl("run benchmark", 15).exit_code, 0);
    return wait_status([](const json& j) { return is_state(j, "moving"); });
  }
};

TEST_F(PkmdAnswers, EnableDuringAMotionIsAlreadyEnabledAndTheMotionGoesOn) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const json moving = start_benchmark();
  ASSERT_TRUE(is_state(moving, "moving")) << moving.dump();
  const CtlResult r = ctl("enable", 15);
  EXPECT_EQ(r.exit_code, 0) << r.describe();
  EXPECT_NE(r.out.find("already enabled"), std::string::npos) << r.describe();
  const json s = raw_status();
  EXPECT_TRUE(is_state(s, "moving")) << s.dump();
  EXPECT_EQ(s["motion"].value("id", 0ULL), moving["motion"].value("id", 1ULL)) << s.dump();
}

TEST_F(PkmdAnswers, StopWhileStoppingIsAlreadyStopping) {
  ASSERT_NO_FATAL_FAILURE(enable());
  ASSERT_TRUE(is_state(start_benchmark(), "moving"));
  const std::vector<json> r = pipelined({R"({"cmd":"stop"})", R"({"cmd":"stop"})"});
  EXPECT_EQ(message(r[0]), "stopping on the path") << r[0].dump();
  EXPECT_EQ(message(r[1]), "already stopping on the path") << r[1].dump();
  const json s = wait_status([](const json& j) { return is_state(j, "enabled") && j["motion"].is_null(); });
  EXPECT_EQ(s.value("last_motion", json::object()).value("outcome", ""), "stopped") << s.dump();
}

// A stop right behind the motion it stops, in one write: the motion is stopped, not "no
// motion to stop" while it then runs to its end.
TEST_F(PkmdAnswers, AStopInTheSameWriteAsItsMotionStopsIt) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::vector<json> r = pipelined({R"({"cmd":"run","trajectory":"benchmark"})", R"({"cmd":"stop"})"});
  ASSERT_TRUE(r[0].value("ok", false)) << r[0].dump();
  EXPECT_EQ(message(r[1]), "stopping on the path") << r[1].dump();
  const json s = wait_status([](const json& j) { return is_state(j, "enabled") && j["motion"].is_null(); });
  EXPECT_EQ(s.value("last_motion", json::object()).value("outcome", ""), "stopped") << s.dump();
}

// disable, enable in one write: the enable is not "already enabled" (judged before the
// disable): the machine ends enabled.
TEST_F(PkmdAnswers, AnEnableRightAfterADisableInOneWriteEndsEnabled) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::vector<json> r = pipelined({R"({"cmd":"disable"})", R"({"cmd":"enable"})"});
  EXPECT_EQ(message(r[1]), "enabling") << r[1].dump();
  std::this_thread::sleep_for(500ms);  // time for a disable to win, had the enable been lost
  const json s = wait_status([](const json& j) { return is_state(j, "enabled"); });
  EXPECT_TRUE(is_state(s, "enabled")) << s.dump();
}

// enable, mode in one write: the mode is judged while enabling (not at standstill): refused,
// not answered "mode pid" and then dropped by the RT side.
TEST_F(PkmdAnswers, AModeRightAfterAnEnableIsAppliedOrRefusedNeverDropped) {
  const std::vector<json> r = pipelined({R"({"cmd":"enable"})", R"({"cmd":"mode","mode":"pid"})"});
  const json s = wait_status([](const json& j) { return is_state(j, "enabled"); });
  ASSERT_TRUE(is_state(s, "enabled")) << s.dump();
  if (r[1].value("ok", false)) {
    EXPECT_EQ(s.value("mode", ""), "pid") << "answered " << r[1].dump() << ", status " << s.dump();
  } else {
    EXPECT_EQ(r[1].value("error", json::object()).value("code", ""), "not_at_standstill") << r[1].dump();
    EXPECT_EQ(s.value("mode", ""), "decoupled") << s.dump();
  }
}

// disable, enable, mode in one write: the mode is refused while the drives are enabling, and
// the refusal says so (it said "only at standstill" of a machine at rest).
TEST_F(PkmdAnswers, AModeWhileTheDrivesAreEnablingSaysEnabling) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::vector<json> r =
      pipelined({R"({"cmd":"disable"})", R"({"cmd":"enable"})", R"({"cmd":"mode","mode":"pid"})"});
  if (!r[2].value("ok", false)) {
    const std::string m = r[2].value("error", json::object()).value("message", "");
    EXPECT_NE(m.find("the drives are enabling"), std::string::npos) << r[2].dump();
    EXPECT_EQ(m.find("only at standstill"), std::string::npos) << r[2].dump();
  }
  EXPECT_TRUE(is_state(wait_status([](const json& j) { return is_state(j, "enabled"); }), "enabled"));
}

// A second disable in one write is "already disabling" (as a second stop is "already stopping").
TEST_F(PkmdAnswers, ASecondDisableInOneWriteIsAlreadyDisabling) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::vector<json> r = pipelined({R"({"cmd":"disable"})", R"({"cmd":"disable"})"});
  EXPECT_EQ(message(r[0]), "disabling") << r[0].dump();
  EXPECT_EQ(message(r[1]).rfind("already disabl", 0), 0u) << r[1].dump();
}

// unsubscribe without a subscription says there was none; with one, "unsubscribed".
TEST_F(PkmdAnswers, UnsubscribeWithoutASubscriptionSaysThereWasNone) {
  const std::vector<json> r =
      pipelined({R"({"cmd":"unsubscribe"})", R"({"cmd":"subscribe","rate_hz":1})", R"({"cmd":"unsubscribe"})"});
  EXPECT_TRUE(r[0].value("ok", false)) << r[0].dump();
  EXPECT_NE(message(r[0]).find("not subscribed"), std::string::npos) << r[0].dump();
  EXPECT_EQ(message(r[2]), "unsubscribed") << r[2].dump();
}

}  // namespace
}  // namespace pkmd::process_test
