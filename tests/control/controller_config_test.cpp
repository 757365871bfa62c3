// The `controller:` section as read from the project's own config file: gains that would
// make a drive loop unstable are refused where they stand; which keys a reload applies.
#include "pkmd/control/controller_config.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "pkmd/model/config_error.hpp"
#include "pkmd/model/yaml_reader.hpp"
#include "pkmd/system/system_config.hpp"

using namespace pkmd;

namespace {

const std::string& palida_text() {
  static const std::string t = yaml::read_text_file(PKMD_SOURCE_DIR "/config/palida.yaml");
  return t;
}

// The config with the decoupled gains' line replaced; *line gets its 1-based number.
std::string with_decoupled(double kp, double kd, int* line) {
  std::string t = palida_text();
  const std::string from = "    decoupled:   {kp: 22895.9, kd: 222.349}";
  const auto at = t.find(from);
  EXPECT_NE(at, std::string::npos);
  *line = 1 + static_cast<int>(std::count(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
  char b[96];
  std::snprintf(b, sizeof b, "    decoupled:   {kp: %.1f, kd: %.3f}", kp, kd);
  return t.replace(at, from.size(), b);
}

}  // namespace

TEST(ControllerConfig, TheDesignRulesGainsAndSofterOnesAreAccepted) {
  int line = 0;
  EXPECT_NO_THROW((void)parse_system_config(with_decoupled(22895.9, 222.349, &line), "palida.yaml"));
  EXPECT_NO_THROW((void)parse_system_config(with_decoupled(0.5 * 22895.9, 0.5 * 222.349, &line), "palida.yaml"));
}

// The reviewer's example: kp 9e9 enabled on the loopback plant tripped the velocity limit
// after 18 ms with the platform 90 mm off. Now it never reaches the loop. 30x the design's
// kp (beyond its 14 dB gain margin) is refused too, and the message says where and why.
TEST(ControllerConfig, GainsThatMakeTheLoopUnstableAreRefusedWithFileLineAndKey) {
  for (double kp : {9e9, 30 * 22895.9}) {
    int line = 0;
    const std::string text = with_decoupled(kp, 222.349, &line);
    try {
      (void)parse_system_config(text, "palida.yaml");
      ADD_FAILURE() << "kp " << kp << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.file(), "palida.yaml");
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_EQ(e.key(), "controller.gains.decoupled") << e.what();
      const std::string what = e.what();
      EXPECT_NE(what.find("unstable"), std::string::npos) << what;
      EXPECT_NE(what.find("kp 22895.9, kd 222.349"), std::string::npos) << what;  // the rule's gains
    }
  }
}

TEST(ControllerConfig, ReloadAppliesTheGainKeysOnly) {
  for (const char* k :
       {"controller.gains", "controller.gains.pid.kp", "controller.nominal_inertia", "controller.velocity_filter_hz",
        "controller.integral_limit", "controller.friction_estimate.coulomb", "controller.design.bandwidth_hz"}) {
    EXPECT_TRUE(reloadable_key(k)) << k;
  }
  for (const char* k : {"controller.mode", "controller.limits.following_error", "controller.gainsx", "controller",
                        "machine.bodies.slider.mass", "control.rate_hz", "can", "gains"}) {
    EXPECT_FALSE(reloadable_key(k)) << k;
  }
}
