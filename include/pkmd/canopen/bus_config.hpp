// SPDX-License-Identifier: Apache-2.0
#pragma once
// Configuration of the field buses and of each drive's CANopen face: which bus, which node
// id, which PDO identifiers and byte layouts, what identity to expect, in what unit the
// current is written. Plain data filled by the YAML loader (bus_config_yaml.hpp) or by
// default_bus_layout(); validated once off the RT path (validate_layout); the master and
// the emulated drives are built from the same structs, so they cannot disagree.
//
// Current unit. CiA 402's target in cyclic synchronous torque mode (0x6060 = 10) is 0x6071
// "target torque", INTEGER16 in per mille of the rated torque; for a linear motor force and
// torque are proportional to current, so per mille of rated torque = per mille of rated
// current (0x6075). With a rated current of ~10 A that quantises the command to 10 mA (1 N
// at 100 N/A). The default layout therefore writes the target current in mA (INTEGER16,
// +-32.767 A, covering the 25 A peak with 1 mA resolution) through the manufacturer-specific
// object 0x2071 (objects.hpp); CurrentUnit::per_mille_rated with object 0x6071 is the
// standard alternative, selected per drive in the config.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "pkmd/canopen/pdo.hpp"

#include "pkmd/drivers/bus_spec.hpp"

namespace pkmd::canopen {

// The spec grammar is the drivers' (drivers/bus_spec.hpp): a config is refused on load, and by
// `pkmd --check`, rather than when the daemon opens its buses.
using drivers::BusKind;
using drivers::BusSpec;
using drivers::BusSpecParse;
using drivers::parse_bus_spec;

struct BusConfig {
  std::string name = "can0";               // how logs, budget and telemetry name the bus
  std::string spec = "loopback:can0";      // transport: "loopback", "loopback:NAME", "socketcan:IFNAME"
  double bitrate = 1.0e6;                  // nominal (arbitration) bit rate [bit/s]; set on the
                                           // interface by `ip link`, used here for the budget
  bool fd = false;                         // CAN FD frames allowed on this bus
  double data_bitrate = 0.0;               // FD data-phase bit rate [bit/s]; 0 = no bit-rate switch
  double load_limit = 0.70;                // refused above this worst-case load [fraction of a cycle]
  std::uint8_t sync_counter_overflow = 0;  // SYNC counter (0x1019): 0 = none, 2..240
};

enum class CurrentUnit : std::uint8_t {
  milliamp,         // INTEGER16 [mA], manufacturer object (default 0x2071)
  per_mille_rated,  // INTEGER16 [per mille of rated current], 0x6071 target torque
};
const char* to_string(CurrentUnit u) noexcept;

struct Identity {
  std::uint32_t vendor_id = 0x0000504B;     // 0x1018:1 expected; the emulated drive's by default
  std::uint32_t product_code = 0x00000402;  // 0x1018:2 expected
  bool check = true;                        // compare at start-up (false: read and report only)
};

struct DriveConfig {
  std::uint8_t node_id = 1;  // CANopen node id, 1..127, unique on its bus
  std::size_t bus = 0;       // index into BusLayout::buses
  PdoMapping tpdo;           // cyclic, sent by the drive on every SYNC: position 0x6064
  PdoMapping status_tpdo;    // event-driven (on change): statusword 0x6041
  PdoMapping rpdo;           // cyclic, applied on the next SYNC: target current; may be
                             // shared with the bus's other drives (same COB-ID, dummies)
  PdoMapping control_rpdo;   // event-driven (sent by the master on change): controlword 0x6040
  Identity identity;
  CurrentUnit current_unit = CurrentUnit::milliamp;
  std::uint16_t current_object = 0x2071;    // object the current goes to: 0x2071 [mA] or 0x6071 [per mille]
  double rated_current = 10.0;              // [A]; the per-mille reference (0x6075)
  std::uint16_t heartbeat_period_ms = 20;   // producer time written to the drive's 0x1017 [ms]
  std::uint16_t heartbeat_timeout_ms = 60;  // consumer time: lost after this silence [ms]
  // Mounting, applied by pkmd (the drive's own polarity 0x607E is set to 0 where it has one):
  // strut counts = direction x drive counts + position_offset; the drive's current =
  // direction x the strut's. A drive whose encoder and force point against the strut's
  // extension has direction -1; its offset puts the drive's zero where the strut's is.
  std::int8_t direction = 1;         // +1 or -1
  std::int32_t position_offset = 0;  // [counts of the strut's encoder]
  // What the drive is told to watch and do (commissioning.hpp):
  std::uint16_t master_heartbeat_timeout_ms = 100;  // the drive's consumer time for the master (0x1016) [ms]
  std::int16_t abort_connection_option = 1;         // 0x6007: 0 none, 1 fault, 2 disable voltage, 3 quick stop
  std::uint16_t rpdo_timeout_ms = 50;               // the current RPDO's deadline (0x14xx:5) [ms]; 0 = off
  std::uint16_t status_inhibit_100us = 100;         // statusword TPDO's inhibit time (0x18xx:3) [100 us]: at
                                                    // most one per 10 ms (in CST its bits change with the torque)
  std::uint16_t status_event_ms = 100;              // statusword TPDO's event timer (0x18xx:5) [ms]
  double peak_current = 25.0;  // [A] the machine's peak current (drives.current_limit): the drive's limits
};

// Commissioning of one drive: its device description and the object values start-up writes
// (a concise DCF). Read and checked at load (bus_config_yaml): the objects exist in the EDS,
// may be written, and the values fit their data types and limits.
struct ObjectWrite {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::int64_t value = 0;
};
struct Eds;
struct DriveCommissioning {
  std::string eds;  // the EDS file as read (absolute, or relative to the config file's directory); empty: none
  std::shared_ptr<const Eds> eds_data;  // it, parsed; null: the built-in family A (eds.hpp)
  std::vector<ObjectWrite> writes;      // in the order given
};

// pkmd as the NMT master: the heartbeat it produces on every bus (0x700 + node_id), which
// the drives consume (0x1016) to switch their output off when pkmd falls silent.
struct MasterConfig {
  std::uint8_t node_id = 127;              // 1..127, used by no drive on any bus
  std::uint16_t heartbeat_period_ms = 20;  // [ms]; below every drive's master_heartbeat_timeout_ms
};

struct BusLayout {
  MasterConfig master;
  std::int64_t cycle_period_ns = 500'000;  // the SYNC period written to the drives (0x1006, 0x60C2) [ns]
  std::vector<BusConfig> buses;
  std::vector<DriveConfig> drives;                // drive j drives strut j
  std::vector<DriveCommissioning> commissioning;  // per drive, as drives; empty: no drive has any

  std::size_t drives_on(std::size_t bus) const noexcept;
};

// The architecture note's feasible layout: three 1 Mbit/s buses "can0".."can2" (loopback),
// drive j (node j + 1) on bus j / 2; per drive a 4-byte position TPDO1 (0x180 + node,
// 0x6064 INTEGER32 [counts]), a 2-byte statusword TPDO2 (0x280 + node, event-driven) and a
// 2-byte controlword RPDO2 (0x300 + node, event-driven); per bus ONE 4-byte RPDO1 on
// 0x200 + (first node of the bus) carrying both drives' INTEGER16 currents [mA]:
// first drive [0x2071 16][dummy 16], second drive [dummy 16][0x2071 16].
// Cyclic budget per bus at 2 kHz, 1 Mbit/s: SYNC 55 + 2 x 95 + 95 = 340 bit times = 68 %.
BusLayout default_bus_layout();

// The default per-drive layout of drive j on bus `bus` (used by default_bus_layout and by
// the YAML loader for drives it is not told about). slot: 0 or 1, its half of the shared RPDO.
DriveConfig default_drive(std::uint8_t node_id, std::size_t bus, std::uint32_t shared_rpdo_cob_id, unsigned slot);

// Current conversion between amperes and the drive's INTEGER16 unit (rounded, saturated).
// saturated (optional) is set when |amps| exceeded the INTEGER16 range.
std::int16_t current_to_raw(const DriveConfig& d, double amps, bool* saturated = nullptr) noexcept;
double raw_to_current(const DriveConfig& d, std::int16_t raw) noexcept;  // [A]

// Empty when the layout is consistent; else the first problem, naming bus/drive.
// Checks: names and specs (parse_bus_spec), bit rates and limits in range, node ids valid and unique per
// bus, every PDO valid for its bus (FD only where allowed), the required objects mapped,
// no identifier used twice on a bus except an RPDO shared through dummy mapping (same
// length, non-overlapping objects), no PDO on an NMT/SYNC/EMCY/SDO/heartbeat identifier.
std::string validate_layout(const BusLayout& layout);

}  // namespace pkmd::canopen
