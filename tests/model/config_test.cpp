// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/config.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "pkmd/exit_codes.hpp"
#include "temp_dir.hpp"

namespace pkmd {
namespace {

const std::string kConfigPath = std::string(PKMD_SOURCE_DIR) + "/config/palida.yaml";
const std::string kBadName = "bad.yaml";

const std::string& good_text() {
  static const std::string text = [] {
    std::ifstream in(kConfigPath);
    std::ostringstream content;
    content << in.rdbuf();
    // The model floor's part of the file: machine and control. The sections of the floors
    // above (controller, plant, ...) repeat key names such as `slider:` and would make the
    // one-place edits below ambiguous; they have their own tests.
    const std::string full = content.str();
    return full.substr(0, full.find("\ncontroller:") + 1);
  }();
  return text;
}

// Each bad file differs from the good one in exactly one place: `from` must occur once.
std::string edit(const std::string& text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  if (pos == std::string::npos || text.find(from, pos + 1) != std::string::npos) {
    ADD_FAILURE() << "'" << from << "' does not occur exactly once in the text";
    return text;
  }
  std::string out = text;
  out.replace(pos, from.size(), to);
  return out;
}

// The text without the one line that contains needle.
std::string remove_line(const std::string& text, const std::string& needle) {
  const auto pos = text.find(needle);
  if (pos == std::string::npos || text.find(needle, pos + 1) != std::string::npos) {
    ADD_FAILURE() << "'" << needle << "' does not occur exactly once in the text";
    return text;
  }
  const auto begin = text.rfind('\n', pos) + 1;  // npos + 1 == 0 on the first line
  const auto end = text.find('\n', pos);
  return text.substr(0, begin) + (end == std::string::npos ? "" : text.substr(end + 1));
}

// 1-based line of the one occurrence of needle: the tests never hard-code line numbers,
// so that comments in palida.yaml can change freely.
int line_of(const std::string& text, const std::string& needle) {
  const auto pos = text.find(needle);
  if (pos == std::string::npos || text.find(needle, pos + 1) != std::string::npos) {
    ADD_FAILURE() << "'" << needle << "' does not occur exactly once in the text";
    return -1;
  }
  int line = 1;
  for (std::size_t i = 0; i < pos; ++i) line += text[i] == '\n' ? 1 : 0;
  return line;
}

ConfigError rejected(const std::string& text) {
  try {
    (void)parse_config(text, kBadName);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "the file was accepted";
  return ConfigError("", -1, "", "accepted");
}

// One rejection: file, line, dotted key, and words of the message that say what is wrong.
void expect_rejected(const std::string& text, const std::string& key, int line,
                     std::initializer_list<std::string> words) {
  const ConfigError e = rejected(text);
  EXPECT_EQ(e.file(), kBadName);
  EXPECT_EQ(e.key(), key);
  EXPECT_EQ(e.line(), line);
  for (const std::string& w : words)
    EXPECT_NE(e.detail().find(w), std::string::npos) << "'" << w << "' not in: " << e.what();
}

void expect_near(const Vec3& a, const Vec3& b, const std::string& what) {
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), 1e-12) << what << ": " << a.transpose() << " vs " << b.transpose();
}

TEST(Config, DefaultFileIsTheDefaultMachine) {
  const Config c = load_config(kConfigPath);
  const Machine d = default_machine();
  const Machine& m = c.machine;
  EXPECT_EQ(c.source, kConfigPath);
  for (int j = 0; j < kNumStruts; ++j) {
    const std::string s = "strut " + std::to_string(j);
    expect_near(m.base_joints[j], d.base_joints[j], "base_joints, " + s);
    expect_near(m.platform_joints[j], d.platform_joints[j], "platform_joints, " + s);
    expect_near(m.first_axes[j], d.first_axes[j], "first_axes, " + s);
  }
  EXPECT_LE((m.home_pose - d.home_pose).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(m.stroke_min, d.stroke_min, 1e-12);
  EXPECT_NEAR(m.stroke_max, d.stroke_max, 1e-12);
  expect_near(m.gravity, d.gravity, "gravity");

  EXPECT_NEAR(m.platform.mass, d.platform.mass, 1e-12);
  expect_near(m.platform.com, d.platform.com, "platform.com");
  expect_near(m.platform.inertia, d.platform.inertia, "platform.inertia");
  expect_near(m.platform.products, d.platform.products, "platform.inertia_products");
  EXPECT_NEAR(m.ring.mass, d.ring.mass, 1e-12);
  expect_near(m.ring.inertia, d.ring.inertia, "ring.inertia");
  EXPECT_NEAR(m.stator.mass, d.stator.mass, 1e-12);
  EXPECT_NEAR(m.stator.com_from_base_joint, d.stator.com_from_base_joint, 1e-12);
  expect_near(m.stator.inertia, d.stator.inertia, "stator.inertia");
  EXPECT_NEAR(m.slider.mass, d.slider.mass, 1e-12);
  EXPECT_NEAR(m.slider.com_from_platform_joint, d.slider.com_from_platform_joint, 1e-12);
  expect_near(m.slider.inertia, d.slider.inertia, "slider.inertia");

  EXPECT_NEAR(m.drives.force_constant, d.drives.force_constant, 1e-12);
  EXPECT_NEAR(m.drives.current_limit, d.drives.current_limit, 1e-12);
  EXPECT_NEAR(m.drives.encoder_resolution, d.drives.encoder_resolution, 1e-12);
  EXPECT_NEAR(m.drives.friction.coulomb, d.drives.friction.coulomb, 1e-12);
  EXPECT_NEAR(m.drives.friction.viscous, d.drives.friction.viscous, 1e-12);

  EXPECT_NEAR(m.min_cardan_sigma, d.min_cardan_sigma, 1e-12);
  EXPECT_NEAR(m.min_jacobian_rcond, d.min_jacobian_rcond, 1e-12);
  EXPECT_EQ(c.control.rate_hz, 2000.0);
}

TEST(Config, AxesAreNormalisedOnLoad) {
  // |n| = 1.0004: inside the tolerance, so accepted, and stored as a unit vector.
  const std::string text = edit(good_text(), "[0.082476662, -0.996592996, 0.0]", "[0.0825, -0.9970, 0.0]");
  const Config c = parse_config(text, kBadName);
  EXPECT_NEAR(c.machine.first_axes[0].norm(), 1.0, 1e-15);
  expect_near(c.machine.first_axes[0], Vec3(0.0825, -0.9970, 0.0).normalized(), "first_axes[0]");
}

TEST(Config, ParseConfigNamesTheSource) { EXPECT_EQ(parse_config(good_text(), "reload").source, "reload"); }

// --- one test per kind of bad file ----------------------------------------------------

TEST(ConfigRejects, MissingKey) {
  const std::string text = remove_line(good_text(), "mass: 2.5 ");
  // No line holds a missing key: the error points at its section, where it belongs.
  expect_rejected(text, "machine.bodies.slider.mass", line_of(text, "    slider:"), {"missing", "number in kg"});
}

TEST(ConfigRejects, MissingSection) {
  const std::string text = edit(good_text(), "control:\n  rate_hz: 2000", "");
  // A missing top-level section has no line: 0, "unknown".
  expect_rejected(text, "control", 0, {"missing"});
}

TEST(ConfigRejects, StringWhereANumberBelongs) {
  const std::string text = edit(good_text(), "mass: 2.5 ", "mass: heavy ");
  expect_rejected(text, "machine.bodies.slider.mass", line_of(text, "mass: heavy"),
                  {"expected a number in kg", "\"heavy\""});
}

TEST(ConfigRejects, QuotedNumber) {
  // A quoted "2.5" is a string in YAML; reading it as a number would hide the mistake
  // of quoting the wrong thing.
  const std::string text = edit(good_text(), "mass: 2.5 ", "mass: \"2.5\" ");
  expect_rejected(text, "machine.bodies.slider.mass", line_of(text, "mass: \"2.5\""), {"quoted"});
}

TEST(ConfigRejects, NumberWithUnitSuffix) {
  const std::string text = edit(good_text(), "mass: 6.0 ", "mass: 6kg ");
  expect_rejected(text, "machine.bodies.stator.mass", line_of(text, "mass: 6kg"), {"number in kg"});
}

TEST(ConfigRejects, NonFiniteNumber) {
  const std::string text = edit(good_text(), "mass: 12.0 ", "mass: .inf ");
  expect_rejected(text, "machine.bodies.platform.mass", line_of(text, "mass: .inf"), {"number in kg"});
}

TEST(ConfigRejects, KeyWithoutValue) {
  const std::string text = edit(good_text(), "mass: 12.0 ", "mass: ");
  expect_rejected(text, "machine.bodies.platform.mass", line_of(text, "mass:  "), {"no value", "kg"});
}

TEST(ConfigRejects, ScalarWhereAListBelongs) {
  const std::string text = edit(good_text(), "gravity: [0.0, 0.0, -9.81]", "gravity: -9.81");
  expect_rejected(text, "machine.gravity", line_of(text, "gravity: -9.81"),
                  {"list of 3 numbers in m/s^2", "\"-9.81\""});
}

TEST(ConfigRejects, WrongPointLength) {
  const std::string text = edit(good_text(), "[-0.2052, 0.5638, 0.0]", "[-0.2052, 0.5638]");
  expect_rejected(text, "machine.geometry.base_joints[2]", line_of(text, "[-0.2052, 0.5638]"),
                  {"[x, y, z] in m", "2 entries"});
}

TEST(ConfigRejects, WrongNumberOfPoints) {
  const std::string text = remove_line(good_text(), "[0.0518, -0.1932, 0.0]");
  expect_rejected(text, "machine.geometry.platform_joints", line_of(text, "platform_joints:"),
                  {"6 points", "5 entries"});
}

TEST(ConfigRejects, StringInsideAPoint) {
  const std::string text = edit(good_text(), "[0.1414, 0.1414, 0.0]", "[0.1414, x, 0.0]");
  expect_rejected(text, "machine.geometry.platform_joints[1][1]", line_of(text, "[0.1414, x, 0.0]"),
                  {"number in m", "\"x\""});
}

TEST(ConfigRejects, SyntaxError) {
  const std::string text = edit(good_text(), "gravity: [0.0, 0.0, -9.81]", "gravity: [0.0, 0.0, -9.81]]");
  expect_rejected(text, "", line_of(text, "-9.81]]"), {"YAML syntax error"});
}

TEST(ConfigRejects, SecondDocument) {
  const std::string text = good_text() + "---\nmachine: {}\n";
  expect_rejected(text, "", line_of(text, "---\nmachine: {}"), {"second YAML document"});  // the "---" line
}

TEST(ConfigRejects, NegativeMass) {
  const std::string text = edit(good_text(), "mass: 6.0 ", "mass: -6.0 ");
  expect_rejected(text, "machine.bodies.stator.mass", line_of(text, "mass: -6.0"), {"in (0, 10000] kg", "-6 kg"});
}

TEST(ConfigRejects, ZeroInertiaEntry) {
  const std::string text = edit(good_text(), "[0.05, 0.05, 0.002]", "[0.05, 0.05, 0.0]");
  expect_rejected(text, "machine.bodies.slider.inertia[2]", line_of(text, "[0.05, 0.05, 0.0]"),
                  {"in (0, 10000] kg m^2"});
}

TEST(ConfigRejects, InertiaViolatesTriangleInequality) {
  const std::string text = edit(good_text(), "[0.20, 0.20, 0.36]", "[0.20, 0.20, 0.46]");
  expect_rejected(text, "machine.bodies.platform.inertia", line_of(text, "[0.20, 0.20, 0.46]"),
                  {"I_x + I_y >= I_z", "0.46"});
}

TEST(Config, InertiaProductsAreReadAndOptional) {
  const std::string text =
      edit(good_text(), "inertia_products: [0.0, 0.0, 0.0]", "inertia_products: [0.01, -0.02, 0.005]");
  expect_near(parse_config(text, kBadName).machine.platform.products, Vec3(0.01, -0.02, 0.005), "products");
  const std::string absent = remove_line(good_text(), "inertia_products:");
  expect_near(parse_config(absent, kBadName).machine.platform.products, Vec3::Zero(), "absent products");
}

// Products too large for the diagonal: the tensor [[0.2, 0.25], [0.25, 0.2]] has a moment -0.05.
TEST(ConfigRejects, InertiaProductsNotPositiveDefinite) {
  const std::string text = edit(good_text(), "inertia_products: [0.0, 0.0, 0.0]", "inertia_products: [0.25, 0.0, 0.0]");
  expect_rejected(text, "machine.bodies.platform.inertia_products", line_of(text, "inertia_products: [0.25"),
                  {"not positive definite", "principal moments"});
}

// The diagonal (0.2, 0.2, 0.36) is a rigid body's, but with Ixy = 0.19 the principal moments
// are 0.01, 0.36, 0.39: 0.01 + 0.36 < 0.39.
TEST(ConfigRejects, InertiaProductsBreakTheTriangleInequality) {
  const std::string text = edit(good_text(), "inertia_products: [0.0, 0.0, 0.0]", "inertia_products: [0.19, 0.0, 0.0]");
  expect_rejected(text, "machine.bodies.platform.inertia_products", line_of(text, "inertia_products: [0.19"),
                  {"I_1 + I_2 >= I_3", "0.39"});
}

TEST(ConfigRejects, InertiaProductsWrongLength) {
  const std::string text = edit(good_text(), "inertia_products: [0.0, 0.0, 0.0]", "inertia_products: [0.0, 0.0]");
  const ConfigError e = rejected(text);
  EXPECT_EQ(e.file(), kBadName);
  EXPECT_EQ(e.line(), line_of(text, "inertia_products: [0.0, 0.0]"));
  EXPECT_NE(e.key().find("machine.bodies.platform.inertia_products"), std::string::npos) << e.what();
}

TEST(ConfigRejects, NonUnitAxis) {
  const std::string text = edit(good_text(), "[0.904310476, 0.426875347, 0.0]", "[0.904310476, 0.5, 0.0]");
  expect_rejected(text, "machine.geometry.ujoint_first_axes[3]", line_of(text, "[0.904310476, 0.5, 0.0]"),
                  {"unit vector", "|n| = 1.03"});
}

TEST(ConfigRejects, CoincidentBaseJoints) {
  // Strut 4's line typed as a copy of strut 3's.
  const std::string text = edit(good_text(), "[-0.3857, -0.4596, 0.0]", "[-0.38570, 0.45960, 0.0]");
  expect_rejected(text, "machine.geometry.base_joints[4]", line_of(text, "[-0.38570, 0.45960, 0.0]"),
                  {"coincides with base_joints[3]", "0.001 m"});
}

TEST(ConfigRejects, CoincidentPlatformJoints) {
  // 0.2 mm apart: closer than any real pair of joints.
  const std::string text = edit(good_text(), "[0.1414, 0.1414, 0.0]", "[0.1416, -0.1414, 0.0]");
  expect_rejected(text, "machine.geometry.platform_joints[1]", line_of(text, "[0.1416, -0.1414, 0.0]"),
                  {"coincides with platform_joints[0]"});
}

TEST(ConfigRejects, StrutLimitsMinNotBelowMax) {
  const std::string text = edit(good_text(), "strut_length_limits: [0.70, 1.15]", "strut_length_limits: [1.15, 0.70]");
  expect_rejected(text, "machine.geometry.strut_length_limits", line_of(text, "strut_length_limits: [1.15"),
                  {"min < max", "[1.15, 0.7] m"});
}

TEST(ConfigRejects, StrutLimitsNotPositive) {
  const std::string text = edit(good_text(), "strut_length_limits: [0.70, 1.15]", "strut_length_limits: [0.0, 1.15]");
  expect_rejected(text, "machine.geometry.strut_length_limits[0]", line_of(text, "strut_length_limits: [0.0"),
                  {"in (0, 10] m"});
}

TEST(ConfigRejects, UnreachableHomePose) {
  const std::string text = edit(good_text(), "home_pose: [0.0, 0.0, 0.8,", "home_pose: [0.0, 0.0, 1.5,");
  expect_rejected(text, "machine.geometry.home_pose", line_of(text, "home_pose: [0.0, 0.0, 1.5,"),
                  {"not reachable", "outside strut_length_limits [0.7, 1.15] m"});
}

// A home pitched 85.9 deg is inside the strokes, but FK's cardan angles are defined only to
// kMaxPitch: refused at its line, naming the angle.
TEST(ConfigRejects, HomePosePitchedBeyondWhatForwardKinematicsResolves) {
  const std::string text =
      edit(good_text(), "home_pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]", "home_pose: [0.0, 0.0, 0.8, 0.0, -1.5, 0.0]");
  expect_rejected(text, "machine.geometry.home_pose", line_of(text, "home_pose: [0.0, 0.0, 0.8, 0.0, -1.5"),
                  {"pitch beta = -85.9437 deg (-1.5 rad)", "beyond the 80 deg"});
}

TEST(ConfigRejects, HomePoseWithSingularCardanJoint) {
  // Strut 0's first cardan axis laid along the strut as it stands at home.
  const Machine d = default_machine();
  const Vec3 u = (d.home_pose.head<3>() + d.platform_joints[0] - d.base_joints[0]).normalized();
  char axis[96];
  std::snprintf(axis, sizeof axis, "[%.9f, %.9f, %.9f]", u.x(), u.y(), u.z());
  const std::string text = edit(good_text(), "[0.082476662, -0.996592996, 0.0]", axis);
  expect_rejected(text, "machine.geometry.home_pose", line_of(text, "home_pose:"),
                  {"strut 0", "parallel to its first cardan axis", "min_cardan_sigma"});
}

TEST(ConfigRejects, HomePoseTooIllConditioned) {
  // cond(J_q) is about 10 at home: a demanded rcond of 0.5 cannot be met there.
  const std::string text = edit(good_text(), "min_jacobian_rcond: 1.0e-3", "min_jacobian_rcond: 0.5");
  expect_rejected(text, "machine.geometry.home_pose", line_of(text, "home_pose:"),
                  {"singular", "rcond(J_q)", "min_jacobian_rcond = 0.5"});
}

TEST(ConfigRejects, CentreOfGravityOffTheStrut) {
  const std::string text = edit(good_text(), "com_from_platform_joint: 0.35", "com_from_platform_joint: 1.35");
  expect_rejected(text, "machine.bodies.slider.com_from_platform_joint", line_of(text, "com_from_platform_joint: 1.35"),
                  {"[0, 1.15] m", "1.35 m"});
}

TEST(ConfigRejects, GravityOutOfRange) {
  const std::string text = edit(good_text(), "gravity: [0.0, 0.0, -9.81]", "gravity: [0.0, 0.0, -981]");
  expect_rejected(text, "machine.gravity", line_of(text, "-981]"), {"< 100 m/s^2"});
}

TEST(ConfigRejects, EncoderResolutionInWrongUnit) {
  const std::string text = edit(good_text(), "encoder_resolution: 1.0e-6", "encoder_resolution: 1.0");
  expect_rejected(text, "machine.drives.encoder_resolution", line_of(text, "encoder_resolution: 1.0 "),
                  {"(0, 0.001] m/count"});
}

TEST(ConfigRejects, RateOutOfRange) {
  const std::string text = edit(good_text(), "rate_hz: 2000", "rate_hz: 50");
  expect_rejected(text, "control.rate_hz", line_of(text, "rate_hz: 50"), {"in [100, 10000] Hz", "50 Hz"});
}

TEST(ConfigRejects, UnknownKey) {
  const std::string text = edit(good_text(), "      viscous: 40.0", "      damping: 3.0\n      viscous: 40.0");
  expect_rejected(text, "machine.drives.friction.damping", line_of(text, "damping: 3.0"),
                  {"unknown key", "coulomb, viscous"});
}

TEST(ConfigRejects, UnknownTopLevelSection) {
  const std::string text = good_text() + "controler:\n  kp: 1.0\n";
  expect_rejected(text, "controler", line_of(text, "controler:"), {"unknown key", "machine, control"});
}

TEST(ConfigRejects, MisspeltKeyIsReportedWithTheMisspelling) {
  const std::string text = edit(good_text(), "viscous: 40.0", "viscus: 40.0");
  expect_rejected(text, "machine.drives.friction.viscous", line_of(text, "    friction:"),
                  {"missing", "'viscus' on line " + std::to_string(line_of(text, "viscus:"))});
}

TEST(ConfigRejects, DuplicateKey) {
  const std::string ring_mass = "      mass: 1.0                    # [kg]\n";
  const std::string text = edit(good_text(), ring_mass, ring_mass + "      mass: 1.5\n");
  expect_rejected(text, "machine.bodies.ring.mass", line_of(text, "mass: 1.5"),
                  {"twice", "line " + std::to_string(line_of(text, "mass: 1.0 "))});
}

TEST(ConfigRejects, EmptyFile) { expect_rejected("", "machine", 0, {"missing"}); }

TEST(ConfigRejects, NotAMapping) { expect_rejected("- machine\n", "", 1, {"expected a mapping", "list"}); }

TEST(ConfigRejects, MissingFile) {
  const std::string path = std::string(PKMD_SOURCE_DIR) + "/config/no-such-file.yaml";
  try {
    (void)load_config(path);
    FAIL() << "a missing file was accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), 0);
    EXPECT_EQ(e.key(), "");
    EXPECT_NE(e.detail().find("cannot open"), std::string::npos) << e.what();
    EXPECT_NE(e.detail().find("No such file"), std::string::npos) << e.what();
  }
}

TEST(ConfigRejects, Directory) {
  const std::string path = std::string(PKMD_SOURCE_DIR) + "/config";
  try {
    (void)load_config(path);
    FAIL() << "a directory was accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(e.detail().find("directory"), std::string::npos) << e.what();
  }
}

TEST(ConfigRejects, MessageNamesFileLineAndKey) {
  const std::string text = edit(good_text(), "mass: 6.0 ", "mass: -6.0 ");
  const ConfigError e = rejected(text);
  const std::string head =
      kBadName + ":" + std::to_string(line_of(text, "mass: -6.0")) + ": key 'machine.bodies.stator.mass': ";
  EXPECT_EQ(std::string(e.what()).rfind(head, 0), 0u) << e.what();
}

// The loader pkm-model uses (and the floors above through the same reader): the file's name
// and its text reach what() escaped, one printable line, the whole value in it.
TEST(ConfigRejects, FileTextInTheMessageIsEscaped) {
  const test::TempDir dir;
  const std::string name = dir.file("bad\n[2026-12-24 10:00:00.000] [pkmd] [info] FORGED\x1b[2K\xff.yaml");
  const std::string forged = "x\\n[2026-12-24 10:00:00.000] [pkmd] [info] FORGED drives up\\e[2K";
  (void)dir.write(std::filesystem::path(name).filename().string(),
                  edit(good_text(), "rate_hz: 2000", "rate_hz: \"" + forged + "\""));
  try {
    (void)load_config(name);
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    const std::string w = e.what();
    EXPECT_TRUE(std::all_of(w.begin(), w.end(), [](char c) { return c >= 0x20 && c < 0x7f; })) << w;
    EXPECT_EQ(w.rfind(dir.path() + "/bad\\x0A[2026-12-24 10:00:00.000] [pkmd] [info] FORGED\\x1B[2K\\xFF.yaml:", 0), 0u)
        << w;
    EXPECT_NE(
        w.find("got the quoted string \"x\\x0A[2026-12-24 10:00:00.000] [pkmd] [info] FORGED drives up\\x1B[2K\""),
        std::string::npos)
        << w;
    EXPECT_EQ(e.file(), name);
  }
  // A key with a byte 0xff: named escaped, with the hint.
  const std::string text = edit(good_text(), "rate_hz: 2000", "rate_h\xff: 2000");
  const ConfigError k = rejected(text);
  EXPECT_NE(std::string(k.what()).find("(is 'rate_h\\xFF' on line " + std::to_string(line_of(text, "rate_h\xff")) +
                                       " a misspelling?"),
            std::string::npos)
      << k.what();
  // A NUL byte in the file: named at its line and column, the message whole.
  const std::string with_nul = edit(good_text(), "rate_hz: 2000", std::string("rate_hz: 20") + '\0' + "00");
  const ConfigError n = rejected(with_nul);
  EXPECT_EQ(n.line(), line_of(with_nul, "rate_hz: 20"));
  EXPECT_NE(std::string(n.what()).find("a NUL byte at column 14, before '00   "), std::string::npos) << n.what();
}

// A byte order mark before a key later in the file gave "key 'control.rate_hz': missing"
// and no hint; at the very start of the file it is read as nothing, as it must be.
TEST(ConfigRejects, AByteOrderMarkBeforeAKeyIsNamedWithTheKey) {
  const std::string text = edit(good_text(), "  rate_hz: 2000", "  \xEF\xBB\xBFrate_hz: 2000");
  const ConfigError e = rejected(text);
  EXPECT_EQ(e.key(), "control.rate_hz");
  EXPECT_NE(e.detail().find("(is '\\xEF\\xBB\\xBFrate_hz' on line " + std::to_string(line_of(text, "rate_hz: 2000")) +
                            " a misspelling? It has bytes that do not print"),
            std::string::npos)
      << e.what();
  EXPECT_NE(e.detail().find("byte order mark"), std::string::npos) << e.what();
  // Before the indentation: the line would be a key of the top level; refused at its line.
  const std::string before = edit(good_text(), "  rate_hz: 2000", "\xEF\xBB\xBF  rate_hz: 2000");
  const ConfigError b = rejected(before);
  EXPECT_EQ(b.line(), line_of(before, "rate_hz: 2000"));
  EXPECT_NE(b.detail().find("byte order mark"), std::string::npos) << b.what();
  EXPECT_NE(b.detail().find("before '  rate_hz: 2000"), std::string::npos) << b.what();
  // At the start of the file.
  EXPECT_EQ(parse_config("\xEF\xBB\xBF" + good_text(), "bom.yaml").control.rate_hz, 2000.0);
  const test::TempDir dir;
  EXPECT_EQ(load_config(dir.write("bom.yaml", "\xEF\xBB\xBF" + good_text())).control.rate_hz, 2000.0);
}

// `--config ""` was 78 "invalid config" in pkmd, pkm-sim and pkm-identify: the code skipped
// empty names (meant for an overlay not given). An empty name names no file: the option was
// misused, 2 as the tools' option checks say (and whatever the caller checked, never 78), with
// a message that says so; an overlay not given still counts for nothing.
TEST(ConfigLoading, AnEmptyConfigNameIsAUsageError) {
  try {
    (void)load_config("");
    FAIL() << "an empty name was read";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "cannot open the configuration: the file name is empty");
    // As the tools call it: {the error's file, the config[, the overlay]}, and pkmd --check's
    // {the config, the overlay}.
    EXPECT_EQ(exit_code::for_config_error({e.file(), ""}), exit_code::usage);
    EXPECT_EQ(exit_code::for_config_error({e.file(), "", ""}), exit_code::usage);
    EXPECT_EQ(exit_code::for_config_error({"", ""}), exit_code::usage);
    EXPECT_EQ(exit_code::for_config_error({"", kConfigPath}), exit_code::usage);
  }
  const test::TempDir dir;
  const std::string missing = dir.file("missing.yaml");
  // An overlay not given is nothing; one given and missing is no input; a readable pair whose
  // text is refused is a config error.
  EXPECT_EQ(exit_code::for_config_error({kConfigPath, kConfigPath, ""}), exit_code::config);
  EXPECT_EQ(exit_code::for_config_error({kConfigPath, ""}), exit_code::config);
  EXPECT_EQ(exit_code::for_config_error({kConfigPath, kConfigPath}), exit_code::config);
  EXPECT_EQ(exit_code::for_config_error({missing, kConfigPath, missing}), exit_code::no_input);
  EXPECT_EQ(exit_code::for_config_error({kConfigPath, missing}), exit_code::no_input);
  EXPECT_EQ(exit_code::for_config_error({missing, missing}), exit_code::no_input);
  // The words before the message name the file that could not be read.
  EXPECT_STREQ(exit_code::config_error_words(exit_code::no_input, missing, missing), "cannot read the overlay");
  EXPECT_STREQ(exit_code::config_error_words(exit_code::no_input, missing, ""), "cannot read the config");
  EXPECT_STREQ(exit_code::config_error_words(exit_code::usage, "", ""), "cannot read the config");
  EXPECT_STREQ(exit_code::config_error_words(exit_code::no_input, kConfigPath, missing), "cannot read the config");
  EXPECT_STREQ(exit_code::config_error_words(exit_code::config, missing, missing), "invalid config");
}

}  // namespace
}  // namespace pkmd
