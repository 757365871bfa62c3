// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/yaml_diff.hpp"

#include <gtest/gtest.h>

#include "pkmd/model/yaml_reader.hpp"

using pkmd::yaml::changed_keys;
using Keys = std::vector<std::string>;

namespace {
Keys diff(const char* a, const char* b) { return changed_keys(YAML::Load(a), YAML::Load(b)); }
}  // namespace

TEST(YamlDiff, EqualDocumentsDifferNowhere) {
  EXPECT_EQ(diff("a: 1\nb: {c: [1, 2], d: x}\n", "b: {d: x, c: [1, 2]}\na: 1\n"), Keys{});
}

TEST(YamlDiff, NumbersCompareByValueNotSpelling) {
  EXPECT_EQ(diff("rate: 2000\nk: 1.0e-3\n", "rate: 2000.0\nk: 0.001\n"), Keys{});
  EXPECT_EQ(diff("rate: 2000\n", "rate: 2000.5\n"), Keys{"rate"});
  EXPECT_EQ(diff("mode: pid\n", "mode: decoupled\n"), Keys{"mode"});
}

// As the reader reads them: an identifier in hex is the same number in decimal, a leading
// '+' or an exponent changes nothing, quoting a text value changes nothing.
TEST(YamlDiff, ValuesCompareAsTheReaderInterpretsThem) {
  EXPECT_EQ(diff("cob_id: 0x181\n", "cob_id: 385\n"), Keys{});
  EXPECT_EQ(diff("cob_id: 0X181\n", "cob_id: 0x181\n"), Keys{});
  EXPECT_EQ(diff("k: +5\n", "k: 5.0\n"), Keys{});
  EXPECT_EQ(diff("k: 1e3\n", "k: 0x3E8\n"), Keys{});
  EXPECT_EQ(diff("spec: \"loopback:can0\"\n", "spec: loopback:can0\n"), Keys{});
  EXPECT_EQ(diff("check: True\n", "check: true\n"), Keys{});
  EXPECT_EQ(diff("cob_id: 0x181\n", "cob_id: 0x182\n"), Keys{"cob_id"});
  EXPECT_EQ(diff("check: true\n", "check: false\n"), Keys{"check"});
  // A quoted number is text to the reader (refused where a number belongs): not equal.
  EXPECT_EQ(diff("k: \"5\"\n", "k: 5.0\n"), Keys{"k"});
}

TEST(YamlDiff, NamesTheNestedKeyThatChanged) {
  EXPECT_EQ(diff("controller: {mode: pid, limits: {following_error: 0.005, strut_velocity: 1.5}}\n",
                 "controller: {mode: pid, limits: {following_error: 0.001, strut_velocity: 1.5}}\n"),
            Keys{"controller.limits.following_error"});
}

TEST(YamlDiff, ASequenceIsNamedAsAWhole) {
  EXPECT_EQ(diff("g: {joints: [[1, 2], [3, 4]]}\n", "g: {joints: [[1, 2], [3, 5]]}\n"), Keys{"g.joints"});
  EXPECT_EQ(diff("g: {joints: [1, 2]}\n", "g: {joints: [1, 2, 3]}\n"), Keys{"g.joints"});
}

TEST(YamlDiff, AddedAndRemovedKeysCount) {
  EXPECT_EQ(diff("a: 1\nb: 2\n", "a: 1\nc: 3\n"), (Keys{"c", "b"}));
  EXPECT_EQ(diff("a: {x: 1}\n", "a: 5\n"), Keys{"a"});  // a mapping became a scalar
  EXPECT_EQ(diff("a: 1\n", "a:\n"), Keys{"a"});         // a value emptied
}

// The project's own file against itself, and with one value edited the way a user would.
TEST(YamlDiff, TheDefaultConfigAgainstAnEditedCopy) {
  const std::string text = pkmd::yaml::read_text_file(PKMD_SOURCE_DIR "/config/palida.yaml");
  EXPECT_EQ(changed_keys(YAML::Load(text), YAML::Load(text)), Keys{});
  std::string edited = text;
  const std::string from = "following_error: 0.005", to = "following_error: 0.004";
  const auto at = edited.find(from);
  ASSERT_NE(at, std::string::npos);
  edited.replace(at, from.size(), to);
  EXPECT_EQ(changed_keys(YAML::Load(text), YAML::Load(edited)), Keys{"controller.limits.following_error"});
}
