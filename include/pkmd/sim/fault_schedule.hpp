// SPDX-License-Identifier: Apache-2.0
#pragma once
// Fault injection on a timetable: what the rig (plant_rig.hpp) does to its drives, its plant
// and its buses, and when. Plain data plus parsing; no dependency on the drivers or the plant,
// so the config loader (system floor) can fill it.
//
// Time base. `at` is in seconds since the rig's power_on(), measured on the `now` the rig is
// stepped with: in lockstep (tests, pkmd's in-process plant) that is machine time (cycle
// index x period), so an entry fires at a determined cycle; in pkm-plant it is the monotonic
// clock from the moment pkm-plant powered its drives on. Power-on rather than the first SYNC,
// so that faults during start-up (a drive silent before NMT start, a bus off at boot) can be
// scheduled too. An entry fires on the first rig step with now - power_on >= at, before the
// drives process what arrived in that step.
//
// Kinds (drive: 0..5, or -1 = every drive; value as stated):
//   drive_fault    the drive faults: output off, CiA 402 fault, EMCY with value as the code
//                  (0x0001..0xFFFF; the error register gets the code's class bit). Latched in
//                  the drive until the master's fault reset, as on a real drive.
//   stuck_encoder  the encoder keeps reporting its last latched count (no value).
//   encoder_jump   value counts (non-zero, |value| < 2^31) added to the encoder once; the
//                  offset stays until cleared.
//   drop_tx        the drive drops every value-th frame it sends (value >= 1).
//   delay_tx       the drive holds every frame value microseconds (1..100000) before sending.
//   corrupt_tx     every value-th frame the drive sends has a wrong length (value >= 1).
//   silence        the drive sends nothing (no value).
//   bus_off        the drive's bus goes bus-off (every node on it; loopback buses only: a
//                  kernel CAN bus cannot be switched off from user space) (no value).
//   block          mechanical collision: the platform is clamped where it is (plant.block);
//                  no drive index (the platform is one body) (no value).
//   clear          undo a kind on the drive(s): value = the kind (stuck_encoder, encoder_jump,
//                  drop_tx, delay_tx, corrupt_tx, silence, bus_off, block) or -1 = all of them.
//                  A drive fault is not cleared here: the master resets it.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace pkmd::sim {

enum class FaultKind : std::uint8_t {
  drive_fault,
  stuck_encoder,
  encoder_jump,
  drop_tx,
  delay_tx,
  corrupt_tx,
  silence,
  bus_off,
  block,
  safe_torque_off,
  clear,
};
inline constexpr std::size_t kFaultKindCount = 11;
inline constexpr int kAllDrives = -1;
inline constexpr int kMaxDrive = 5;
// Latest time a fault may be scheduled at [s since power-on].
inline constexpr double kMaxFaultTime = 1e6;

const char* to_string(FaultKind k) noexcept;
std::optional<FaultKind> fault_kind_from_string(std::string_view name) noexcept;
// "drive_fault, stuck_encoder, ..." for messages.
std::string fault_kind_names();
// Whether the kind takes a value (drive_fault, encoder_jump, drop_tx, delay_tx, corrupt_tx;
// clear takes an optional kind name).
bool fault_kind_takes_value(FaultKind k) noexcept;

struct FaultEntry {
  double at = 0.0;  // [s] since power-on
  FaultKind kind = FaultKind::drive_fault;
  int drive = kAllDrives;  // 0..5, or -1 = every drive
  std::int64_t value = 0;  // see the kinds above; for clear: static_cast<int>(kind) or -1
};

// Empty when the entry is valid; else why (naming the kind, the drive or the value).
std::string check_fault(const FaultEntry& e);

// The command-line form KIND[:DRIVE][=VALUE]@T, e.g. "drive_fault:3=0x2310@1.5",
// "silence:2@0.8", "block@2", "clear:3=silence@2.5". VALUE is decimal or 0x-hex, or a kind
// name for clear; T in seconds. DRIVE omitted = every drive.
struct FaultParse {
  bool ok = false;
  FaultEntry entry;
  std::string error;  // quotes the spec and says what is wrong and what is accepted
};
FaultParse parse_fault_spec(std::string_view spec);
// The entry back in the command-line form (for logs and summaries).
std::string format_fault(const FaultEntry& e);

// A fixed-capacity list kept sorted by time (entries with equal times keep their order of
// addition). Filled off the RT path; read by the rig's step without allocating.
class FaultSchedule {
 public:
  static constexpr std::size_t kCapacity = 64;

  // false when full (the entry is not added). The entry should have passed check_fault().
  bool add(const FaultEntry& e) noexcept;
  void clear() noexcept { size_ = 0; }

  std::size_t size() const noexcept { return size_; }
  bool empty() const noexcept { return size_ == 0; }
  const FaultEntry& operator[](std::size_t i) const noexcept { return entries_[i]; }
  const FaultEntry* begin() const noexcept { return entries_.data(); }
  const FaultEntry* end() const noexcept { return entries_.data() + size_; }

 private:
  std::array<FaultEntry, kCapacity> entries_{};
  std::size_t size_ = 0;
};

}  // namespace pkmd::sim
