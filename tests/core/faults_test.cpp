// SPDX-License-Identifier: Apache-2.0
#include "pkmd/core/faults.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>

using namespace pkmd;
using namespace pkmd::core;

namespace {
// The interface as it is pinned (process tests, scripts, docs/faults.md): written out here, not
// taken from the tables, so that a changed code, text or category fails.
struct ExpectedCause {
  FaultCause cause;
  const char* code;
  const char* text;
  StopCategory stop;
};
constexpr ExpectedCause kCauses[] = {
    {FaultCause::none, "none", "none", StopCategory::none},
    {FaultCause::controller, "controller", "controller", StopCategory::immediate},
    {FaultCause::drive, "drive_fault", "drive fault", StopCategory::immediate},
    {FaultCause::tpdo_missing, "tpdo_missing", "position TPDOs missing", StopCategory::immediate},
    {FaultCause::enable_timeout, "enable_timeout", "drives did not reach operation enabled in time",
     StopCategory::immediate},
    {FaultCause::bus, "bus", "bus failure", StopCategory::immediate},
    {FaultCause::current_saturated, "current_saturated", "current saturated too long", StopCategory::controlled},
    {FaultCause::stroke_ahead, "stroke_ahead", "stroke end ahead closer than the braking distance",
     StopCategory::controlled},
    {FaultCause::overruns, "rt_overruns", "RT loop overran too many cycles in a row", StopCategory::controlled},
    {FaultCause::drive_dropped, "drive_dropped", "drive left operation enabled without a fault (stopped at the drive)",
     StopCategory::immediate},
};

struct ExpectedStatus {
  ControllerStatus status;
  const char* code;
  const char* text;
};
constexpr ExpectedStatus kStatuses[] = {
    {ControllerStatus::ok, "controller", "ok"},
    {ControllerStatus::not_initialised, "controller", "controller not initialised"},
    {ControllerStatus::following_error, "following_error", "following error exceeded"},
    {ControllerStatus::stroke_limit, "stroke_limit", "strut outside its stroke"},
    {ControllerStatus::velocity_limit, "velocity_limit", "strut velocity limit exceeded"},
    {ControllerStatus::encoder_jump, "encoder_jump", "encoder jump"},
    {ControllerStatus::encoder_invalid, "encoder_invalid", "encoder value invalid"},
    {ControllerStatus::fk_failed, "forward_kinematics", "forward kinematics failed"},
    {ControllerStatus::desired_invalid, "desired_pose_invalid", "desired pose unreachable or singular"},
    {ControllerStatus::mode_invalid, "controller", "controller mode invalid"},
};

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}
}  // namespace

TEST(Faults, EveryCauseHasItsPinnedCodeTextAndStopCategory) {
  ASSERT_EQ(kFaults.size(), std::size(kCauses));
  for (const ExpectedCause& e : kCauses) {
    SCOPED_TRACE(e.code);
    EXPECT_STREQ(to_string(e.cause), e.text);
    EXPECT_EQ(stop_category(e.cause, ControllerStatus::ok), e.stop);
    EXPECT_EQ(fault_wire_code(e.cause, ControllerStatus::ok), e.code);  // ok: the controller cause's own code
  }
  EXPECT_STREQ(to_string(StopCategory::none), "none");
  EXPECT_STREQ(to_string(StopCategory::immediate), "immediate");
  EXPECT_STREQ(to_string(StopCategory::controlled), "controlled");
}

TEST(Faults, EveryControllerStatusHasItsPinnedCodeAndTextAndStopsAtOnce) {
  ASSERT_EQ(kControllerStatuses.size(), std::size(kStatuses));
  for (const ExpectedStatus& e : kStatuses) {
    SCOPED_TRACE(e.code);
    EXPECT_STREQ(to_string(e.status), e.text);
    EXPECT_EQ(fault_wire_code(FaultCause::controller, e.status), e.code);
    EXPECT_EQ(stop_category(FaultCause::controller, e.status), StopCategory::immediate);
  }
}

TEST(Faults, EveryCodeRoundTripsToItsCauseAndStatus) {
  for (const ExpectedCause& e : kCauses) {
    const auto c = fault_cause_from_code(e.code);
    ASSERT_TRUE(c.has_value()) << e.code;
    EXPECT_EQ(*c, e.cause) << e.code;
    EXPECT_EQ(fault_wire_code(*c, ControllerStatus::ok), e.code);
  }
  for (const ExpectedStatus& e : kStatuses) {
    EXPECT_EQ(fault_cause_from_code(e.code), FaultCause::controller) << e.code;
    if (std::string_view(e.code) == "controller") {
      EXPECT_FALSE(controller_status_from_code(e.code).has_value());  // shared: names no single status
      continue;
    }
    const auto s = controller_status_from_code(e.code);
    ASSERT_TRUE(s.has_value()) << e.code;
    EXPECT_EQ(*s, e.status) << e.code;
    EXPECT_EQ(fault_wire_code(FaultCause::controller, *s), e.code);
  }
}

TEST(Faults, UnknownCodesAreRefusedNamingTheValidOnes) {
  for (const char* s : {"", "Drive_fault", "drive fault", "overruns", "unknown", "fk_failed", "controller "}) {
    EXPECT_FALSE(fault_cause_from_code(s).has_value()) << '"' << s << '"';
    EXPECT_FALSE(controller_status_from_code(s).has_value()) << '"' << s << '"';
  }
  const std::string why = unknown_fault_code("overruns");
  EXPECT_NE(why.find("\"overruns\""), std::string::npos) << why;
  for (const ExpectedCause& e : kCauses) EXPECT_NE(why.find(e.code), std::string::npos) << why;
  for (const ExpectedStatus& e : kStatuses) EXPECT_NE(why.find(e.code), std::string::npos) << why;
}

// A value outside the enums (corrupted memory) is reported as unknown with its number: never
// as no fault, never as another fault, and it stops the machine at once.
TEST(Faults, AValueOutsideTheEnumsIsUnknownWithItsNumberNeverNone) {
  const auto bad_cause = static_cast<FaultCause>(200);
  EXPECT_EQ(fault_wire_code(bad_cause, ControllerStatus::ok), "unknown_cause_200");
  EXPECT_STREQ(to_string(bad_cause), "unknown");
  EXPECT_EQ(stop_category(bad_cause, ControllerStatus::ok), StopCategory::immediate);
  EXPECT_EQ(fault_wire_code(static_cast<FaultCause>(10), ControllerStatus::ok), "unknown_cause_10");

  const auto bad_status = static_cast<ControllerStatus>(42);
  EXPECT_EQ(fault_wire_code(FaultCause::controller, bad_status), "unknown_controller_status_42");
  EXPECT_STREQ(to_string(bad_status), "unknown");
  EXPECT_EQ(stop_category(FaultCause::controller, bad_status), StopCategory::immediate);
  EXPECT_STREQ(to_string(static_cast<StopCategory>(7)), "unknown");
}

// docs/faults.md's table of wire codes has a row for every code, with the code's stop category,
// and no row for a code that does not exist.
TEST(Faults, TheDocsListEveryWireCodeWithItsStopCategory) {
  const std::string doc = read_file(std::string(PKMD_SOURCE_DIR) + "/docs/faults.md");
  ASSERT_FALSE(doc.empty()) << "docs/faults.md not read";
  const auto section = doc.find("## Wire codes");
  ASSERT_NE(section, std::string::npos) << "docs/faults.md has no \"## Wire codes\" section";
  const std::string table = doc.substr(section);

  std::map<std::string, std::string> documented;  // code -> stop category
  const std::regex row(R"(^\| `([a-z_]+)` \| ([a-z]+) \|)");
  std::istringstream lines(table);
  for (std::string line; std::getline(lines, line);) {
    std::smatch m;
    if (std::regex_search(line, m, row)) {
      EXPECT_TRUE(documented.emplace(m[1], m[2]).second) << "documented twice: " << m[1];
    }
  }
  std::set<std::string> codes;
  for (const ExpectedCause& e : kCauses) {
    if (e.cause == FaultCause::none) continue;  // no fault: status shows "fault": null
    codes.insert(e.code);
    ASSERT_TRUE(documented.count(e.code)) << "docs/faults.md lacks the code " << e.code;
    EXPECT_EQ(documented[e.code], to_string(e.stop)) << e.code;
  }
  for (const ControllerStatusRow& r : kControllerStatuses) {
    codes.insert(r.code);
    ASSERT_TRUE(documented.count(r.code)) << "docs/faults.md lacks the code " << r.code;
    EXPECT_EQ(documented[r.code], "immediate") << r.code;
  }
  for (const auto& [code, stop] : documented)
    EXPECT_TRUE(codes.count(code)) << "docs/faults.md documents a code that does not exist: " << code;
}
