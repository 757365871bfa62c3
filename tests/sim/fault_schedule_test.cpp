// SPDX-License-Identifier: Apache-2.0
// The fault schedule's forms: the command line (KIND[:DRIVE][=VALUE]@T) and the config's
// plant.faults list, with their refusals; the schedule's order and capacity.
#include "pkmd/sim/fault_schedule.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "pkmd/model/config_error.hpp"
#include "pkmd/system/system_config.hpp"

using namespace pkmd;
using sim::FaultKind;

namespace {

sim::FaultEntry ok(const char* spec) {
  const auto p = sim::parse_fault_spec(spec);
  EXPECT_TRUE(p.ok) << spec << ": " << p.error;
  return p.entry;
}

std::string refused(const char* spec) {
  const auto p = sim::parse_fault_spec(spec);
  EXPECT_FALSE(p.ok) << spec;
  return p.error;
}

}  // namespace

TEST(FaultSpec, CommandLineForms) {
  auto e = ok("drive_fault:3=0x2310@1.5");
  EXPECT_EQ(e.kind, FaultKind::drive_fault);
  EXPECT_EQ(e.drive, 3);
  EXPECT_EQ(e.value, 0x2310);
  EXPECT_DOUBLE_EQ(e.at, 1.5);
  e = ok("silence:2@0.8");
  EXPECT_EQ(e.kind, FaultKind::silence);
  EXPECT_EQ(e.drive, 2);
  EXPECT_EQ(e.value, 0);
  e = ok("drop_tx=3@0");  // every drive
  EXPECT_EQ(e.drive, sim::kAllDrives);
  EXPECT_EQ(e.value, 3);
  e = ok("encoder_jump:1=-500@0.25");
  EXPECT_EQ(e.value, -500);
  e = ok("delay_tx:0=1000@1");
  EXPECT_EQ(e.value, 1000);
  e = ok("block@2");
  EXPECT_EQ(e.kind, FaultKind::block);
  e = ok("clear:3=silence@2.5");
  EXPECT_EQ(e.kind, FaultKind::clear);
  EXPECT_EQ(e.value, static_cast<int>(FaultKind::silence));
  e = ok("clear@3");
  EXPECT_EQ(e.value, -1);
  e = ok("bus_off:4@1e-3");
  EXPECT_DOUBLE_EQ(e.at, 1e-3);
  e = ok("stuck_encoder:-1@1");
  EXPECT_EQ(e.drive, sim::kAllDrives);
}

TEST(FaultSpec, FormatRoundTrips) {
  for (const char* s : {"drive_fault:3=0x2310@1.5", "silence:2@0.8", "clear:3=silence@2.5", "clear@3", "block@2",
                        "encoder_jump:1=-500@0.25", "corrupt_tx:5=4@0.001"}) {
    const auto e = ok(s);
    EXPECT_EQ(sim::format_fault(e), s);
  }
}

TEST(FaultSpec, BadFormsSayWhy) {
  EXPECT_NE(refused("drive_fault:3=0x2310").find("no '@SECONDS'"), std::string::npos);
  EXPECT_NE(refused("frobnicate:1@1").find("unknown kind 'frobnicate'"), std::string::npos);
  EXPECT_NE(refused("silence:7@1").find("drive '7' is not 0..5"), std::string::npos);
  EXPECT_NE(refused("silence:x@1").find("drive 'x'"), std::string::npos);
  EXPECT_NE(refused("silence:2@soon").find("time 'soon' is not a number"), std::string::npos);
  EXPECT_NE(refused("silence:2=4@1").find("silence takes no value"), std::string::npos);
  EXPECT_NE(refused("drive_fault:3@1").find("drive_fault needs '=VALUE'"), std::string::npos);
  EXPECT_NE(refused("drive_fault:3=0x10000@1").find("0x0001..0xFFFF"), std::string::npos);
  EXPECT_NE(refused("drive_fault:3=0@1").find("0x0001..0xFFFF"), std::string::npos);
  EXPECT_NE(refused("drive_fault:3=abc@1").find("value 'abc' is not an integer"), std::string::npos);
  EXPECT_NE(refused("drop_tx:1=0@1").find("every n-th frame"), std::string::npos);
  EXPECT_NE(refused("delay_tx:1=0@1").find("microseconds"), std::string::npos);
  EXPECT_NE(refused("encoder_jump:1=0@1").find("non-zero"), std::string::npos);
  EXPECT_NE(refused("block:2@1").find("takes no drive"), std::string::npos);
  EXPECT_NE(refused("silence@-1").find("in [0, 1e6]"), std::string::npos);
  // Past 2^63 ns the rig's int64 time overflowed and the plant never advanced.
  for (const char* t : {"silence:1@1e10", "silence:1@9.3e9", "silence:1@1e308", "silence:1@1000001"})
    EXPECT_NE(refused(t).find("in [0, 1e6]"), std::string::npos) << t;
  EXPECT_NE(refused("clear:1=drive_fault@1").find("fault reset"), std::string::npos);
  EXPECT_NE(refused("clear:1=nonsense@1").find("'nonsense' is not a kind"), std::string::npos);
  // Every message shows the accepted form.
  EXPECT_NE(refused("@1").find("KIND[:DRIVE][=VALUE]@SECONDS"), std::string::npos);
}

TEST(FaultSchedule, SortedStableAndBounded) {
  sim::FaultSchedule s;
  EXPECT_TRUE(s.add(ok("silence:1@2")));
  EXPECT_TRUE(s.add(ok("silence:2@1")));
  EXPECT_TRUE(s.add(ok("silence:3@2")));
  EXPECT_TRUE(s.add(ok("silence:4@0.5")));
  ASSERT_EQ(s.size(), 4U);
  EXPECT_EQ(s[0].drive, 4);
  EXPECT_EQ(s[1].drive, 2);
  EXPECT_EQ(s[2].drive, 1);  // equal times keep their order
  EXPECT_EQ(s[3].drive, 3);
  while (s.size() < sim::FaultSchedule::kCapacity) ASSERT_TRUE(s.add(ok("block@9")));
  EXPECT_FALSE(s.add(ok("block@9")));
  EXPECT_EQ(s.size(), sim::FaultSchedule::kCapacity);
}

// ---- plant.faults in the config ----------------------------------------------------------

namespace {

std::string palida_text() {
  std::ifstream f(PKMD_SOURCE_DIR "/config/palida.yaml");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The config with `faults_yaml` (lines indented for the plant section) inserted right after
// "plant:"; line_of_first gets the 1-based line of its first line.
std::string with_faults(const std::string& faults_yaml, int* line_of_first = nullptr) {
  std::string t = palida_text();
  const auto pos = t.find("\nplant:\n");
  EXPECT_NE(pos, std::string::npos);
  const auto insert = pos + 8;
  if (line_of_first) *line_of_first = 1 + static_cast<int>(std::count(t.begin(), t.begin() + insert, '\n'));
  t.insert(insert, faults_yaml);
  return t;
}

// "file:line" (append(): GCC 12 warns falsely on operator+ with a literal, -Wrestrict).
std::string at_line(const char* file, int line) {
  std::string s(file);
  s.append(":").append(std::to_string(line));
  return s;
}

std::string config_error(const std::string& text) {
  try {
    (void)parse_system_config(text, "faults.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted";
  return {};
}

}  // namespace

TEST(PlantFaultsYaml, ParsedSortedIntoTheConfig) {
  const auto cfg = parse_system_config(with_faults("  faults:\n"
                                                   "    - {at: 1.5, kind: drive_fault, drive: 3, value: 0x2310}\n"
                                                   "    - {at: 0.8, kind: silence, drive: 2}\n"
                                                   "    - {at: 2.0, kind: clear, drive: 2, value: silence}\n"
                                                   "    - {at: 2.0, kind: block}\n"
                                                   "    - {at: 3, kind: drop_tx, value: 4}\n"
                                                   "    - {at: 4, kind: clear}\n"),
                                       "faults.yaml");
  ASSERT_EQ(cfg.faults.size(), 6U);
  EXPECT_EQ(sim::format_fault(cfg.faults[0]), "silence:2@0.8");
  EXPECT_EQ(sim::format_fault(cfg.faults[1]), "drive_fault:3=0x2310@1.5");
  EXPECT_EQ(sim::format_fault(cfg.faults[2]), "clear:2=silence@2");
  EXPECT_EQ(sim::format_fault(cfg.faults[3]), "block@2");
  EXPECT_EQ(sim::format_fault(cfg.faults[4]), "drop_tx=4@3");
  EXPECT_EQ(sim::format_fault(cfg.faults[5]), "clear@4");
  // Absent: none.
  EXPECT_TRUE(parse_system_config(palida_text(), "palida.yaml").faults.empty());
}

TEST(PlantFaultsYaml, ErrorsNameFileLineAndKey) {
  int line = 0;
  std::string e =
      config_error(with_faults("  faults:\n"
                               "    - {at: 1, kind: silence}\n"
                               "    - {at: 1, kind: meltdown}\n",
                               &line));
  EXPECT_NE(e.find(at_line("faults.yaml", line + 2)), std::string::npos) << e;
  EXPECT_NE(e.find("plant.faults[1].kind"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown fault kind 'meltdown'"), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {at: 1, kind: drive_fault, drive: 2}\n", &line));
  EXPECT_NE(e.find("plant.faults[0].value"), std::string::npos) << e;
  EXPECT_NE(e.find(at_line("faults.yaml", line + 1)), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {at: 1, kind: drive_fault, drive: 2, value: 0x1FFFF}\n"));
  EXPECT_NE(e.find("plant.faults[0].value"), std::string::npos) << e;
  EXPECT_NE(e.find("0x0001..0xFFFF"), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {at: 1, kind: silence, drive: 6}\n"));
  EXPECT_NE(e.find("plant.faults[0].drive"), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {at: -1, kind: silence}\n"));
  EXPECT_NE(e.find("plant.faults[0].at"), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {kind: silence}\n"));
  EXPECT_NE(e.find("plant.faults[0].at"), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {at: 1, kind: silence, value: 3}\n"));
  EXPECT_NE(e.find("silence takes no value"), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {at: 1, kind: block, drive: 1}\n"));
  EXPECT_NE(e.find("plant.faults[0].drive"), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {at: 1, kind: clear, value: drive_fault}\n"));
  EXPECT_NE(e.find("fault reset"), std::string::npos) << e;

  e = config_error(with_faults("  faults:\n    - {at: 1, kind: silence, drvie: 1}\n"));
  EXPECT_NE(e.find("drvie"), std::string::npos) << e;
}
