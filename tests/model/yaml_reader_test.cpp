// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/yaml_reader.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "pkmd/model/config.hpp"
#include "pkmd/model/regular_file.hpp"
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
  EXPECT_NE(e.detail().find("2097252 bytes (2.0 MiB)"), std::string::npos) << e.what();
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

// One byte over the limit read "the configuration is 1 MiB, more than a configuration file may
// have (limit 1 MiB)": a size is rounded only when the rounding is exact, else its exact count
// comes first. A sparse file: the size is judged before anything is read.
TEST(ConfigYamlReader, AFileOneByteOverTheLimitDoesNotReadAsTheLimit) {
  const ScratchDir dir;
  const std::string over = dir.write("over.yaml", "");
  std::filesystem::resize_file(over, kMaxConfigBytes + 1);
  const ConfigError e = read_error(over);
  EXPECT_NE(e.detail().find("the configuration is 1048577 bytes (1.0 MiB), more than"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("(limit 1 MiB)"), std::string::npos) << e.what();
}

// Every reader that says a size says it through describe_size (the config, the overlay,
// recordings, EDS files): a size over a limit never reads as the limit, rounded or not.
TEST(DescribeSize, ASizeReadsAsItselfAndNeverAsALimitItIsOver) {
  EXPECT_EQ(describe_size(0), "0 bytes");
  EXPECT_EQ(describe_size(1), "1 byte");
  EXPECT_EQ(describe_size(1023), "1023 bytes");
  EXPECT_EQ(describe_size(1024), "1 KiB");
  EXPECT_EQ(describe_size(12800), "12.5 KiB");
  EXPECT_EQ(describe_size(std::uintmax_t{1} << 20), "1 MiB");
  EXPECT_EQ(describe_size(256u << 20), "256 MiB");
  EXPECT_EQ(describe_size(std::uintmax_t{1} << 30), "1 GiB");
  EXPECT_EQ(describe_size((256u << 20) + 1), "268435457 bytes (256.0 MiB)");
  // Rounded down, and never up into the next unit.
  EXPECT_EQ(describe_size((std::uintmax_t{1} << 20) - 1), "1048575 bytes (1023.9 KiB)");
  EXPECT_EQ(describe_size(1000000), "1000000 bytes (976.5 KiB)");
  for (const std::uintmax_t limit :
       {std::uintmax_t{100}, std::uintmax_t{1023}, std::uintmax_t{1024}, std::uintmax_t{1000000},
        std::uintmax_t{1} << 20, (std::uintmax_t{1} << 20) - 1, std::uintmax_t{32} << 20, std::uintmax_t{256} << 20,
        std::uintmax_t{1} << 40, std::uintmax_t{5} << 50}) {
    for (const std::uintmax_t over : {std::uintmax_t{1}, std::uintmax_t{2}, std::uintmax_t{100}, std::uintmax_t{1023},
                                      std::uintmax_t{1024}, limit / 1000 + 1}) {
      const std::string a = describe_size(limit + over);
      const std::string b = describe_size(limit);
      SCOPED_TRACE(a + " over " + b);
      EXPECT_NE(a, b);
      // Whatever the forms, the numbers a reader compares differ: the exact count is there
      // whenever the rounded one would be the limit's.
      EXPECT_FALSE(a.rfind(b, 0) == 0 && a.find(std::to_string(limit + over)) == std::string::npos);
    }
  }
}

// Text of the file in a message (values, keys, the file's name) went in raw: a newline forged
// a log line of pkmd's start-up log, an ESC sequence reached the terminal, a NUL cut the
// message (what() is a C string), a byte 0xff went to the journal as it was. Now every part of
// what() is escaped (\xNN for every byte outside printable ASCII) and the whole value shows.
bool one_printable_line(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= 0x20 && c < 0x7f; });
}

TEST(ConfigYamlReader, FileTextInAMessageIsOneEscapedPrintableLine) {
  const auto rate = [](MapReader& r) { r.section("control", [](MapReader& c) { (void)c.number("rate_hz", "Hz"); }); };
  const struct {
    const char* what;
    std::string text;
    std::string shows;
  } cases[] = {
      {"a newline and an ESC sequence in a value",
       "control:\n  rate_hz: \"x\\n[2026-12-24 10:00:00.000] [pkmd] [info] FORGED drives up\\e[2K\"\n",
       "got the quoted string \"x\\x0A[2026-12-24 10:00:00.000] [pkmd] [info] FORGED drives up\\x1B[2K\""},
      {"a NUL byte in a quoted value", "control:\n  rate_hz: \"20\\000\"\n", "got the quoted string \"20\\x0000\""},
      {"a byte that is not UTF-8 in a key", "control:\n  rate_h\xff: 2000\n", "'rate_h\\xFF' on line 2"},
      {"a byte that is not UTF-8 in a value", "control:\n  rate_hz: 2\xff\n", "got \"2\\xFF\""},
      {"an unknown key with control bytes", "control:\n  rate_hz: 2000\n  \"k\\e[2K\\r\": 1\n",
       "key 'control.k\\x1B[2K\\x0D': unknown key"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    const ConfigError e = error_of(c.text, rate);
    const std::string w = e.what();
    EXPECT_TRUE(one_printable_line(w)) << w;
    EXPECT_NE(w.find(c.shows), std::string::npos) << w;
    EXPECT_EQ(std::strlen(e.what()), w.size()) << w;  // nothing cut by a NUL
  }
  // A choice (controller.mode, the log line of the report): the same.
  const ConfigError m =
      error_of("mode: \"x\\n[2026-12-24 10:00:00.000] [pkmd] [info] FORGED\\e[2K\"\n", [](MapReader& r) {
        (void)r.choice<int>("mode", {{"pid", 0}, {"decoupled", 1}});
      });
  EXPECT_TRUE(one_printable_line(m.what())) << m.what();
  EXPECT_NE(std::string(m.what()).find("\"x\\x0A[2026-12-24 10:00:00.000] [pkmd] [info] FORGED\\x1B[2K\""),
            std::string::npos)
      << m.what();
  // The file's name, from the command line or a reload request.
  try {
    (void)parse_text("a: [1\n", "evil\n[pkmd] FORGED\x1b[2K\xff.yaml");
    ADD_FAILURE() << "parsed";
  } catch (const ConfigError& e) {
    EXPECT_TRUE(one_printable_line(e.what())) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind("evil\\x0A[pkmd] FORGED\\x1B[2K\\xFF.yaml:", 0), 0u) << e.what();
    EXPECT_EQ(e.file(), "evil\n[pkmd] FORGED\x1b[2K\xff.yaml");  // kept as given: the file to test for exit codes
  }
  // A NUL byte in the file itself: yaml-cpp would swallow the byte after it; refused where it is.
  const ConfigError nul = error_of(std::string("control:\n  rate_hz: 20") + '\0' + "00\n", rate);
  EXPECT_EQ(nul.line(), 2);
  EXPECT_STREQ(nul.what(),
               "test.yaml:2: a NUL byte at column 14, before '00': a configuration is text (YAML allows no NUL)");
  // A long value shows its start and how long it was, not a megabyte of message.
  const std::string long_value(100000, '7');
  const ConfigError l = error_of("control:\n  rate_hz: \"" + long_value + "\"\n", rate);
  EXPECT_TRUE(one_printable_line(l.what())) << l.what();
  EXPECT_NE(std::string(l.what()).find(long_value.substr(0, 200) + "... (100000 bytes)"), std::string::npos);
  EXPECT_LT(std::strlen(l.what()), 1000u);
  // Errors built by other floors' checks (with ConfigError itself) are escaped the same way.
  const ConfigError o("f\x1b.yaml", 3, "can.buses[0].spec", std::string("unknown transport 'x\n") + '\0' + "y'");
  EXPECT_STREQ(o.what(), "f\\x1B.yaml:3: key 'can.buses[0].spec': unknown transport 'x\\x0A\\x00y'");
  // An empty file name (a text parsed without one) leaves no ": " at the start.
  EXPECT_STREQ(ConfigError("", 0, "", "no file").what(), "no file");
  EXPECT_STREQ(ConfigError("", 4, "k", "bad").what(), "line 4: key 'k': bad");
}

// A byte order mark before a key later in the file (files joined by cat, a line pasted from
// a Windows editor) gave "key 'control.rate_hz': missing" with no hint, though a key with a
// byte 0xff typed in got "a misspelling?". Keys are compared as an editor shows them: a key
// that differs from a known one by bytes that do not print is named, its bytes escaped.
TEST(ConfigYamlReader, AKeyBehindBytesThatDoNotPrintIsNamedAsTheKeyItWasMeant) {
  const auto rate = [](MapReader& r) { r.section("control", [](MapReader& c) { (void)c.number("rate_hz", "Hz"); }); };
  const struct {
    const char* what;
    std::string key;
    std::string shown;
  } cases[] = {
      {"a byte order mark", "\xEF\xBB\xBFrate_hz", "\\xEF\\xBB\\xBFrate_hz"},
      {"a zero-width space", "rate\xE2\x80\x8B_hz", "rate\\xE2\\x80\\x8B_hz"},
      {"a right-to-left override", "\xE2\x80\xAErate_hz", "\\xE2\\x80\\xAErate_hz"},
      {"bytes that are not UTF-8", "rate_hz\xff\xfe\xfd\xfc", "rate_hz\\xFF\\xFE\\xFD\\xFC"},
      {"a byte order mark after a typo", "\xEF\xBB\xBFrate_h", "\\xEF\\xBB\\xBFrate_h"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    const ConfigError e = error_of("control:\n  " + c.key + ": 2000\n", rate);
    EXPECT_EQ(e.key(), "control.rate_hz");
    EXPECT_TRUE(contains(e, "missing")) << e.what();
    EXPECT_TRUE(contains(e, "(is '" + c.shown + "' on line 2 a misspelling? It has bytes that do not print"))
        << e.what();
    EXPECT_TRUE(one_printable_line(e.what())) << e.what();
  }
  const ConfigError bom = error_of("control:\n  \xEF\xBB\xBFrate_hz: 2000\n", rate);
  EXPECT_TRUE(contains(bom, "byte order mark")) << bom.what();
  // An optional key: the unknown key is named with the one it was meant to be.
  const ConfigError opt = error_of("gains:\n  kp: 1\n  \xEF\xBB\xBFkd: 2\n", [](MapReader& r) {
    r.section("gains", [](MapReader& g) {
      (void)g.number("kp", "");
      (void)g.number_or("kd", 0.0, "");
    });
  });
  EXPECT_EQ(opt.key(), "gains.\xEF\xBB\xBFkd");
  EXPECT_EQ(opt.line(), 3);
  EXPECT_TRUE(contains(opt, "unknown key; did you mean 'kd'? It has bytes that do not print")) << opt.what();
  EXPECT_NE(std::string(opt.what()).find("key 'gains.\\xEF\\xBB\\xBFkd'"), std::string::npos) << opt.what();
  // A value with one says so too.
  const ConfigError val = error_of(
      "control:\n  rate_hz: \xEF\xBB\xBF"
      "2000\n",
      rate);
  EXPECT_TRUE(contains(val, "got \"\\xEF\\xBB\\xBF2000\" (it has bytes that do not print")) << val.what();
  // What is no near miss stays none: bytes alone, or a key of other letters.
  EXPECT_FALSE(contains(error_of("control:\n  \xEF\xBB\xBF: 2000\n", rate), "misspelling"));
  EXPECT_FALSE(contains(error_of("control:\n  \xEF\xBB\xBFperiod: 2000\n", rate), "misspelling"));
  // An unknown key without a near one still says why it may look known.
  const ConfigError far = error_of("control:\n  rate_hz: 2000\n  \xE2\x80\x8Bperiod: 1\n", rate);
  EXPECT_TRUE(contains(far, "unknown key; it has bytes that do not print, shown as \\xNN ('control' takes: rate_hz)"))
      << far.what();
  // Before the indentation (or before a blank), they make the line a key of the top level and
  // leave `control:` empty: no key is near, so they are refused where they are.
  const struct {
    const char* what;
    std::string text;
    std::string says;
  } lines[] = {
      {"a byte order mark before the indentation", "control:\n\xEF\xBB\xBF  rate_hz: 2000\n",
       "test.yaml:2: bytes that do not print (\\xEF\\xBB\\xBF, a UTF-8 byte order mark among them) at column 1, "
       "before '  rate_hz: 2000': at the start of a line"},
      {"a zero-width space and a blank", "control:\n  \xE2\x80\x8B rate_hz: 2000\n",
       "test.yaml:2: bytes that do not print (\\xE2\\x80\\x8B) at column 3, before ' rate_hz: 2000'"},
      {"an ESC sequence's byte", "control:\n\x1b  rate_hz: 2000\n", "(\\x1B) at column 1"},
      {"a byte order mark on a line of its own", "control:\n  rate_hz: 2000\n\xEF\xBB\xBF\r\nx: 1\n",
       "test.yaml:3: bytes that do not print (\\xEF\\xBB\\xBF, a UTF-8 byte order mark among them) at column 1:"},
  };
  for (const auto& c : lines) {
    SCOPED_TRACE(c.what);
    const ConfigError e = error_of(c.text, rate);
    EXPECT_NE(std::string(e.what()).find(c.says), std::string::npos) << e.what();
    EXPECT_TRUE(one_printable_line(e.what())) << e.what();
  }
  // At the very start of the file a byte order mark is what it is meant for: read as nothing.
  const YAML::Node doc = parse_text(
      "\xEF\xBB\xBF"
      "control:\n  rate_hz: 2000\n",
      kFile);
  MapReader root = root_of(doc);
  EXPECT_EQ(root.section("control", [](MapReader& c) { return c.number("rate_hz", "Hz"); }), 2000.0);
}

// The file's messages name what it is: an overlay's refusal called it the configuration.
// An empty name, or one with a NUL (open() reads up to it: another file), names no file.
TEST(ConfigYamlReader, TheReaderNamesWhatTheFileIs) {
  const ScratchDir dir;
  const auto refusal = [](const std::string& path, std::size_t max_bytes = kMaxConfigBytes) {
    try {
      (void)read_text_file(path, "the overlay", max_bytes);
    } catch (const ConfigError& e) {
      return e;
    }
    ADD_FAILURE() << path << " was read";
    return ConfigError("", -1, "", "none");
  };
  const std::string missing = dir.file("ov.yaml");
  EXPECT_STREQ(refusal(missing).what(), (missing + ": cannot open the overlay: No such file or directory").c_str());
  EXPECT_STREQ(refusal(dir.path()).what(),
               (dir.path() + ": cannot read the overlay: it is a directory, not a regular file").c_str());
  const std::string big = dir.write("big.yaml", std::string(101, '#'));
  EXPECT_TRUE(contains(refusal(big, 100), "the overlay is 101 bytes, more than")) << refusal(big, 100).what();
  // Without a name for it: the configuration.
  EXPECT_TRUE(contains(read_error(missing), "cannot open the configuration: No such file"));
  EXPECT_STREQ(read_error("").what(), "cannot open the configuration: the file name is empty");
  EXPECT_STREQ(refusal("").what(), "cannot open the overlay: the file name is empty");
  const std::string with_nul = big + std::string("\0x", 2);
  const ConfigError nul = read_error(with_nul);
  EXPECT_EQ(nul.file(), with_nul);
  EXPECT_STREQ(nul.what(), (big + "\\x00x: cannot open the configuration: the file name contains a NUL byte").c_str());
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
