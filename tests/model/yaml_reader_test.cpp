// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/yaml_reader.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "pkmd/model/config.hpp"
#include "temp_dir.hpp"

namespace pkmd::yaml {
namespace {

const std::string kFile = "test.yaml";

MapReader root_of(const YAML::Node& doc) { return MapReader::document(doc, kFile); }

// Runs read on the document's root and returns the ConfigError it must throw.
template <class F>
ConfigError error_of(const std::string& text, F&& read) {
  try {
    const YAML::Node doc = parse_text(text, kFile);
    MapReader root = root_of(doc);
    read(root);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return ConfigError("", -1, "", "none");
}

bool contains(const ConfigError& e, const std::string& words) { return e.detail().find(words) != std::string::npos; }

TEST(ConfigYamlReader, RangeDescribesItselfWithTheUnit) {
  EXPECT_EQ(Range::positive().describe("kg"), "> 0 kg");
  EXPECT_EQ(Range::non_negative().describe("N"), ">= 0 N");
  EXPECT_EQ(Range::closed(100, 10000).describe("Hz"), "in [100, 10000] Hz");
  EXPECT_EQ(Range::open(0, 1).describe(""), "in (0, 1)");
  EXPECT_EQ(Range::left_open(0, 1e-3).describe("m"), "in (0, 0.001] m");
  EXPECT_EQ(Range::any().describe("m"), "");
  EXPECT_TRUE(Range::closed(1, 2).contains(1.0));
  EXPECT_FALSE(Range::open(1, 2).contains(1.0));
}

TEST(ConfigYamlReader, OptionalValuesTakeTheirDefaultAndCountAsKnown) {
  const YAML::Node doc = parse_text("kp: 120.5\n", kFile);
  MapReader r = root_of(doc);
  EXPECT_EQ(r.number_or("kp", 1.0, "1/s"), 120.5);
  EXPECT_EQ(r.number_or("kd", 7.0, "1/s^2"), 7.0);
  EXPECT_EQ(r.integer_or("filter_taps", 4, ""), 4);
  EXPECT_TRUE(r.boolean_or("enabled", true));
  EXPECT_EQ(r.string_or("mode", "pid"), "pid");
  EXPECT_NO_THROW(r.finish());
}

TEST(ConfigYamlReader, MisspeltOptionalKeyIsCaughtByFinish) {
  // Without the check, kd would silently stay at its default.
  const ConfigError e = error_of("gains:\n  kp: 1.0\n  kdd: 3.0\n", [](MapReader& root) {
    root.section("gains", [](MapReader& g) {
      (void)g.number_or("kp", 0.0, "1/s");
      (void)g.number_or("kd", 0.0, "1/s^2");
    });
  });
  EXPECT_EQ(e.key(), "gains.kdd");
  EXPECT_EQ(e.line(), 3);
  EXPECT_TRUE(contains(e, "did you mean 'kd'?")) << e.what();
  EXPECT_TRUE(contains(e, "'gains' takes: kp, kd")) << e.what();
}

// A misspelt section is named like a misspelt value: the missing key, and the unread one
// that looks like it, with its line (before, a section had no hint).
TEST(ConfigYamlReader, MisspeltSectionIsNamedWithItsLine) {
  const ConfigError e = error_of("machine: {}\ncontroll:\n  mode: pid\n", [](MapReader& r) {
    (void)r.optional_map("machine");
    (void)r.map("controller");
  });
  EXPECT_EQ(e.key(), "controller");
  EXPECT_TRUE(contains(e, "expected a section")) << e.what();
  EXPECT_TRUE(contains(e, "'controll' on line 2 a misspelling?")) << e.what();
}

TEST(ConfigYamlReader, IntegersDecimalAndHex) {
  const YAML::Node doc = parse_text("node_id: 5\ncob_id: 0x181\nbad: 2.0\n", kFile);
  MapReader r = root_of(doc);
  EXPECT_EQ(r.integer("node_id", "", Range::closed(1, 127)), 5);
  EXPECT_EQ(r.integer("cob_id", ""), 0x181);
  try {
    (void)r.integer("bad", "");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "bad");
    EXPECT_EQ(e.line(), 3);
    EXPECT_TRUE(contains(e, "an integer")) << e.what();
  }
}

TEST(ConfigYamlReader, IntegerOutOfRange) {
  const ConfigError e =
      error_of("node_id: 200\n", [](MapReader& r) { (void)r.integer("node_id", "", Range::closed(1, 127)); });
  EXPECT_EQ(e.key(), "node_id");
  EXPECT_TRUE(contains(e, "in [1, 127]; got 200")) << e.what();
}

enum class Mode { pid, feedforward, decoupled };

TEST(ConfigYamlReader, ChoiceOfWords) {
  const YAML::Node doc = parse_text("mode: decoupled\nother: pdi\n", kFile);
  MapReader r = root_of(doc);
  const auto options = {std::pair<std::string_view, Mode>{"pid", Mode::pid},
                        {"feedforward", Mode::feedforward},
                        {"decoupled", Mode::decoupled}};
  EXPECT_EQ(r.choice<Mode>("mode", options), Mode::decoupled);
  try {
    (void)r.choice<Mode>("other", options);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.line(), 2);
    EXPECT_TRUE(contains(e, "one of: pid, feedforward, decoupled; got \"pdi\"")) << e.what();
  }
}

TEST(ConfigYamlReader, BooleansAreYaml12Only) {
  const YAML::Node doc = parse_text("a: true\nb: False\nc: yes\n", kFile);
  MapReader r = root_of(doc);
  EXPECT_TRUE(r.boolean("a"));
  EXPECT_FALSE(r.boolean("b"));
  EXPECT_THROW((void)r.boolean("c"), ConfigError);
}

TEST(ConfigYamlReader, ListOfSectionsHasIndexedPathsAndLines) {
  const std::string text =
      "buses:\n"
      "  - interface: can0\n"
      "    bitrate: 1000000\n"
      "  - interface: can1\n"
      "    bitrat: 500000\n";
  const ConfigError e = error_of(text, [](MapReader& root) {
    for (MapReader& bus : root.map_list("buses", 1, 4)) {
      (void)bus.string("interface");
      (void)bus.integer_or("bitrate", 1000000, "bit/s", Range::positive());
      bus.finish();
    }
  });
  EXPECT_EQ(e.key(), "buses[1].bitrat");
  EXPECT_EQ(e.line(), 5);
  EXPECT_TRUE(contains(e, "did you mean 'bitrate'?")) << e.what();
}

TEST(ConfigYamlReader, ListOfSectionsCount) {
  const ConfigError e = error_of("buses: []\n", [](MapReader& root) { (void)root.map_list("buses", 1, 4); });
  EXPECT_EQ(e.key(), "buses");
  EXPECT_TRUE(contains(e, "1 to 4; got a list of 0 entries")) << e.what();
}

TEST(ConfigYamlReader, EmptySectionReadsAsMappingWithoutKeys) {
  // Every line of a section commented out: the first key it needs is reported missing.
  const ConfigError e = error_of("plant:\n  # mass_error: 0.1\nother: 1\n", [](MapReader& root) {
    root.section("plant", [](MapReader& p) { (void)p.number("mass_error", "", Range::non_negative()); });
  });
  EXPECT_EQ(e.key(), "plant.mass_error");
  EXPECT_EQ(e.line(), 1);
  EXPECT_TRUE(contains(e, "missing")) << e.what();
}

TEST(ConfigYamlReader, SectionOfWrongType) {
  const ConfigError e = error_of("x: 1\nplant: 5\n", [](MapReader& root) { (void)root.map("plant"); });
  EXPECT_EQ(e.key(), "plant");
  EXPECT_EQ(e.line(), 2);
  EXPECT_TRUE(contains(e, "expected a mapping")) << e.what();
}

TEST(ConfigYamlReader, SyntaxErrorLineIsOneBased) {
  try {
    (void)parse_text("a: 1\nb: [1, 2]]\n", kFile);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), kFile);
    EXPECT_EQ(e.line(), 2);
    EXPECT_TRUE(contains(e, "YAML syntax error")) << e.what();
  }
}

TEST(ConfigYamlReader, ElementLinesInBlockLists) {
  const YAML::Node doc = parse_text("points:\n  - [0, 0, 0]\n  - [1, 0, 0]\n", kFile);
  MapReader r = root_of(doc);
  EXPECT_EQ(r.line_of("points"), 1);
  EXPECT_EQ(r.element_line("points", 1), 3);
  (void)r.vec3_list<2>("points", "m");
  try {
    r.fail_element("points", 1, "too close");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "points[1]");
    EXPECT_EQ(e.line(), 3);
  }
}

// How a floor above composes its own section with the model's: the same file, one root.
TEST(ConfigYamlReader, HigherFloorAddsASection) {
  std::ifstream in(std::string(PKMD_SOURCE_DIR) + "/config/palida.yaml");
  std::ostringstream good;
  good << in.rdbuf();
  // The model floor's part of the file, plus a section of a hypothetical floor above.
  const std::string full = good.str();
  const std::string text =
      full.substr(0, full.find("\ncontroller:") + 1) + "telemetry:\n  mode: feedforward\n  kp: 400.0\n";
  // The model's own loader does not know the section...
  EXPECT_THROW((void)parse_config(text, kFile), ConfigError);
  // ...the composed one does.
  const YAML::Node doc = parse_text(text, kFile);
  MapReader root = MapReader::document(doc, kFile);
  const Config base = read_config(root);
  const double kp = root.section("telemetry", [](MapReader& c) {
    (void)c.string("mode");
    return c.number("kp", "1/s", Range::positive());
  });
  EXPECT_NO_THROW(root.finish());
  EXPECT_EQ(kp, 400.0);
  EXPECT_EQ(base.control.rate_hz, 2000.0);
}

using ScratchDir = pkmd::test::TempDir;

// The reader's refusal of `path` (a failure if it read the file).
ConfigError read_error(const std::string& path, std::size_t max_bytes = kMaxConfigBytes) {
  try {
    (void)read_text_file(path, max_bytes);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << path << " was read";
  return ConfigError("", -1, "", "none");
}

// A device or a FIFO would block the supervisor or fill its memory (/dev/zero never ends):
// only regular files are read, checked on the opened descriptor, whatever the name points at.
TEST(ConfigYamlReader, OnlyRegularFilesAreRead) {
  const ScratchDir dir;
  const std::string fifo = dir.file("fifo.yaml");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string zero_link = dir.file("zero.yaml");
  ASSERT_EQ(::symlink("/dev/zero", zero_link.c_str()), 0);
  const std::string subdir = dir.file("sub.yaml");
  std::filesystem::create_directory(subdir);
  const struct {
    std::string path, says;
  } cases[] = {
      {"/dev/zero", "character device"}, {fifo, "FIFO"}, {zero_link, "character device"}, {subdir, "directory"}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.path);
    const ConfigError e = read_error(c.path);
    EXPECT_EQ(e.file(), c.path);
    EXPECT_EQ(e.line(), 0);
    EXPECT_NE(e.detail().find(c.says), std::string::npos) << e.what();
    EXPECT_NE(e.detail().find("not a regular file"), std::string::npos) << e.what();
  }
}

TEST(ConfigYamlReader, AFileOverTheLimitIsRefusedWithItsSizeAndTheLimit) {
  const ScratchDir dir;
  const std::string big = dir.write("big.yaml", std::string(2 * kMaxConfigBytes + 100, '#'));
  const ConfigError e = read_error(big);
  EXPECT_NE(e.detail().find("2 MiB"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("limit 1 MiB"), std::string::npos) << e.what();
  // A smaller limit, in bytes; a file exactly at the limit is read.
  const std::string small = dir.write("small.yaml", std::string(101, '#'));
  const ConfigError s = read_error(small, 100);
  EXPECT_NE(s.detail().find("101 bytes"), std::string::npos) << s.what();
  EXPECT_NE(s.detail().find("limit 100 bytes"), std::string::npos) << s.what();
  EXPECT_EQ(read_text_file(small, 101).size(), 101u);
  EXPECT_EQ(read_text_file(PKMD_SOURCE_DIR "/config/palida.yaml").size(),
            std::filesystem::file_size(PKMD_SOURCE_DIR "/config/palida.yaml"));
}

// yaml-cpp's own guard says only "bad file"; the reader says what and where.
// Many keys: yaml-cpp finds a key by a linear scan, so interpreting n keys costs n^2 (200,000
// keys in a 1 MiB file took 50 s, and a reload of it held pkmd's supervisor as long). More
// than kMaxNodes keys and values are refused while the text is scanned, at the line where
// the count is passed, in well under a second; the limit itself is accepted.
TEST(ConfigYamlReader, MoreKeysAndValuesThanAConfigurationHasAreRefusedBeforeTheyAreInterpreted) {
  const auto keys = [](int n) {
    std::string t;
    for (int i = 0; i < n; ++i) {
      t += 'k';
      t += std::to_string(i);
      t += ": 1\n";
    }
    return t;
  };
  try {
    (void)parse_text(keys(100000), kFile);
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_TRUE(contains(e, "more than " + std::to_string(kMaxNodes) + " keys and values")) << e.what();
    EXPECT_EQ(e.line(), kMaxNodes / 2) << e.what();  // the mapping, then a key and its value per line
  }
  EXPECT_NO_THROW((void)parse_text(keys(kMaxNodes / 2 - 1), kFile));
}

TEST(ConfigYamlReader, DeepNestingIsRefusedNamingTheLine) {
  for (const std::string& deep : {std::string(2000, '[') + std::string(2000, ']'),
                                  std::string(kMaxNestingDepth + 1, '[') + std::string(kMaxNestingDepth + 1, ']')}) {
    SCOPED_TRACE(deep.size());
    try {
      (void)parse_text("a: 1\nb: 2\nc: " + deep + "\n", kFile);
      FAIL() << "accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.line(), 3) << e.what();
      EXPECT_TRUE(contains(e, "nested too deeply")) << e.what();
      EXPECT_TRUE(contains(e, std::to_string(kMaxNestingDepth))) << e.what();
    }
  }
  // Block mappings count the same way.
  std::string block;
  for (int i = 0; i <= kMaxNestingDepth; ++i) block += std::string(static_cast<std::size_t>(i), ' ') + "k:\n";
  block += std::string(kMaxNestingDepth + 1, ' ') + "k: 1\n";
  try {
    (void)parse_text(block, kFile);
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_TRUE(contains(e, "nested too deeply")) << e.what();
    EXPECT_GT(e.line(), kMaxNestingDepth - 2) << e.what();
  }
  // The limit itself is accepted.
  const std::string ok = std::string(kMaxNestingDepth - 1, '[') + std::string(kMaxNestingDepth - 1, ']');
  EXPECT_NO_THROW((void)parse_text("c: " + ok + "\n", kFile));
}

}  // namespace
}  // namespace pkmd::yaml

// Found by fuzz_config: on this text yaml-cpp 0.7's parser reports empty documents without
// end, and YAML::LoadAll collected them until memory ran out. parse_text looks at two at most:
// a clear error, at once.
TEST(ConfigYamlReader, EndlessDocumentsAreRefusedNotCollected) {
  try {
    (void)pkmd::yaml::parse_text("!)t,rne\n", "fuzz.yaml");
    SUCCEED() << "parsed as one document";
  } catch (const pkmd::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("fuzz.yaml"), std::string::npos) << e.what();
  }
}
