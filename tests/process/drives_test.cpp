// SPDX-License-Identifier: Apache-2.0
// `pkmctl drives` through a real pkmd on the default config (loopback buses, the in-process
// plant in lockstep): every drive's identity as read at start-up against the emulated drive's
// EDS in config/eds/ (an independent source: the file the drives are built from, not the
// identity the config has pkmd check), its CiA 402 and NMT state after enable, its heartbeat age on machine time;
// a request while the drives are still being commissioned; an EMCY as the table shows it.
#include <yaml-cpp/yaml.h>

#include <set>

#include "pkmd_process.hpp"

#ifndef PKMD_EDS_DIR
#error "PKMD_EDS_DIR (config/eds/, the emulated drives' EDS files) must be defined by the build"
#endif

namespace pkmd::process_test {
namespace {

// Every key of a drive in the `drives` reply (protocol.hpp), present even when null.
const char* const kDriveKeys[] = {"index",
                                  "drive",
                                  "node_id",
                                  "bus",
                                  "eds",
                                  "vendor_id",
                                  "product_code",
                                  "startup",
                                  "startup_error",
                                  "state",
                                  "statusword",
                                  "nmt",
                                  "heartbeat",
                                  "heartbeat_age_ms",
                                  "error_register",
                                  "last_emcy",
                                  "emcy_latched",
                                  "emcy_latched_code",
                                  "emcy_count",
                                  "emcy_informational",
                                  "boot_ups",
                                  "recommissioned",
                                  "sdo_exchanges",
                                  "tpdo_missed",
                                  "tpdo_late",
                                  "malformed",
                                  "faulted"};

// DefaultValue of [SECTION] in an EDS file (INI), or "" if absent.
std::string eds_default(const std::string& text, const std::string& section) {
  const auto at = text.find("[" + section + "]");
  if (at == std::string::npos) return "";
  std::istringstream in(text.substr(at + section.size() + 2));
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty() && line.front() == '[') break;  // the next section
    if (line.rfind("DefaultValue=", 0) == 0) return line.substr(13);
  }
  return "";
}

// "0x%08X" of an EDS number ("0x0000504B", "20556").
std::string hex8(const std::string& eds_number) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%08lX", std::stoul(eds_number, nullptr, 0));
  return b;
}

// The EDS file a drive's `eds` in the reply names: the built-in ones are config/eds/'s files
// (compiled in), any other a path as the config gives it (relative to the config's directory:
// config/, which the test's copy came from).
std::string eds_file(const std::string& eds) {
  const std::string dir = PKMD_EDS_DIR;
  if (eds == "built-in (family A)") return dir + "/pkmd-emulated-drive.eds";
  if (eds.rfind("builtin:", 0) == 0) return dir + "/" + eds.substr(8);
  if (!eds.empty() && eds.front() == '/') return eds;
  return std::filesystem::path(PKMD_CONFIG).parent_path().string() + "/" + eds;
}

// The drives' heartbeat periods [ms]: can.drives[j].heartbeat_period_ms, 20 where not given
// (canopen::DriveConfig's default); six drives when the config lists none (the default layout).
std::vector<double> heartbeat_periods_ms(const std::string& config_path) {
  const YAML::Node drives = YAML::LoadFile(config_path)["can"]["drives"];
  if (!drives || !drives.IsSequence()) return std::vector<double>(6, 20.0);
  std::vector<double> p;
  for (const auto& d : drives) p.push_back(d["heartbeat_period_ms"] ? d["heartbeat_period_ms"].as<double>() : 20.0);
  return p;
}

class PkmdDrives : public PkmdTest {
 protected:
  // `drives` over a raw connection (fast: no process per poll); {} on no reply.
  json raw_drives() {
    RawClient c(socket_);
    json j = c.request(R"({"cmd":"drives"})", 5s);
    return j.is_object() ? j : json::object();
  }
  json wait_drives(const std::function<bool(const json&)>& pred, std::chrono::milliseconds timeout = 20s) {
    const auto end = Clock::now() + timeout;
    json r;
    while (Clock::now() < end) {
      r = raw_drives();
      if (!r.empty() && pred(r)) return r;
      std::this_thread::sleep_for(20ms);
    }
    return r;
  }
  static bool every_drive(const json& r, const std::function<bool(const json&)>& pred) {
    if (!r.contains("drives") || !r["drives"].is_array() || r["drives"].empty()) return false;
    for (const json& d : r["drives"])
      if (!pred(d)) return false;
    return true;
  }
  static void expect_well_formed(const json& r, std::size_t drives) {
    ASSERT_TRUE(r.value("ok", false)) << r.dump();
    for (const char* k : {"cycle", "time_s", "bus_phase", "published_every_ms", "drives"})
      EXPECT_TRUE(r.contains(k)) << k << ": " << r.dump();
    ASSERT_TRUE(r["drives"].is_array()) << r.dump();
    ASSERT_EQ(r["drives"].size(), drives) << r.dump();
    for (std::size_t j = 0; j < drives; ++j) {
      const json& d = r["drives"][j];
      for (const char* k : kDriveKeys) EXPECT_TRUE(d.contains(k)) << "drive " << j << ": " << k << ": " << d.dump();
      EXPECT_EQ(d.value("index", -1), static_cast<int>(j)) << d.dump();
      EXPECT_EQ(d.value("drive", -1), static_cast<int>(j + 1)) << d.dump();
    }
  }
};

TEST_F(PkmdDrives, EveryDriveIdentifiedEnabledOperationalAndHeard) {
  const std::vector<double> periods = heartbeat_periods_ms(config_);

  ASSERT_NO_FATAL_FAILURE(enable());
  // Published every 10 ms: the enable's drive states show within a publication or two.
  const json r0 = wait_drives([](const json& r) {
    return every_drive(r, [](const json& d) { return d.value("state", "") == "operation-enabled"; });
  });
  const CtlResult res = ctl("--json drives", 15);
  ASSERT_EQ(res.exit_code, 0) << res.describe();
  const json r = res.out_json();
  ASSERT_NO_FATAL_FAILURE(expect_well_formed(r, periods.size())) << r0.dump();
  EXPECT_EQ(r.value("bus_phase", ""), "operational") << r.dump();
  EXPECT_GT(r.value("cycle", 0ULL), 0ULL) << r.dump();
  EXPECT_DOUBLE_EQ(r.value("published_every_ms", 0.0), 10.0) << r.dump();
  std::set<std::pair<std::string, int>> places;
  for (std::size_t j = 0; j < periods.size(); ++j) {
    SCOPED_TRACE("drive " + std::to_string(j + 1));
    const json& d = r["drives"][j];
    // The identity the drive reported at start-up, against the EDS the emulated drive is
    // built from: 0x0000504B and 0x00000402 (family A) or 0x00000403 (family B).
    const std::string path = eds_file(d.value("eds", ""));
    const std::string eds = read_file(path);
    ASSERT_FALSE(eds.empty()) << path << ": " << d.dump();
    const std::string vendor = hex8(eds_default(eds, "1018sub1"));
    const std::string product = hex8(eds_default(eds, "1018sub2"));
    EXPECT_EQ(vendor, "0x0000504B") << path;
    EXPECT_TRUE(product == "0x00000402" || product == "0x00000403") << path << ": " << product;
    EXPECT_EQ(d.value("vendor_id", ""), vendor) << d.dump();
    EXPECT_EQ(d.value("product_code", ""), product) << d.dump();
    EXPECT_EQ(d.value("startup", ""), "ready") << d.dump();
    EXPECT_TRUE(d["startup_error"].is_null()) << d.dump();
    EXPECT_EQ(d.value("state", ""), "operation-enabled") << d.dump();
    EXPECT_EQ(d.value("nmt", ""), "operational") << d.dump();
    EXPECT_EQ(d.value("heartbeat", ""), "alive") << d.dump();
    ASSERT_TRUE(d["heartbeat_age_ms"].is_number()) << d.dump();
    // Machine time (lockstep): the age is the cycle count since the last heartbeat.
    EXPECT_GE(d.value("heartbeat_age_ms", -1.0), 0.0) << d.dump();
    EXPECT_LT(d.value("heartbeat_age_ms", 1e9), 3.0 * periods[j]) << d.dump();
    EXPECT_EQ(d.value("statusword", "").rfind("0x", 0), 0u) << d.dump();
    EXPECT_EQ(d.value("statusword", "").size(), 6u) << d.dump();
    EXPECT_EQ(d.value("error_register", ""), "0x00") << d.dump();
    EXPECT_TRUE(d["last_emcy"].is_null()) << d.dump();
    EXPECT_FALSE(d.value("emcy_latched", true)) << d.dump();
    EXPECT_FALSE(d.value("faulted", true)) << d.dump();
    EXPECT_EQ(d.value("boot_ups", 1), 0) << d.dump();
    EXPECT_GT(d.value("sdo_exchanges", 0), 0) << d.dump();
    EXPECT_EQ(d.value("malformed", 1), 0) << d.dump();
    places.insert({d.value("bus", ""), d.value("node_id", 0)});
  }
  EXPECT_EQ(places.size(), periods.size()) << "every drive its own node on its bus: " << r.dump();

  // The table: a header, then one line per drive.
  const CtlResult human = ctl("drives", 15);
  ASSERT_EQ(human.exit_code, 0) << human.describe();
  std::istringstream in(human.out);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_GE(lines.size(), 2 + periods.size()) << human.out;
  EXPECT_EQ(lines[0].rfind("bus operational, cycle ", 0), 0u) << human.out;
  const std::string& header = lines[1];
  EXPECT_EQ(header.rfind("drive", 0), 0u) << human.out;
  for (const char* col :
       {"node", "bus", "vendor", "product", "startup", "state", "statusword", "nmt", "heartbeat", "age ms", "err reg",
        "last emcy", "latched", "boot-ups", "missed", "late", "malformed", "eds"})
    EXPECT_NE(header.find(col), std::string::npos) << col << "\n" << human.out;
  for (std::size_t j = 0; j < periods.size(); ++j) {
    const std::string& l = lines[2 + j];
    const json& d = r["drives"][j];
    for (const char* k : {"state", "vendor_id", "product_code", "nmt", "heartbeat"})
      EXPECT_NE(l.find(d.value(k, "?")), std::string::npos) << k << ": " << l;
    // Aligned: the last column (the EDS, as long as it is) starts under its header.
    const std::string eds = d.value("eds", "?");
    EXPECT_EQ(l.size() - eds.size(), header.find("eds")) << "\n" << header << "\n" << l;
    EXPECT_EQ(l.substr(l.size() - eds.size()), eds) << l;
  }
  std::cout << "[ measured ] pkmctl drives\n" << human.out;
}

// Drive 1's frames delayed 30 ms from power-on (plant.faults delay_tx): each of its start-up
// SDO exchanges waits for its answer, so its commissioning takes over 2 s of machine time,
// and a request answered meanwhile shows it under way.
class PkmdDrivesDuringStartUp : public PkmdDrives {
 protected:
  static constexpr double kSlowUntilS = 2.0;  // [s] of machine time: commissioning not done before
  std::string adjust_config(std::string text) const override {
    return replace_once(std::move(text), "plant:\n",
                        "plant:\n  faults:\n    - {at: 0.0, kind: delay_tx, drive: 0, value: 30000}\n"
                        "    - {at: 6.0, kind: clear, drive: 0, value: delay_tx}\n");
  }
};

TEST_F(PkmdDrivesDuringStartUp, ARequestBeforeTheDrivesAreUpIsAnsweredWithEveryField) {
  const std::size_t n = heartbeat_periods_ms(config_).size();
  const json first = raw_drives();  // at once: the fixture waited for the socket only
  ASSERT_NO_FATAL_FAILURE(expect_well_formed(first, n));
  std::cout << "[ measured ] first drives reply at machine time " << first["time_s"].dump() << " s, bus "
            << first["bus_phase"].dump() << "\n";
  // Judged on the reply's own machine time, not on how fast this host got the request in.
  if (first["time_s"].is_number() && first["time_s"].get<double>() < kSlowUntilS) {
    EXPECT_EQ(first.value("bus_phase", ""), "starting") << first.dump();
    const std::string s = first["drives"][0].value("startup", "");
    EXPECT_TRUE(s == "waiting for boot-up" || s == "commissioning") << first["drives"][0].dump();
    EXPECT_NE(first["drives"][0].value("state", ""), "operation-enabled") << first.dump();
  }
  // pkmctl's table before the drives are up: no crash, exit 0, a header.
  const CtlResult early = ctl("drives", 15);
  EXPECT_EQ(early.exit_code, 0) << early.describe();
  EXPECT_NE(early.out.find("drive  node"), std::string::npos) << early.describe();
  // And then they come up.
  const json up = wait_drives([](const json& r) { return r.value("bus_phase", "") == "operational"; }, 30s);
  ASSERT_EQ(up.value("bus_phase", ""), "operational") << up.dump() << "\n" << log_excerpt();
  ASSERT_NO_FATAL_FAILURE(expect_well_formed(up, n));
  EXPECT_GE(up.value("time_s", 0.0), kSlowUntilS) << up.dump();
  for (const json& d : up["drives"]) EXPECT_EQ(d.value("startup", ""), "ready") << d.dump();
}

// A drive fault (EMCY 0x2310 from drive 3, plant.faults at 1.5 s of machine time): its code,
// meaning and latch in the reply and under the table.
class PkmdDrivesEmcy : public PkmdDrives {
 protected:
  std::string adjust_config(std::string text) const override {
    return replace_once(std::move(text), "plant:\n",
                        "plant:\n  faults:\n    - {at: 1.5, kind: drive_fault, drive: 2, value: 0x2310}\n");
  }
};

TEST_F(PkmdDrivesEmcy, TheLastEmcyWithItsMeaningAndLatch) {
  const json r = wait_drives([](const json& x) {
    return x.contains("drives") && x["drives"].size() > 2 && x["drives"][2]["last_emcy"].is_object();
  });
  ASSERT_TRUE(r.contains("drives") && r["drives"].size() > 2) << r.dump() << "\n" << log_excerpt();
  const json& d = r["drives"][2];
  ASSERT_TRUE(d["last_emcy"].is_object()) << d.dump() << "\n" << log_excerpt();
  EXPECT_EQ(d["last_emcy"].value("code", ""), "0x2310") << d.dump();
  EXPECT_EQ(d["last_emcy"].value("meaning", ""), "current, device output side") << d.dump();
  EXPECT_FALSE(d["last_emcy"].value("informational", true)) << d.dump();
  EXPECT_TRUE(d.value("emcy_latched", false)) << d.dump();
  EXPECT_EQ(d.value("emcy_latched_code", ""), "0x2310") << d.dump();
  EXPECT_GE(d.value("emcy_count", 0), 1) << d.dump();
  EXPECT_NE(d.value("error_register", "0x00"), "0x00") << d.dump();
  EXPECT_TRUE(d.value("faulted", false)) << d.dump();
  for (std::size_t j : {0u, 1u, 3u, 4u, 5u}) EXPECT_TRUE(r["drives"][j]["last_emcy"].is_null()) << j;

  const CtlResult human = ctl("drives", 15);
  ASSERT_EQ(human.exit_code, 0) << human.describe();
  EXPECT_NE(human.out.find("drive 3 (node 3 on can1): last EMCY 0x2310 current, device output side; latched 0x2310"),
            std::string::npos)
      << human.out;
  std::cout << "[ measured ] pkmctl drives after a drive fault\n" << human.out;
}

}  // namespace
}  // namespace pkmd::process_test
