// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/control_mode.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

using namespace pkmd;

namespace {
// The spellings every interface uses (config files, the control socket, the CLIs): written
// out here, not taken from the table, so that a renamed row fails.
struct Expected {
  ControlMode mode;
  const char* name;
};
constexpr Expected kExpected[] = {
    {ControlMode::pid, "pid"},
    {ControlMode::feedforward, "feedforward"},
    {ControlMode::decoupled, "decoupled"},
};
}  // namespace

TEST(ControlMode, EveryModeRoundTripsThroughItsName) {
  ASSERT_EQ(kControlModes.size(), std::size(kExpected));
  for (const Expected& e : kExpected) {
    EXPECT_STREQ(to_string(e.mode), e.name);
    const auto back = parse_control_mode(e.name);
    ASSERT_TRUE(back.has_value()) << e.name;
    EXPECT_EQ(*back, e.mode) << e.name;
    EXPECT_STREQ(to_string(*back), e.name);
  }
  for (const ControlModeRow& r : kControlModes) EXPECT_FALSE(std::string(r.description).empty()) << r.name;
}

TEST(ControlMode, TheNamesForTheCommandLinesAreTheTablesInOrder) {
  EXPECT_EQ(control_mode_names(), (std::vector<std::string>{"pid", "feedforward", "decoupled"}));
  EXPECT_EQ(control_mode_list(), "pid, feedforward, decoupled");
  EXPECT_EQ(control_mode_list(" | "), "pid | feedforward | decoupled");
}

TEST(ControlMode, UnknownNamesAreRefusedNeverDefaulted) {
  for (const char* s : {"", "PID", "Pid", " pid", "pid ", "decoupled\n", "ff", "feed_forward", "unknown", "none"})
    EXPECT_FALSE(parse_control_mode(s).has_value()) << '"' << s << '"';
  // A name with an embedded NUL is not "pid" (a C string comparison would say it is).
  EXPECT_FALSE(parse_control_mode(std::string_view("pid\0x", 5)).has_value());
  const std::string why = unknown_control_mode("PID");
  EXPECT_NE(why.find("\"PID\""), std::string::npos) << why;
  for (const Expected& e : kExpected) EXPECT_NE(why.find(e.name), std::string::npos) << why;
}

TEST(ControlMode, AValueOutsideTheEnumIsNamedUnknownNotAnotherMode) {
  EXPECT_STREQ(to_string(static_cast<ControlMode>(3)), "unknown");
  EXPECT_STREQ(to_string(static_cast<ControlMode>(-1)), "unknown");
}

TEST(ControlMode, ParsingWorksAtCompileTime) {
  static_assert(parse_control_mode("decoupled") == ControlMode::decoupled);
  static_assert(!parse_control_mode("Decoupled"));
  SUCCEED();
}
