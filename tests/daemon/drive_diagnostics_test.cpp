// SPDX-License-Identifier: Apache-2.0
// The drives' status as the RT side publishes it for `pkmctl drives` (drive_diagnostics.hpp):
// the copy a reader gets is what was recorded, never torn while the writer publishes, and
// publishing allocates nothing and takes no lock; the reply built from it names every field
// as protocol.hpp says, and the EMCY codes by their meaning.
#include "pkmd/daemon/drive_diagnostics.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "lock_counter.hpp"
#include "pkmd/system/system_config.hpp"

using namespace pkmd;
using namespace pkmd::daemon;
using nlohmann::json;

namespace {

// A status whose every counter is derived from `k` and the drive j: a torn copy shows.
canopen::DriveStatus pattern(std::uint64_t k, std::size_t j) {
  canopen::DriveStatus s;
  s.node_id = static_cast<std::uint8_t>(j + 1);
  s.bus = j / 2;
  s.vendor_id = static_cast<std::uint32_t>(k);
  s.product_code = static_cast<std::uint32_t>(k + j);
  s.sdo_exchanges = static_cast<std::uint32_t>(k * 3);
  s.tpdo_missed = k;
  s.tpdo_late = k + 1;
  s.malformed = k + 2;
  s.heartbeat_age_ns = static_cast<std::int64_t>(k) * 500'000;
  return s;
}

bool matches(const canopen::DriveStatus& s, std::uint64_t k, std::size_t j) {
  const canopen::DriveStatus p = pattern(k, j);
  return s.node_id == p.node_id && s.bus == p.bus && s.vendor_id == p.vendor_id && s.product_code == p.product_code &&
         s.sdo_exchanges == p.sdo_exchanges && s.tpdo_missed == p.tpdo_missed && s.tpdo_late == p.tpdo_late &&
         s.malformed == p.malformed && s.heartbeat_age_ns == p.heartbeat_age_ns;
}

// config/palida.yaml without any drive's EDS named (each the built-in family A).
SystemConfig default_config() {
  SystemConfig cfg = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  cfg.can.commissioning.clear();
  return cfg;
}

}  // namespace

TEST(DriveDiagnostics, NothingBeforeTheFirstPublication) {
  const DriveDiagnostics d;
  const DriveDiagnosticsSnapshot s = d.snapshotFromNonRT();
  EXPECT_EQ(s.publications, 0u);
  EXPECT_EQ(s.count, 0u);
  EXPECT_EQ(s.drive_count, 0u);
}

TEST(DriveDiagnostics, APublicationIsWhatWasRecorded) {
  DriveDiagnostics d;
  for (std::size_t j = 0; j < 6; ++j) d.recordFromRT(j, pattern(7, j));
  d.publishFromRT(6, canopen::MasterPhase::operational, 140, 70'000'000);
  const DriveDiagnosticsSnapshot s = d.snapshotFromNonRT();
  EXPECT_EQ(s.publications, 1u);
  EXPECT_EQ(s.cycle, 140u);
  EXPECT_EQ(s.time_ns, 70'000'000);
  EXPECT_EQ(s.phase, canopen::MasterPhase::operational);
  EXPECT_EQ(s.drive_count, 6u);
  ASSERT_EQ(s.count, 6u);
  for (std::size_t j = 0; j < 6; ++j) EXPECT_TRUE(matches(s.drives[j], 7, j)) << j;
  // The next publication replaces it; a status not recorded again keeps its last value.
  d.recordFromRT(0, pattern(8, 0));
  d.publishFromRT(6, canopen::MasterPhase::operational, 160, 80'000'000);
  const DriveDiagnosticsSnapshot t = d.snapshotFromNonRT();
  EXPECT_EQ(t.publications, 2u);
  EXPECT_EQ(t.cycle, 160u);
  EXPECT_TRUE(matches(t.drives[0], 8, 0));
  EXPECT_TRUE(matches(t.drives[1], 7, 1));
}

TEST(DriveDiagnostics, MoreDrivesThanItHoldsAreCountedNotKept) {
  DriveDiagnostics d;
  for (std::size_t j = 0; j < kMaxDiagnosedDrives + 4; ++j) d.recordFromRT(j, pattern(1, j));  // beyond: ignored
  d.publishFromRT(kMaxDiagnosedDrives + 4, canopen::MasterPhase::starting, 0, 0);
  const DriveDiagnosticsSnapshot s = d.snapshotFromNonRT();
  EXPECT_EQ(s.drive_count, kMaxDiagnosedDrives + 4);
  EXPECT_EQ(s.count, kMaxDiagnosedDrives);
  EXPECT_TRUE(matches(s.drives[kMaxDiagnosedDrives - 1], 1, kMaxDiagnosedDrives - 1));
}

TEST(DriveDiagnostics, PublishingAllocatesNothingAndTakesNoLock) {
  DriveDiagnostics d;
  test::AllocationScope a;
  test::LockScope l;
  for (std::uint64_t k = 0; k < 1000; ++k) {
    for (std::size_t j = 0; j < 6; ++j) d.recordFromRT(j, pattern(k, j));
    d.publishFromRT(6, canopen::MasterPhase::operational, k * kDiagnosticsEveryCycles, 0);
  }
  EXPECT_EQ(a.count(), 0u);
  if (test::counts_locks()) {  // (not countable under ASan)
    EXPECT_EQ(l.count(), 0u);
  }
}

// The RT thread publishing as fast as it can, a supervisor reading: every copy is one
// publication's, whole (each drive's fields from the same k), and never older than the last.
TEST(DriveDiagnostics, AReaderNeverSeesATornSnapshot) {
  DriveDiagnostics d;
  constexpr std::uint64_t kPublications = 50'000;
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> torn{0}, backwards{0}, reads{0};
  std::thread reader([&] {
    std::uint64_t last = 0;
    while (!done.load(std::memory_order_acquire)) {
      const DriveDiagnosticsSnapshot s = d.snapshotFromNonRT();
      reads.fetch_add(1, std::memory_order_relaxed);
      if (s.publications == 0) continue;
      const std::uint64_t k = s.cycle;
      for (std::size_t j = 0; j < s.count; ++j)
        if (!matches(s.drives[j], k, j)) torn.fetch_add(1, std::memory_order_relaxed);
      if (s.publications != k + 1) torn.fetch_add(1, std::memory_order_relaxed);
      if (k < last) backwards.fetch_add(1, std::memory_order_relaxed);
      last = k;
    }
  });
  for (std::uint64_t k = 0; k < kPublications; ++k) {
    for (std::size_t j = 0; j < 6; ++j) d.recordFromRT(j, pattern(k, j));
    d.publishFromRT(6, canopen::MasterPhase::operational, k, 0);
  }
  done.store(true, std::memory_order_release);
  reader.join();
  EXPECT_EQ(torn.load(), 0u);
  EXPECT_EQ(backwards.load(), 0u);
  EXPECT_GT(reads.load(), 0u);
  EXPECT_EQ(d.snapshotFromNonRT().cycle, kPublications - 1);
}

TEST(DriveDiagnostics, EmcyCodesByNameThenByClass) {
  EXPECT_STREQ(emcy_meaning(0x0000), "error reset or no error");
  EXPECT_STREQ(emcy_meaning(0x8130), "life guard or heartbeat error");
  EXPECT_STREQ(emcy_meaning(0x8110), "CAN overrun: a frame was lost");
  EXPECT_STREQ(emcy_meaning(0x8250), "RPDO timeout");
  EXPECT_STREQ(emcy_meaning(0x4200), "device temperature");
  // Not named: the class of the high byte, else of the high nibble.
  EXPECT_STREQ(emcy_meaning(0x2310), "current, device output side");
  EXPECT_STREQ(emcy_meaning(0x3210), "voltage inside the device");
  EXPECT_STREQ(emcy_meaning(0x8611), "control (e.g. following error)");
  EXPECT_STREQ(emcy_meaning(0x5530), "device hardware");
  EXPECT_STREQ(emcy_meaning(0xFF01), "additional functions / device specific");
  for (std::uint32_t c = 0; c <= 0xFFFF; c += 0x0101) EXPECT_NE(emcy_meaning(static_cast<std::uint16_t>(c)), nullptr);
  EXPECT_STREQ(emcy_meaning(0xA000), "unknown class");
}

TEST(DriveDiagnostics, HeartbeatNamesAndHex) {
  EXPECT_STREQ(heartbeat_name(canopen::HeartbeatStatus::not_seen), "not-seen");
  EXPECT_STREQ(heartbeat_name(canopen::HeartbeatStatus::alive), "alive");
  EXPECT_STREQ(heartbeat_name(canopen::HeartbeatStatus::timed_out), "timed-out");
  EXPECT_EQ(hex(0x504B, 8), "0x0000504B");
  EXPECT_EQ(hex(0x0237, 4), "0x0237");
  EXPECT_EQ(hex(0, 2), "0x00");
}

// Before the RT side published anything: every configured drive, its place, and every status
// key null (present: a client reads one shape).
TEST(DrivesReport, BeforeThePublicationEveryKeyIsThereAndNull) {
  const SystemConfig cfg = default_config();
  const json r = drives_report(DriveDiagnosticsSnapshot{}, cfg);
  EXPECT_TRUE(r["cycle"].is_null());
  EXPECT_TRUE(r["time_s"].is_null());
  EXPECT_TRUE(r["bus_phase"].is_null());
  EXPECT_DOUBLE_EQ(r.value("published_every_ms", 0.0), 10.0);  // 20 cycles at 2 kHz
  ASSERT_EQ(r["drives"].size(), cfg.can.drives.size());
  for (std::size_t j = 0; j < cfg.can.drives.size(); ++j) {
    const json& d = r["drives"][j];
    EXPECT_EQ(d["index"], j);
    EXPECT_EQ(d["drive"], j + 1);
    EXPECT_EQ(d["node_id"], cfg.can.drives[j].node_id);
    EXPECT_EQ(d["bus"], cfg.can.buses[cfg.can.drives[j].bus].name);
    EXPECT_EQ(d["eds"], "built-in (family A)");
    for (const char* k : {"vendor_id", "state", "nmt", "heartbeat", "heartbeat_age_ms", "last_emcy", "tpdo_missed"}) {
      ASSERT_TRUE(d.contains(k)) << k;
      EXPECT_TRUE(d[k].is_null()) << k;
    }
  }
}

TEST(DrivesReport, EveryFieldFromTheSnapshot) {
  SystemConfig cfg = default_config();
  cfg.can.commissioning.resize(cfg.can.drives.size());  // every EDS empty but drive 2's
  cfg.can.commissioning[1].eds = "/etc/pkmd/eds/drive.eds";
  DriveDiagnosticsSnapshot snap;
  snap.publications = 3;
  snap.cycle = 4000;
  snap.time_ns = 2'000'000'000;
  snap.phase = canopen::MasterPhase::operational;
  snap.drive_count = snap.count = cfg.can.drives.size();
  canopen::DriveStatus& a = snap.drives[0];
  a.node_id = 1;
  a.vendor_id = 0x504B;
  a.product_code = 0x402;
  a.startup = canopen::StartupPhase::ready;
  a.state = canopen::Cia402State::operation_enabled;
  a.statusword = 0x1237;
  a.nmt = canopen::NmtState::operational;
  a.heartbeat = canopen::HeartbeatStatus::alive;
  a.heartbeat_age_ns = 14'500'000;
  a.sdo_exchanges = 73;
  a.tpdo_missed = 2;
  a.tpdo_late = 1;
  a.malformed = 5;
  a.boot_ups = 1;
  a.recommissioned = 1;
  canopen::DriveStatus& b = snap.drives[1];  // a fault: a latched EMCY, then a bus condition after it
  b.startup = canopen::StartupPhase::failed;
  b.startup_error = canopen::StartupError::sdo_timeout;
  b.state = canopen::Cia402State::fault;
  b.emcy_latched = true;
  b.emcy_code = 0x2310;
  b.emcy_count = 2;
  b.emcy_informational = 1;
  b.last_emcy_code = 0x8120;
  b.error_register = 0x13;
  const json r = drives_report(snap, cfg);
  EXPECT_EQ(r["cycle"], 4000);
  EXPECT_DOUBLE_EQ(r.value("time_s", 0.0), 2.0);
  EXPECT_EQ(r["bus_phase"], "operational");
  const json& d = r["drives"][0];
  EXPECT_EQ(d["vendor_id"], "0x0000504B");
  EXPECT_EQ(d["product_code"], "0x00000402");
  EXPECT_EQ(d["startup"], "ready");
  EXPECT_TRUE(d["startup_error"].is_null());
  EXPECT_EQ(d["state"], "operation-enabled");
  EXPECT_EQ(d["statusword"], "0x1237");
  EXPECT_EQ(d["nmt"], "operational");
  EXPECT_EQ(d["heartbeat"], "alive");
  EXPECT_DOUBLE_EQ(d.value("heartbeat_age_ms", 0.0), 14.5);
  EXPECT_EQ(d["error_register"], "0x00");
  EXPECT_TRUE(d["last_emcy"].is_null());
  EXPECT_EQ(d["emcy_latched"], false);
  EXPECT_TRUE(d["emcy_latched_code"].is_null());
  EXPECT_EQ(d["sdo_exchanges"], 73);
  EXPECT_EQ(d["tpdo_missed"], 2);
  EXPECT_EQ(d["tpdo_late"], 1);
  EXPECT_EQ(d["malformed"], 5);
  EXPECT_EQ(d["boot_ups"], 1);
  EXPECT_EQ(d["recommissioned"], 1);
  EXPECT_EQ(d["faulted"], true);  // a reset while running is a fault until reset
  EXPECT_EQ(d["eds"], "built-in (family A)");
  const json& e = r["drives"][1];
  EXPECT_EQ(e["eds"], "/etc/pkmd/eds/drive.eds");
  EXPECT_EQ(e["startup"], "failed");
  EXPECT_EQ(e["startup_error"], canopen::to_string(canopen::StartupError::sdo_timeout));
  EXPECT_EQ(e["state"], "fault");
  EXPECT_TRUE(e["nmt"].is_null()) << "no heartbeat yet";
  EXPECT_TRUE(e["heartbeat_age_ms"].is_null());
  EXPECT_EQ(e["heartbeat"], "not-seen");
  EXPECT_EQ(e["error_register"], "0x13");
  ASSERT_TRUE(e["last_emcy"].is_object());
  EXPECT_EQ(e["last_emcy"]["code"], "0x8120");
  EXPECT_EQ(e["last_emcy"]["meaning"], "CAN controller error-passive");
  EXPECT_EQ(e["last_emcy"]["informational"], true);
  EXPECT_EQ(e["emcy_latched"], true);
  EXPECT_EQ(e["emcy_latched_code"], "0x2310");
  EXPECT_EQ(e["emcy_count"], 2);
  EXPECT_EQ(e["emcy_informational"], 1);
  EXPECT_EQ(e["faulted"], true);
}
