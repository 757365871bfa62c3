// SPDX-License-Identifier: Apache-2.0
#pragma once
// Commissioning of one drive: the SDO sequence start-up runs on it, derived once, off the
// cycle, from the drive's configuration (bus_config.hpp) and its device description (eds.hpp),
// run by the master step by step (master.hpp) and listed by `pkmd --check`.
//
// The sequence, in this order (CiA 301 / CiA 402; each write is read back and compared):
//  1. device type 0x1000 (profile 402 in its low word) and identity 0x1018:1/:2;
//  2. per PDO, by the CiA 301 mapping procedure: COB-ID with bit 31 set (not valid),
//     transmission type, inhibit time / event timer, mapping count 0, the entries, the count,
//     COB-ID valid. The roles sit in fixed PDOs: position tpdo = TPDO1 (0x1800/0x1A00,
//     synchronous, every SYNC), status_tpdo = TPDO2 (0x1801/0x1A01, event-driven, with the
//     inhibit time and event timer), rpdo = RPDO1 (0x1400/0x1600, synchronous: acts at the
//     next SYNC; its event timer is the drive's deadline for it), control_rpdo = RPDO2
//     (0x1401/0x1601, acts on reception). Every other PDO the EDS describes is switched off;
//  3. mode of operation 0x6060 = 10 (cyclic synchronous torque), then 0x6061 polled until it
//     shows 10 (bounded);
//  4. current scaling and limits: 0x6075 rated current (written where writable, else checked),
//     0x6073 max current and 0x6072 max torque (per mille of rated) raised to the peak current;
//     polarity 0x607E = 0 where the drive has it (pkmd applies the mounting's direction and
//     offset itself, DriveConfig::direction / position_offset);
//  5. supervision of the master: consumer heartbeat 0x1016:1 (pkmd's node id and the consumer
//     time), abort connection option 0x6007, communication cycle period 0x1006 and
//     interpolation time period 0x60C2 where the drive has them, SYNC counter 0x1019;
//  6. the drive's heartbeat 0x1017 (the master supervises it from then on);
//  7. the config's own object writes (`commissioning:`), in their order;
//  8. the statusword 0x6041, read by SDO: a drive need not send its event TPDO on entering
//     operational, and the first controlword must answer the state it is in.
// With an EDS every value start-up writes (derived or configured) must fit the object's type
// and lie within its LowLimit/HighLimit, and every value it checks (identity, a read-only
// rated current) must be the EDS's DefaultValue on a loopback bus, whose emulated drive is its
// EDS (`error`, with the config key in `error_key`); on a real bus a check that differs from
// the EDS's default is a warning in `notes` (one EDS may serve several products; the drive
// itself is checked at start-up).
// Without an EDS the drive is taken for a CiA 301/402 device with the objects above (the
// emulated family A has them all); with one, objects it lacks are left out where optional
// (said in `notes`) and refused where pkmd relies on them (`error`).
//
// COB-IDs are compared without bit 30 (RTR allowed), which real drives set as they like.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pkmd/canopen/bus_config.hpp"

namespace pkmd::canopen {

enum class StartupError : std::uint8_t {
  none,
  sdo_timeout,
  sdo_abort,        // abort code in DriveStatus::sdo_abort_code
  sdo_protocol,     // a response that did not fit the request
  vendor_mismatch,  // read value in DriveStatus::value_read
  product_mismatch,
  device_type_mismatch,  // 0x1000 is not a CiA 402 device
  value_mismatch,        // a checked object (e.g. a read-only rated current) differs from the config
  readback_mismatch,     // a written object read back another value
  mode_not_accepted,     // 0x6061 did not show 10 within the time allowed
  boot_timeout,          // no boot-up after the reset communication
  send_failed,           // the transport refused the request
  rebooting,             // the drive reset itself again and again while it was being configured
  bad_plan,              // the plan could not be derived (CommissioningPlan::error)
};
const char* to_string(StartupError e) noexcept;

enum class StepKind : std::uint8_t {
  check,            // upload; (value read & mask) must equal value
  read,             // upload, recorded (identity when not checked)
  write,            // download value, then upload: must read back equal (& mask)
  poll,             // upload until (value & mask) == value, within MasterOptions::poll_timeout_ns
  read_statusword,  // upload 0x6041, handed to the CiA 402 state machine
};
const char* to_string(StepKind k) noexcept;

struct CommissioningStep {
  StepKind kind = StepKind::write;
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t size = 4;  // [bytes] 1..4
  std::uint32_t value = 0;
  std::uint32_t mask = 0xFFFFFFFF;
  StartupError mismatch = StartupError::readback_mismatch;  // what a wrong value is
  bool arms_heartbeat = false;                              // after it the drive produces heartbeats (0x1017)
  const char* what = "";                                    // the object's name, static
  std::string source;  // where the value comes from: a config key, "CiA 402", "EDS default"
};

struct CommissioningPlan {
  std::vector<CommissioningStep> steps;
  std::vector<std::string> notes;  // what was left out and why
  std::string error;               // non-empty: the drive cannot be commissioned as configured
  std::string error_key;           // the config key the error is about ("can.drives[0].rated_current"), or ""
};

// The plan of drive j of the layout (its EDS: layout.commissioning[j].eds_data, may be null).
CommissioningPlan build_commissioning_plan(const BusLayout& layout, std::size_t j);

// One line: "write 0x1800:01 = 0x80000181 TPDO1 COB-ID (not valid)  [can.drives[0].tpdo]".
std::string describe(const CommissioningStep& s);

}  // namespace pkmd::canopen
