// SPDX-License-Identifier: Apache-2.0
// The `controller:` section as read from the project's own config file: gains that would
// make a drive loop unstable are refused where they stand; which keys a reload applies.
#include "pkmd/control/controller_config.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <string>
#include <vector>

#include "pkmd/model/config_error.hpp"
#include "pkmd/model/yaml_reader.hpp"
#include "pkmd/system/system_config.hpp"

using namespace pkmd;

namespace {

const std::string& palida_text() {
  static const std::string t = yaml::read_text_file(PKMD_SOURCE_DIR "/config/palida.yaml");
  return t;
}

// The config with the decoupled gains' line replaced (a PD); *line gets its 1-based number.
std::string with_decoupled(double kp, double kd, int* line) {
  std::string t = palida_text();
  const std::string key = "    decoupled:   {";
  const auto at = t.find(key);
  EXPECT_NE(at, std::string::npos);
  if (at == std::string::npos) return t;
  const auto end = t.find('}', at);
  *line = 1 + static_cast<int>(std::count(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
  char b[96];
  std::snprintf(b, sizeof b, "    decoupled:   {kp: %.1f, kd: %.3f}", kp, kd);
  return t.replace(at, end + 1 - at, b);
}

// The config's own decoupled gains, as the file states them.
PidGains configured_decoupled() { return parse_system_config(palida_text(), "palida.yaml").controller.gains.decoupled; }

}  // namespace

TEST(ControllerConfig, TheDesignRulesGainsAndSofterOnesAreAccepted) {
  int line = 0;
  const PidGains g = configured_decoupled();
  EXPECT_NO_THROW((void)parse_system_config(with_decoupled(g.kp, g.kd, &line), "palida.yaml"));
  EXPECT_NO_THROW((void)parse_system_config(with_decoupled(0.5 * g.kp, 0.5 * g.kd, &line), "palida.yaml"));
}

// The reviewer's example: kp 9e9 enabled on the loopback plant tripped the velocity limit
// after 18 ms with the platform 90 mm off. Now it never reaches the loop. 30x the design's
// kp (beyond its 14 dB gain margin) is refused too, and the message says where and why.
TEST(ControllerConfig, GainsThatMakeTheLoopUnstableAreRefusedWithFileLineAndKey) {
  const PidGains g = configured_decoupled();
  for (double kp : {9e9, 30 * g.kp}) {
    int line = 0;
    const std::string text = with_decoupled(kp, g.kd, &line);
    try {
      (void)parse_system_config(text, "palida.yaml");
      ADD_FAILURE() << "kp " << kp << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.file(), "palida.yaml");
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_EQ(e.key(), "controller.gains.decoupled") << e.what();
      const std::string what = e.what();
      EXPECT_NE(what.find("unstable"), std::string::npos) << what;
      char rule[96];  // the rule's gains, as the file states them (they are the rule's: ClosedLoop tests)
      std::snprintf(rule, sizeof rule, "kp %.1f, ki %.1f, kd %.3f", g.kp, g.ki, g.kd);
      EXPECT_NE(what.find(rule), std::string::npos) << what << "\n" << rule;
    }
  }
}

TEST(ControllerConfig, ReloadAppliesTheGainKeysOnly) {
  for (const char* k :
       {"controller.gains", "controller.gains.pid.kp", "controller.nominal_inertia", "controller.velocity_filter_hz",
        "controller.integral_acceleration_limit", "controller.friction_estimate.coulomb",
        "controller.design.bandwidth_hz", "controller.design.integral_ratio.decoupled", "controller.command_delay",
        "controller.feedforward_lead", "controller.velocity_estimate"}) {
    EXPECT_TRUE(reloadable_key(k)) << k;
  }
  for (const char* k : {"controller.mode", "controller.limits.following_error", "controller.gainsx", "controller",
                        "machine.bodies.slider.mass", "control.rate_hz", "can", "gains"}) {
    EXPECT_FALSE(reloadable_key(k)) << k;
  }
}

// The keys of the tracking controller: a value outside its range, a word outside its set and
// the old scalar form of integral_ratio are refused where they stand, naming the key.
TEST(ControllerConfig, TheTrackingKeysAreCheckedWithFileLineAndKey) {
  struct Case {
    std::string from, to, key, says;
  };
  const std::vector<Case> cases{
      {"      decoupled: 6.0", "      decoupled: 0.5", "controller.design.integral_ratio.decoupled", "at least 1"},
      {"      pid: 40.0", "      pid: -1", "controller.design.integral_ratio.pid", ""},
      {"    integral_ratio:\n      pid: 40.0\n      feedforward: 40.0\n      decoupled: 6.0",
       "    integral_ratio: 40.0", "controller.design.integral_ratio", ""},
      {"  command_delay: 1.5 ", "  command_delay: 11 ", "controller.command_delay", ""},
      {"  command_delay: 1.5 ", "  command_delay: .nan ", "controller.command_delay", ""},
      {"  velocity_estimate: matched ", "  velocity_estimate: lagged  ", "controller.velocity_estimate", "matched"},
      // 9 periods of delay leave no PD meeting 60 Hz with 50 deg: refused at the design.
      {"  command_delay: 1.5 ", "  command_delay: 9   ", "controller.design", "lower the crossover"},
  };
  for (const Case& c : cases) {
    std::string t = palida_text();
    const auto at = t.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    const int line = 1 + static_cast<int>(std::count(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
    t.replace(at, c.from.size(), c.to);
    try {
      (void)parse_system_config(t, "palida.yaml");
      ADD_FAILURE() << c.to << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), c.key) << e.what();
      EXPECT_EQ(e.file(), "palida.yaml");
      if (c.key != "controller.design") {  // the design's own line, above the changed key
        EXPECT_GE(e.line(), line) << e.what();
        EXPECT_LE(e.line(), line + 1) << e.what();  // the key's line, or its value's on the next
      }
      EXPECT_NE(std::string(e.what()).find(c.says), std::string::npos) << e.what();
    }
  }
}

// controller.friction_estimate.coulomb / viscous: one number for every drive, or a list of six
// (per drive, as identification gives them); anything else is refused naming file, line, key.
TEST(ControllerConfig, TheFrictionEstimateIsOneNumberOrOnePerDrive) {
  const std::string c_line = "    coulomb: 15.0 ", v_line = "    viscous: 40.0 ";
  const auto with = [&](const std::string& from, const std::string& to, int* line = nullptr) {
    std::string t = palida_text();
    // The controller's keys, not machine.drives.friction's of the same names.
    const auto at = t.find(from, t.find("  friction_estimate:"));
    EXPECT_NE(at, std::string::npos) << from;
    if (line) *line = 1 + static_cast<int>(std::count(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
    return t.replace(at, from.size(), to);
  };
  const SystemConfig one = parse_system_config(palida_text(), "palida.yaml");
  EXPECT_EQ(one.controller.gains.friction_coulomb, (std::array<double, 6>{15, 15, 15, 15, 15, 15}));
  EXPECT_EQ(one.controller.gains.friction_viscous, (std::array<double, 6>{40, 40, 40, 40, 40, 40}));
  std::string t6 = with(c_line, "    coulomb: [11, 12, 13, 14, 15, 16] ");
  t6.replace(t6.find(v_line, t6.find("  friction_estimate:")), v_line.size(), "    viscous: [41, 42, 43, 44, 45, 46] ");
  const SystemConfig six = parse_system_config(t6, "palida.yaml");
  EXPECT_EQ(six.controller.gains.friction_coulomb, (std::array<double, 6>{11, 12, 13, 14, 15, 16}));
  EXPECT_EQ(six.controller.gains.friction_viscous, (std::array<double, 6>{41, 42, 43, 44, 45, 46}));

  struct Case {
    std::string to, key, says;
  };
  const std::vector<Case> cases{
      {"    coulomb: -1  ", "controller.friction_estimate.coulomb", "must be in [0, 10000] N"},
      {"    coulomb: [1, 2, 3, 4, 5] ", "controller.friction_estimate.coulomb", "a list of 6 numbers"},
      {"    coulomb: [1, 2, -3, 4, 5, 6] ", "controller.friction_estimate.coulomb[2]", "must be in [0, 10000] N"},
      {"    coulomb: many ", "controller.friction_estimate.coulomb", "a number in N (every drive) or a list of 6"},
  };
  for (const Case& c : cases) {
    int line = 0;
    const std::string t = with(c_line, c.to, &line);
    try {
      (void)parse_system_config(t, "palida.yaml");
      ADD_FAILURE() << c.to << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.file(), "palida.yaml");
      EXPECT_EQ(e.key(), c.key) << e.what();
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.says), std::string::npos) << e.what();
    }
  }
}
