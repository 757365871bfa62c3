// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/gains.hpp"

#include <gtest/gtest.h>

using namespace pkmd;

// Each mode gets its own gains, told apart by their values; a value outside the enum gets
// none (before, it silently got the decoupled gains).
TEST(ControllerGains, EachModeSelectsItsOwnGainsAndNoOtherModeFallsBack) {
  ControllerGains g;
  g.pid = {1.0, 2.0, 3.0};
  g.feedforward = {10.0, 0.0, 30.0};
  g.decoupled = {100.0, 0.0, 300.0};
  const ControllerGains& c = g;
  ASSERT_NE(c.of(ControlMode::pid), nullptr);
  ASSERT_NE(c.of(ControlMode::feedforward), nullptr);
  ASSERT_NE(c.of(ControlMode::decoupled), nullptr);
  EXPECT_EQ(c.of(ControlMode::pid)->kp, 1.0);
  EXPECT_EQ(c.of(ControlMode::pid)->ki, 2.0);
  EXPECT_EQ(c.of(ControlMode::feedforward)->kp, 10.0);
  EXPECT_EQ(c.of(ControlMode::decoupled)->kp, 100.0);
  EXPECT_EQ(c.of(static_cast<ControlMode>(3)), nullptr);
  EXPECT_EQ(c.of(static_cast<ControlMode>(-1)), nullptr);

  // The mutable one writes the mode's own member.
  g.of(ControlMode::feedforward)->kd = 31.0;
  EXPECT_EQ(g.feedforward.kd, 31.0);
  EXPECT_EQ(g.decoupled.kd, 300.0);
  EXPECT_EQ(g.pid.kd, 3.0);
}
