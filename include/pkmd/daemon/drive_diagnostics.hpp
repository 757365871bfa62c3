// SPDX-License-Identifier: Apache-2.0
#pragma once
// Each drive's field-bus status as the supervisor may see it (`pkmctl drives`): identity,
// start-up phase, CiA 402 state, NMT state and heartbeat age, EMCY, error register, counters.
// The master's DriveStatus belongs to the RT thread; the supervisor reading it would be a data
// race. So the RT side copies it, every kDiagnosticsEveryCycles cycles, into a plain snapshot
// published through a seqlock (rt/seqlock.hpp), and the supervisor copies the last one out.
//
// Sides (as rt::TimingStats):
//   RT thread (one): recordFromRT() per drive, then publishFromRT(). No allocation, no lock,
//                    no system call: a fixed array of kMaxDiagnosedDrives statuses.
//   non-RT (any):    snapshotFromNonRT(), never torn. drives_report() turns it into the
//                    `drives` reply, off the RT path.
//
// Publishing costs one copy of the statuses (about 2.5 KiB, 330 word stores) every 10 ms at
// 2 kHz: well under a microsecond, a few hundredths of a percent of the cycle.
#include <array>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <string>

#include "pkmd/canopen/master.hpp"
#include "pkmd/rt/seqlock.hpp"

namespace pkmd {
struct SystemConfig;
}

namespace pkmd::daemon {

inline constexpr std::size_t kMaxDiagnosedDrives = 16;        // the machine has 6; more are counted, not kept
inline constexpr std::uint64_t kDiagnosticsEveryCycles = 20;  // [cycles]: 10 ms at 2 kHz

struct DriveDiagnosticsSnapshot {
  std::uint64_t publications = 0;  // publishFromRT() calls so far; 0: nothing published yet
  std::uint64_t cycle = 0;         // RT cycle of the copy [cycles since start]
  std::int64_t time_ns = 0;        // its machine time [ns] (the cycle's t_k)
  canopen::MasterPhase phase = canopen::MasterPhase::idle;
  std::size_t drive_count = 0;  // drives the bus has (may exceed kMaxDiagnosedDrives)
  std::size_t count = 0;        // of them in `drives` (min(drive_count, kMaxDiagnosedDrives))
  std::array<canopen::DriveStatus, kMaxDiagnosedDrives> drives{};
};

class DriveDiagnostics {
 public:
  DriveDiagnostics() noexcept = default;

  // RT thread. Drive j's status for the next publication (j >= kMaxDiagnosedDrives: ignored).
  void recordFromRT(std::size_t j, const canopen::DriveStatus& s) noexcept {
    if (j < acc_.drives.size()) acc_.drives[j] = s;
  }
  // RT thread. Publish the statuses recorded for drives 0..drive_count-1 as of `cycle` at
  // time_ns [ns, machine time], with the master's phase.
  void publishFromRT(std::size_t drive_count, canopen::MasterPhase phase, std::uint64_t cycle,
                     std::int64_t time_ns) noexcept {
    ++acc_.publications;
    acc_.cycle = cycle;
    acc_.time_ns = time_ns;
    acc_.phase = phase;
    acc_.drive_count = drive_count;
    acc_.count = drive_count < kMaxDiagnosedDrives ? drive_count : kMaxDiagnosedDrives;
    published_.write(acc_);
  }

  // Any non-RT thread. The last published snapshot, never torn (publications 0: none yet).
  DriveDiagnosticsSnapshot snapshotFromNonRT() const noexcept { return published_.read(); }

 private:
  rt::Seqlock<DriveDiagnosticsSnapshot> published_;
  DriveDiagnosticsSnapshot acc_;  // the RT thread's own
};

// What an EMCY error code means: the project's codes (canopen/emcy.hpp) by name, any other by
// its class (CiA 301 Table 21, CiA 402). Never null.
const char* emcy_meaning(std::uint16_t code) noexcept;
// "not-seen", "alive", "timed-out".
const char* heartbeat_name(canopen::HeartbeatStatus s) noexcept;
// 0x%0*X: the value as the objects' hex strings ("0x0000504B" for digits 8).
std::string hex(std::uint32_t value, int digits);

// The data part of the `drives` reply (protocol.hpp): every drive of cfg.can.drives, each with
// its configured place (node, bus name, EDS) and the snapshot's status of it (the defaults
// while nothing is published yet). Off the RT path.
nlohmann::json drives_report(const DriveDiagnosticsSnapshot& snap, const SystemConfig& cfg);

}  // namespace pkmd::daemon
