// SPDX-License-Identifier: Apache-2.0
// The daemon's request policy, without a daemon: every request kind in every machine state
// (and the situations the states do not tell apart: a fault's controlled stop, a motion
// booked but not yet taken) against a table written from the documented rules
// (protocol.hpp's error codes, README: "enable during a motion: already enabled; a second
// stop: already stopping"; motions only enabled and at rest; the mode at standstill only;
// stop, disable and status always answered).
#include "pkmd/daemon/request_policy.hpp"

#include <gtest/gtest.h>

#include <array>
#include <string>
#include <vector>

using namespace pkmd;
using namespace pkmd::daemon;
using core::MachineState;
using V = Decision::Verdict;

namespace {

constexpr std::array kAllKinds = {RequestKind::status, RequestKind::enable, RequestKind::disable, RequestKind::home,
                                  RequestKind::stop,   RequestKind::stats,  RequestKind::reload,  RequestKind::move,
                                  RequestKind::run,    RequestKind::mode,   RequestKind::record,  RequestKind::drives};

// One situation of the machine as the supervisor sees it.
struct Situation {
  const char* name;
  MachineSnapshot snap;
};

MachineSnapshot snap(MachineState s, bool fault = false, bool booked = false, bool running = false) {
  MachineSnapshot m;
  m.state = s;
  m.fault_latched = fault;
  if (fault) m.fault_message = "following error (drive 3: node 3 on can0)";
  if (booked) m.motion = BookedMotion{7, "benchmark"};
  m.motion_running = running;
  return m;
}

// Expected: verdict and, when refused, the code. Columns in kAllKinds order:
//   status enable disable home stop stats reload move run mode record drives
struct Expect {
  V verdict;
  ErrorCode code = ErrorCode::internal;
};
constexpr Expect act{V::act}, ans{V::answer};
constexpr Expect busy{V::refuse, ErrorCode::busy}, not_enabled{V::refuse, ErrorCode::not_enabled},
    faulted{V::refuse, ErrorCode::faulted}, not_still{V::refuse, ErrorCode::not_at_standstill};

struct Row {
  Situation situation;
  std::array<Expect, 12> expect;
};

const std::vector<Row>& table() {
  static const std::vector<Row> rows = {
      //                                   status enable disable home stop stats reload move run mode record drives
      {{"disabled", snap(MachineState::disabled)},
       {act, act, act, not_enabled, ans, act, act, not_enabled, not_enabled, act, act, act}},
      {{"enabling", snap(MachineState::enabling)},
       {act, ans, act, not_enabled, ans, act, act, not_enabled, not_enabled, not_still, act, act}},
      {{"enabled at rest", snap(MachineState::holding)}, {act, ans, act, act, ans, act, act, act, act, act, act, act}},
      {{"moving", snap(MachineState::moving, false, true, true)},
       {act, ans, act, busy, act, act, act, busy, busy, not_still, act, act}},
      {{"stopping (pkmctl stop)", snap(MachineState::stopping, false, true, true)},
       {act, ans, act, busy, ans, act, act, busy, busy, not_still, act, act}},
      {{"stopping, no motion booked", snap(MachineState::stopping)},
       {act, ans, act, busy, ans, act, act, busy, busy, not_still, act, act}},
      {{"a fault's controlled stop", snap(MachineState::stopping, true, true, true)},
       {act, busy, act, busy, ans, act, act, busy, busy, not_still, act, act}},
      {{"disabling", snap(MachineState::disabling)},
       {act, act, act, not_enabled, ans, act, act, not_enabled, not_enabled, not_still, act, act}},
      {{"faulted", snap(MachineState::faulted, true)},
       {act, act, act, faulted, ans, act, act, faulted, faulted, act, act, act}},
      // Accepted a moment ago: the RT side has not shown it yet, the sample still says holding.
      {{"enabled, a motion booked not yet taken", snap(MachineState::holding, false, true, true)},
       {act, ans, act, busy, act, act, act, busy, busy, not_still, act, act}},
  };
  return rows;
}

std::string kind_name(RequestKind k) {
  constexpr std::array<const char*, 12> names = {"status", "enable", "disable", "home", "stop",   "stats",
                                                 "reload", "move",   "run",     "mode", "record", "drives"};
  return names[static_cast<std::size_t>(k)];
}

}  // namespace

TEST(RequestPolicy, EveryKindInEveryStateAsTheRulesSay) {
  // Every machine state appears in the table at least once.
  for (MachineState s : {MachineState::disabled, MachineState::enabling, MachineState::holding, MachineState::moving,
                         MachineState::stopping, MachineState::disabling, MachineState::faulted}) {
    bool seen = false;
    for (const Row& r : table()) seen = seen || r.situation.snap.state == s;
    EXPECT_TRUE(seen) << core::to_string(s);
  }
  for (const Row& r : table()) {
    for (std::size_t i = 0; i < kAllKinds.size(); ++i) {
      const Decision d = decide(kAllKinds[i], r.situation.snap);
      const Expect& e = r.expect[i];
      EXPECT_EQ(d.verdict, e.verdict) << kind_name(kAllKinds[i]) << " in " << r.situation.name << ": " << d.message;
      if (e.verdict == V::refuse) {
        EXPECT_EQ(d.code, e.code) << kind_name(kAllKinds[i]) << " in " << r.situation.name << ": " << d.message;
        EXPECT_FALSE(d.message.empty()) << "a refusal says why: " << kind_name(kAllKinds[i]);
      }
      if (e.verdict == V::answer) {
        EXPECT_FALSE(d.message.empty()) << "an answer says what it did";
      }
    }
  }
}

TEST(RequestPolicy, AnswersClaimNoEffectThatWillNotHappen) {
  EXPECT_EQ(decide(RequestKind::enable, snap(MachineState::moving, false, true, true)).message, "already enabled");
  EXPECT_EQ(decide(RequestKind::enable, snap(MachineState::holding)).message, "already enabled");
  EXPECT_EQ(decide(RequestKind::enable, snap(MachineState::enabling)).message, "already enabling");
  EXPECT_EQ(
      decide(RequestKind::stop, snap(MachineState::stopping, false, true, true)).message.rfind("already stopping", 0),
      0u);
  EXPECT_EQ(decide(RequestKind::stop, snap(MachineState::holding)).message, "no motion to stop");
  EXPECT_EQ(decide(RequestKind::disable, snap(MachineState::disabled)).message, "already disabled");
  const Decision from_fault = decide(RequestKind::disable, snap(MachineState::faulted, true));
  EXPECT_NE(from_fault.message.find("already disabled by the fault"), std::string::npos) << from_fault.message;
}

TEST(RequestPolicy, RefusalsSayWhyWithTheFaultOrTheMotion) {
  const Decision f = decide(RequestKind::move, snap(MachineState::faulted, true));
  EXPECT_NE(f.message.find("following error (drive 3: node 3 on can0)"), std::string::npos) << f.message;
  const Decision b = decide(RequestKind::run, snap(MachineState::moving, false, true, true));
  EXPECT_NE(b.message.find("motion 7 'benchmark'"), std::string::npos) << b.message;
  const Decision braking = decide(RequestKind::enable, snap(MachineState::stopping, true, true, true));
  EXPECT_NE(braking.message.find("following error (drive 3"), std::string::npos) << braking.message;
  // The state as the status reply names it: "enabled" is never called "holding".
  const Decision n = decide(RequestKind::home, snap(MachineState::disabling));
  EXPECT_NE(n.message.find("(state disabled)"), std::string::npos) << n.message;
  // Disable names the motion it ends.
  const Decision d = decide(RequestKind::disable, snap(MachineState::moving, false, true, true));
  EXPECT_NE(d.message.find("motion 7 'benchmark' ends here"), std::string::npos) << d.message;
}

TEST(RequestPolicy, WireStatesAreTheProtocolsNames) {
  // protocol.hpp: "disabled" | "enabling" | "enabled" | "moving" | "stopping" | "faulted".
  EXPECT_STREQ(wire_state(MachineState::disabled), "disabled");
  EXPECT_STREQ(wire_state(MachineState::enabling), "enabling");
  EXPECT_STREQ(wire_state(MachineState::holding), "enabled");
  EXPECT_STREQ(wire_state(MachineState::moving), "moving");
  EXPECT_STREQ(wire_state(MachineState::stopping), "stopping");
  EXPECT_STREQ(wire_state(MachineState::disabling), "disabled");
  EXPECT_STREQ(wire_state(MachineState::faulted), "faulted");
}

TEST(RequestPolicy, EachRequestHasItsKind) {
  const std::vector<std::pair<Command, RequestKind>> cases = {{cmd::Status{}, RequestKind::status},
                                                              {cmd::Enable{}, RequestKind::enable},
                                                              {cmd::Disable{}, RequestKind::disable},
                                                              {cmd::Home{}, RequestKind::home},
                                                              {cmd::Stop{}, RequestKind::stop},
                                                              {cmd::Stats{}, RequestKind::stats},
                                                              {cmd::Reload{}, RequestKind::reload},
                                                              {cmd::Move{}, RequestKind::move},
                                                              {cmd::Run{}, RequestKind::run},
                                                              {cmd::Mode{}, RequestKind::mode},
                                                              {cmd::Record{}, RequestKind::record},
                                                              {cmd::Drives{}, RequestKind::drives},
                                                              {cmd::Subscribe{}, RequestKind::subscribe},
                                                              {cmd::Unsubscribe{}, RequestKind::unsubscribe},
                                                              {cmd::Geometry{}, RequestKind::geometry}};
  ASSERT_EQ(cases.size(), std::variant_size_v<Command>) << "every alternative of the request variant";
  for (const auto& [c, k] : cases) EXPECT_EQ(request_kind(c), k) << command_name(c);
}

// A second disable while the drives are disabling says so (as a second stop does); a mode
// while they are enabling or disabling names that, not "standstill" of a machine at rest.
TEST(RequestPolicy, DisablingAndEnablingAreNamedForWhatTheyAre) {
  EXPECT_EQ(decide(RequestKind::disable, snap(MachineState::disabling)).message, "already disabling");
  const Decision enabling = decide(RequestKind::mode, snap(MachineState::enabling));
  EXPECT_EQ(enabling.verdict, V::refuse);
  EXPECT_EQ(enabling.code, ErrorCode::not_at_standstill);
  EXPECT_NE(enabling.message.find("the drives are enabling"), std::string::npos) << enabling.message;
  const Decision disabling = decide(RequestKind::mode, snap(MachineState::disabling));
  EXPECT_NE(disabling.message.find("the drives are disabling"), std::string::npos) << disabling.message;
}

// During the check of a motion request (it runs for up to a second), a stop is sent and says
// the motion being checked will not start (not "no motion to stop"); a disable says it too.
TEST(RequestPolicy, AStopOrDisableDuringAMotionsCheckSaysItWillNotStart) {
  MachineSnapshot m = snap(MachineState::holding);
  m.checking = "/srv/a\nb.csv";
  const Decision stop = decide(RequestKind::stop, m);
  EXPECT_EQ(stop.verdict, V::act);
  EXPECT_EQ(stop.message, "stopped: the motion being checked ('/srv/a\\x0Ab.csv') will not start");
  const Decision disable = decide(RequestKind::disable, m);
  EXPECT_EQ(disable.verdict, V::act);
  EXPECT_EQ(disable.message, "disabling; the motion being checked ('/srv/a\\x0Ab.csv') will not start");
  EXPECT_EQ(decide(RequestKind::stop, snap(MachineState::holding)).message, "no motion to stop");
}
