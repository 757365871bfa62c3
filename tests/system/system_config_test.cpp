// SPDX-License-Identifier: Apache-2.0
#include "pkmd/system/system_config.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include <functional>
#include <string>
#include <vector>

#include "pkmd/model/yaml_diff.hpp"
#include "pkmd/model/yaml_reader.hpp"

namespace pkmd {
namespace {

const std::string kFile = "palida.yaml";

const std::string& palida() {
  static const std::string text = yaml::read_text_file(PKMD_SOURCE_DIR "/config/palida.yaml");
  return text;
}

std::string edit(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos) throw std::runtime_error("no '" + from + "' in the config");
  return text.replace(at, from.size(), to);
}

// config/palida.yaml without its can.drives (the default layout then, family A's objects).
std::string palida_without_drives() {
  const std::string t = palida();
  const auto at = t.find("  # The drives take the CiA 402");
  if (at == std::string::npos || t.find("\n  drives:\n") == std::string::npos)
    throw std::runtime_error("config/palida.yaml's can.drives moved");
  return t.substr(0, at);
}

// Its drives on family A (current in mA through 0x2071) instead of B.
std::string palida_on_family_a() {
  std::string t = palida();
  const std::string b =
      "eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, rated_current: 2.5, "
      "identity: {product_code: 0x403}}";
  for (std::size_t at; (at = t.find(b)) != std::string::npos;)
    t.replace(at, b.size(), "eds: builtin:pkmd-emulated-drive.eds}");
  return t;
}

ConfigError rejected(const std::string& text) {
  try {
    (void)parse_system_config(text, kFile);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted";
  return ConfigError("", -1, "", "none");
}

TEST(SystemConfig, TheDefaultFileLoads) {
  const SystemConfig c = parse_system_config(palida(), kFile);
  EXPECT_EQ(c.can.buses.size(), 3u);
  EXPECT_EQ(c.can.buses[0].spec, "loopback:can0");
}

// Without can: pkmd used to run the emulated drives and plant in-process, silently; a file
// meant for the machine must say which buses it means, loopback ones included.
TEST(SystemConfig, TheCanSectionIsRequired) {
  const std::string text = palida().substr(0, palida().find("\ncan:\n") + 1);
  const ConfigError e = rejected(text);
  EXPECT_EQ(e.key(), "can");
  EXPECT_NE(e.detail().find("missing"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("loopback:"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("socketcan:"), std::string::npos) << e.what();
}

// One count per cycle reads as resolution x rate of strut speed: 5e-4 m at 2 kHz is 1 m/s of
// noise on the velocity estimate, and the benchmark then faulted on the 1.5 m/s limit.
// One drive per strut: five drives used to pass --check and start, then fault forward
// kinematics at the first enable. Six given explicitly load.
TEST(SystemConfig, ADriveForEveryStrutNoMoreNoFewer) {
  const auto with = [](int n) {
    std::string t = palida_without_drives() + "  drives:\n";
    for (int j = 0; j < n; ++j)
      t += "    - {node_id: " + std::to_string(j + 1) + ", bus: can" + std::to_string(std::min(j / 2, 2)) + "}\n";
    return t;
  };
  for (int n : {1, 5, 7}) {
    const ConfigError e = rejected(with(n));
    EXPECT_EQ(e.key(), "can.drives") << e.what();
    EXPECT_NE(std::string(e.what()).find("6 struts, one drive each; got " + std::to_string(n)), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(parse_system_config(with(6), kFile).can.drives.size(), 6u);
}

TEST(SystemConfig, AnEncoderTooCoarseForTheVelocityLimitIsRefused) {
  const std::string from = "encoder_resolution: 1.0e-6 ";
  for (const char* r : {"5.0e-4", "1.0e-3", "1.0e-4"}) {
    SCOPED_TRACE(r);
    const ConfigError e = rejected(edit(palida(), from, std::string("encoder_resolution: ") + r + " "));
    EXPECT_EQ(e.key(), "machine.drives.encoder_resolution");
    EXPECT_GT(e.line(), 0);
    EXPECT_NE(e.detail().find("controller.limits.strut_velocity"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW((void)parse_system_config(edit(palida(), from, "encoder_resolution: 5.0e-5 "), kFile));
}

// The drives take their current as INTEGER16: in mA (family A) a peak current beyond it would
// be clipped at 32.767 A by the conversion, below what the controller plans with.
TEST(SystemConfig, ACurrentLimitTheDrivesCannotBeCommandedIsRefused) {
  const std::string a = palida_on_family_a();
  const ConfigError e = rejected(edit(a, "current_limit: 25.0 ", "current_limit: 40.0 "));
  EXPECT_EQ(e.key(), "machine.drives.current_limit");
  EXPECT_GT(e.line(), 0);
  EXPECT_NE(e.detail().find("drive 1"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("32.767 A"), std::string::npos) << e.what();
  EXPECT_NO_THROW((void)parse_system_config(edit(a, "current_limit: 25.0 ", "current_limit: 32.0 "), kFile));
}

// Family B takes it in per mille of its 2.5 A: INTEGER16 reaches 81.9 A, but its limit objects
// 0x6073/0x6072 take at most 30000 per mille (75 A, the EDS's HighLimit): a peak current above
// is refused at load, naming the drive and the object, before any drive is touched, at the key
// to change.
TEST(SystemConfig, APeakCurrentAboveTheDrivesLimitObjectsIsRefused) {
  const ConfigError e = rejected(edit(palida(), "current_limit: 25.0 ", "current_limit: 80.0 "));
  EXPECT_EQ(e.key(), "machine.drives.current_limit") << e.what();
  EXPECT_GT(e.line(), 0);
  EXPECT_NE(e.detail().find("can.drives[0] (node 1)"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("0x6073"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("32000 per mille"), std::string::npos) << e.what();
  EXPECT_NO_THROW((void)parse_system_config(edit(palida(), "current_limit: 25.0 ", "current_limit: 75.0 "), kFile));
}

// The 1-based line of config/palida.yaml on which `needle` stands (not a number copied from the
// file: a comment added above moves it).
int palida_line_of(const std::string& needle) {
  const std::string text = palida();
  const auto at = text.find(needle);
  EXPECT_NE(at, std::string::npos) << needle;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
}

// What commissioning writes, at load and at its key's line: a rated current above family B's
// 0x6075 HighLimit (100000 mA) passed, then start-up exited 69 on the drive's SDO abort.
TEST(SystemConfig, ARatedCurrentOutsideTheEdsLimitsIsRefusedAtItsKey) {
  const std::string drive1 = "node_id: 1, bus: can0, eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, ";
  for (const char* amps : {"100.5", "1000.0"}) {
    SCOPED_TRACE(amps);
    const ConfigError e =
        rejected(edit(palida(), drive1 + "rated_current: 2.5", drive1 + "rated_current: " + std::string(amps)));
    EXPECT_EQ(e.key(), "can.drives[0].rated_current") << e.what();
    EXPECT_EQ(e.line(), palida_line_of(drive1 + "rated_current: 2.5")) << e.what();  // the drive's line
    EXPECT_NE(e.detail().find("0x6075:00"), std::string::npos) << e.what();
    EXPECT_NE(e.detail().find("above its HighLimit 100000 "), std::string::npos) << e.what();
    EXPECT_NE(e.detail().find("pkmd-emulated-drive-b.eds (built in) line 893"), std::string::npos) << e.what();
  }
}

// The identity start-up checks, against the loopback drive's EDS: both values named.
TEST(SystemConfig, AnIdentityTheEmulatedDriveContradictsIsRefused) {
  const ConfigError e = rejected(edit(palida(), "identity: {product_code: 0x403}", "identity: {product_code: 0x402}"));
  EXPECT_EQ(e.key(), "can.drives[0].identity.product_code") << e.what();
  EXPECT_EQ(e.line(), palida_line_of("identity: {product_code: 0x403}")) << e.what();
  EXPECT_NE(e.detail().find("0x00000402"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("DefaultValue is 0x00000403"), std::string::npos) << e.what();
  // The drive without identity: expects family A's product code, which family B's EDS is not.
  const ConfigError d = rejected(edit(palida(), ", identity: {product_code: 0x403}}", "}"));
  EXPECT_EQ(d.key(), "can.drives[0].identity.product_code") << d.what();
  EXPECT_GT(d.line(), 0) << d.what();
}

// An enable takes up to four statusword changes, each no sooner than the status TPDO's inhibit
// time (10 ms) after the last: 0.02 s faulted every enable. Twice the walk (88 ms) at least.
TEST(SystemConfig, AnEnableTimeoutShorterThanAnEnableTakesIsRefusedSayingWhy) {
  const std::string from = "enable_timeout: 2.0 ";
  for (const char* t : {"0.04", "0.02", "0.01", "0.005", "0.001"}) {
    SCOPED_TRACE(t);
    const ConfigError e = rejected(edit(palida(), from, std::string("enable_timeout: ") + t + " "));
    EXPECT_EQ(e.key(), "supervision.enable_timeout") << e.what();
    EXPECT_EQ(e.line(), palida_line_of(from)) << e.what();
    EXPECT_NE(e.detail().find("4 statusword changes"), std::string::npos) << e.what();
    EXPECT_NE(e.detail().find("status_inhibit_100us: 100"), std::string::npos) << e.what();
    EXPECT_NE(e.detail().find("at least 0.088 s"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW((void)parse_system_config(edit(palida(), from, "enable_timeout: 0.088 "), kFile));
  // The bound follows the inhibit time: with 1 ms of it, 4 x (1 ms + 2 cycles) x 2 = 16 ms.
  std::string fast = palida();
  for (std::size_t at; (at = fast.find("identity: {product_code: 0x403}}")) != std::string::npos;)
    fast.replace(at, 32, "identity: {product_code: 0x403}, status_inhibit_100us: 10}");
  EXPECT_NO_THROW((void)parse_system_config(edit(fast, from, "enable_timeout: 0.016 "), kFile));
  EXPECT_NE(rejected(edit(fast, from, "enable_timeout: 0.015 ")).detail().find("at least 0.016 s"), std::string::npos);
}

// A bus on socketcan among loopback ones: refused at load (start-up exits 78, which systemd
// does not restart; found when the buses were opened it was 69), naming every bus.
TEST(SystemConfig, BusesThatMixLoopbackAndSocketcanAreRefusedAtLoad) {
  const ConfigError e = rejected(edit(palida(), "spec: \"loopback:can0\"", "spec: \"socketcan:nope0\""));
  EXPECT_EQ(e.key(), "can.buses[0].spec") << e.what();
  EXPECT_EQ(e.line(), palida_line_of("spec: \"loopback:can0\"")) << e.what();
  EXPECT_NE(e.detail().find("'can0' (socketcan:nope0) is socketcan, 'can1' (loopback:can1) and 'can2' "
                            "(loopback:can2) are loopback"),
            std::string::npos)
      << e.what();
  std::string real = palida();
  for (const char* b : {"can0", "can1", "can2"})
    real = edit(real, std::string("spec: \"loopback:") + b + "\"", std::string("spec: \"socketcan:") + b + "\"");
  EXPECT_NO_THROW((void)parse_system_config(real, kFile));
  const ConfigError one = rejected(edit(real, "spec: \"socketcan:can2\"", "spec: \"loopback:can2\""));
  EXPECT_EQ(one.key(), "can.buses[2].spec") << one.what();
  EXPECT_NE(one.detail().find("'can2' (loopback:can2) is loopback"), std::string::npos) << one.what();
}

// Every number of the file, one at a time, made absurdly large or small: each is refused on
// load, naming its own key (a platform of 1e300 kg used to pass).
TEST(SystemConfig, EveryNumberHasABoundedRange) {
  const YAML::Node doc = YAML::Load(palida());
  struct Number {
    std::string path;  // the dotted key the error must name (list indices dropped)
    std::size_t pos, size;
  };
  std::vector<Number> numbers;
  std::function<void(const YAML::Node&, const std::string&)> walk = [&](const YAML::Node& n, const std::string& key) {
    if (n.IsMap()) {
      for (const auto& kv : n) walk(kv.second, key.empty() ? kv.first.Scalar() : key + "." + kv.first.Scalar());
    } else if (n.IsSequence()) {
      std::size_t i = 0;
      for (const auto& item : n) walk(item, item.IsMap() ? key + "[" + std::to_string(i++) + "]" : key);
    } else if (n.IsScalar() && yaml::number_value(n)) {
      numbers.push_back({key, static_cast<std::size_t>(n.Mark().pos), n.Scalar().size()});
    }
  };
  walk(doc, "");
  ASSERT_GT(numbers.size(), 100u);
  for (const Number& n : numbers) {
    // The home pose's own range check is config.cpp's (angles of 1e300 are finite).
    if (n.path == "machine.geometry.home_pose") continue;
    for (const char* huge : {"1.0e300", "-1.0e300"}) {
      SCOPED_TRACE(n.path + " = " + huge);
      std::string text = palida();
      text.replace(n.pos, n.size, huge);
      try {
        (void)parse_system_config(text, kFile);
        ADD_FAILURE() << "accepted";
      } catch (const ConfigError& e) {
        EXPECT_EQ(e.key().rfind(n.path, 0), 0u) << e.what();
      }
    }
  }
}

// Loading checks the constant-gain modes on the modal inertias along the benchmark motion, at
// a bounded number of instants. A valid benchmark speed of 1e-300 m/s makes a motion that
// lasts for ever: before, sampling it every 10 ms never ended (and 1 mm/s took a second per
// load). The file loads; its gains are checked on what the motion can be sampled at.
TEST(SystemConfig, AnEndlessBenchmarkMotionStillLoads) {
  for (const char* speed : {"1.0e-300", "1.0e-3"}) {
    const std::string text = edit(palida(), "    speed: 1.0 ", std::string("    speed: ") + speed + " ");
    EXPECT_NO_THROW((void)parse_system_config(text, kFile)) << speed;
  }
}

// Gains stable at nominal_inertia but not on the heaviest coupled mode of the benchmark are
// refused at their line: feedforward with the decoupled mode's integral corner (ratio 6) has
// -29 deg of phase margin there, and ran into a following-error fault 0.68 s into the
// benchmark.
TEST(SystemConfig, FeedforwardGainsUnstableOnTheHeaviestCoupledModeAreRefused) {
  const std::string from = "    feedforward: {kp: 38470.4, ki: 362575.1, kd: 353.652}";
  const std::string text = edit(edit(palida(), from, "    feedforward: {kp: 37703.3, ki: 2368966.4, kd: 368.020}"),
                                "      feedforward: 40.0", "      feedforward: 6.0");
  const ConfigError e = rejected(text);
  EXPECT_EQ(e.key(), "controller.gains.feedforward") << e.what();
  EXPECT_NE(std::string(e.what()).find("heaviest coupled mode"), std::string::npos) << e.what();
  const auto at = palida().find(from);
  EXPECT_EQ(e.line(), 1 + static_cast<int>(
                              std::count(palida().begin(), palida().begin() + static_cast<std::ptrdiff_t>(at), '\n')));
}

}  // namespace
}  // namespace pkmd

namespace pkmd {
namespace {

// ---- overlay (pkm-identify's identified.yaml over the config) ----

struct Overlaid {
  SystemConfig cfg;
  YAML::Node merged;
};
Overlaid overlaid(const std::string& overlay_text, const std::string& config_text = palida()) {
  Overlaid o;
  o.cfg = read_system_config(config_text, kFile, overlay_text, "id.yaml", &o.merged);
  return o;
}
ConfigError overlay_rejected(const std::string& overlay_text, const std::string& config_text = palida()) {
  try {
    (void)overlaid(overlay_text, config_text);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted";
  return ConfigError("", -1, "", "none");
}

TEST(SystemConfigOverlay, ItsBodiesAndFrictionReplaceTheConfigsTheRestStays) {
  const SystemConfig plain = parse_system_config(palida(), kFile);
  const Overlaid o = overlaid(
      "identified: {from_recording: rec.csv}\n"
      "machine:\n  bodies:\n    platform:\n      mass: 14.5\n    slider:\n      com_from_platform_joint: 0.3\n"
      "controller:\n  friction_estimate:\n    viscous: 55.0\n");
  EXPECT_DOUBLE_EQ(o.cfg.base.machine.platform.mass, 14.5);
  EXPECT_DOUBLE_EQ(o.cfg.base.machine.slider.com_from_platform_joint, 0.3);
  EXPECT_DOUBLE_EQ(o.cfg.base.machine.slider.mass, plain.base.machine.slider.mass);  // not in the overlay
  EXPECT_EQ(o.cfg.base.machine.platform.com, plain.base.machine.platform.com);
  // The plant stays the config's own machine: identification changes the controller, not the machine.
  EXPECT_DOUBLE_EQ(o.cfg.plant_nominal.platform.mass, plain.base.machine.platform.mass);
  EXPECT_EQ(o.cfg.overlay, "id.yaml");
  EXPECT_DOUBLE_EQ(o.merged["machine"]["bodies"]["platform"]["mass"].as<double>(), 14.5);
  EXPECT_EQ(o.cfg.controller.gains.friction_velocity, plain.controller.gains.friction_velocity);
  EXPECT_NE(yaml::changed_keys(yaml::parse_text(palida(), kFile), o.merged).size(), 0u);
}

TEST(SystemConfigOverlay, AKeyOutsideBodiesAndFrictionIsRefusedNamingTheOverlay) {
  for (const char* text : {"machine:\n  gravity: [0, 0, -9.7]\n", "controller:\n  gains:\n    pid: {kp: 1}\n",
                           "\nmachine:\n  bodies: 3\n"}) {
    const ConfigError e = overlay_rejected(text);
    EXPECT_EQ(e.file(), "id.yaml") << text;
    EXPECT_EQ(e.line(), 2 + (text[0] == '\n')) << text << e.what();
  }
  EXPECT_EQ(overlay_rejected("can: {}\n").line(), 1);
}

TEST(SystemConfigOverlay, ABadValueInTheOverlayNamesTheOverlaysFileLineAndKey) {
  const ConfigError e = overlay_rejected("# identified\nmachine:\n  bodies:\n    platform:\n      mass: -1\n");
  EXPECT_EQ(e.file(), "id.yaml");
  EXPECT_EQ(e.line(), 5);
  EXPECT_EQ(e.key(), "machine.bodies.platform.mass");
  const ConfigError typo = overlay_rejected("machine:\n  bodies:\n    slider:\n      mas: 2.0\n");
  EXPECT_EQ(typo.file(), "id.yaml");
  EXPECT_EQ(typo.key(), "machine.bodies.slider.mas");
  // The config's own errors still name the config.
  const ConfigError own = overlay_rejected("machine:\n  bodies:\n    platform:\n      mass: 13\n",
                                           edit(palida(), "rate_hz: 2000", "rate_hz: 1"));
  EXPECT_EQ(own.file(), kFile);
}

// An overlay that sets nothing (empty, comments only, provenance only: an identified.yaml cut
// short by a full disk) is refused: it would leave the config's values in effect under its name.
TEST(SystemConfigOverlay, AnOverlayThatSetsNothingIsRefused) {
  for (const char* text :
       {"", "# identified\n", "identified: {from_recording: rec.csv}\n", "machine: {}\n", "machine:\n  bodies: {}\n"}) {
    const ConfigError e = overlay_rejected(text);
    EXPECT_EQ(e.file(), "id.yaml") << text;
    EXPECT_NE(std::string(e.what()).find("sets no value"), std::string::npos) << e.what();
  }
  EXPECT_EQ(overlay_rejected("[1, 2]\n").file(), "id.yaml");
}

// Found by attacking it: an overlay with the platform's centre of gravity metres off passed the
// load and faulted the machine while it held home (reload, or the next enable); pkmd --check
// refused it (its motion check). The machine must hold itself at home within the motion's force.
TEST(SystemConfigOverlay, BodiesTheMachineCannotHoldAtHomeAreRefused) {
  for (const char* com : {"[10, 10, 10]", "[9, 9, 9]", "[10, 10, 0]", "[-10, -10, -10]"}) {
    const ConfigError e = overlay_rejected(std::string("machine:\n  bodies:\n    platform:\n      com: ") + com + "\n");
    EXPECT_EQ(e.file(), "id.yaml") << com << ": " << e.what();
    EXPECT_EQ(e.line(), 4) << com;
    EXPECT_NE(std::string(e.what()).find("cannot hold itself at home"), std::string::npos) << com << ": " << e.what();
  }
  // 1.5 m off: the machine holds itself, but the gains are unstable on its modal inertias; the
  // overlay's bodies are named as the cause, and the figures read (no 60-digit loop gain).
  const ConfigError gains = overlay_rejected("machine:\n  bodies:\n    platform:\n      com: [1.5, 0, 0]\n");
  EXPECT_EQ(gains.file(), "id.yaml") << gains.what();
  EXPECT_EQ(gains.line(), 4) << gains.what();
  EXPECT_NE(std::string(gains.what()).find("controller.gains.pid"), std::string::npos) << gains.what();
  EXPECT_LT(std::string(gains.what()).size(), 600u) << gains.what();
  // A plausible change loads (the payload's few millimetres).
  EXPECT_NO_THROW(overlaid("machine:\n  bodies:\n    platform:\n      com: [0.004, 0, 0.04]\n"));
  // The config's own bodies too (a typo in the file itself).
  const ConfigError own = rejected(edit(palida(), "      com: [0.0, 0.0, 0.04]", "      com: [9.0, 9.0, 0.04]"));
  EXPECT_EQ(own.key(), "machine.bodies");
}

// Found by attacking it: a complex key aborted pkmd (a yaml-cpp exception naming nothing), and a
// duplicated key was taken silently (last wins) where the config refuses one.
TEST(SystemConfigOverlay, ComplexAndDuplicateKeysAreRefusedNamingTheOverlaysLine) {
  const ConfigError complex = overlay_rejected("? [a, b]\n: 1\n");
  EXPECT_EQ(complex.file(), "id.yaml");
  EXPECT_EQ(complex.line(), 1);
  EXPECT_NE(std::string(complex.what()).find("plain name"), std::string::npos) << complex.what();
  const ConfigError nested = overlay_rejected("machine:\n  bodies:\n    ? {x: 1}\n    : 2\n");
  EXPECT_EQ(nested.line(), 3) << nested.what();
  const ConfigError dup = overlay_rejected("machine:\n  bodies:\n    platform:\n      mass: 12.0\n      mass: 40\n");
  EXPECT_EQ(dup.file(), "id.yaml");
  EXPECT_EQ(dup.line(), 5);
  EXPECT_EQ(dup.key(), "machine.bodies.platform.mass");
  EXPECT_NE(std::string(dup.what()).find("first on line 4"), std::string::npos) << dup.what();
}

}  // namespace
}  // namespace pkmd
