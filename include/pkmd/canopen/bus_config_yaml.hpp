// SPDX-License-Identifier: Apache-2.0
#pragma once
// The `can:` section of the configuration file -> BusLayout. Off the RT path: it allocates
// and throws pkmd::ConfigError(file, line, key, message) naming the offending key.
//
//   can:
//     master: {node_id: 127, heartbeat_period_ms: 20}  # pkmd's NMT heartbeat on every bus
//     buses:                       # one entry per bus, at least one
//       - name: can0
//         spec: loopback:can0      # required: "loopback", "loopback:NAME" or "socketcan:IFNAME"
//         bitrate: 1000000         # [bit/s] nominal, default 1e6
//         fd: false                # CAN FD allowed, default false
//         data_bitrate: 0          # [bit/s] FD data phase, 0 = no bit-rate switch
//         load_limit: 0.70         # refused above this worst-case load, default 0.70
//         sync_counter_overflow: 0 # SYNC counter: 0 = none, 2..240
//     drives:                      # optional: omitted with exactly three buses = the default
//       - node_id: 1               # layout (drive j, node j + 1, on bus j / 2)
//         bus: can0                # bus name
//         current_unit: mA         # "mA" (default, object 0x2071) or "per_mille" (0x6071)
//         current_object: 0x2071   # optional: the object the current is written to
//         rated_current: 10.0      # [A], the per-mille reference
//         heartbeat_period_ms: 20  # [ms] the drive's heartbeat (written to its 0x1017)
//         heartbeat_timeout_ms: 60 # [ms] lost after this silence
//         identity: {vendor_id: 0x504B, product_code: 0x402, check: true}
//         direction: 1             # -1: the drive's counts and force point against the strut's
//         position_offset: 0       # [counts] added to direction x the drive's counts
//         master_heartbeat_timeout_ms: 100  # the drive's consumer time for pkmd (0x1016); 0: none
//         abort_connection_option: 1        # 0x6007: 0 none, 1 fault, 2 disable voltage, 3 quick stop
//         rpdo_timeout_ms: 50      # the current RPDO's deadline in the drive (0x1400:5); 0: off
//         status_inhibit_100us: 100  # statusword TPDO inhibit time (0x1801:3) [100 us]
//         status_event_ms: 100     # statusword TPDO event timer (0x1801:5) [ms]
//         tpdo:         {cob_id: 0x181, mapping: [{index: 0x6064, subindex: 0, bits: 32}]}
//         status_tpdo:  {cob_id: 0x281, mapping: [{index: 0x6041, bits: 16}]}
//         rpdo:         {cob_id: 0x201, mapping: [{index: 0x2071, bits: 16}, {dummy: 16}]}
//         control_rpdo: {cob_id: 0x301, mapping: [{index: 0x6040, bits: 16}]}
//         eds: eds/drive.eds       # optional: the drive's EDS (CiA 306), relative to the config
//                                  # file's directory; what the PDOs map and start-up writes is
//                                  # checked against it (exists, PDO-mappable, size, access)
//         commissioning:           # optional, needs eds: object values start-up writes, each
//           - {index: 0x2010, subindex: 0, value: 1500, unit: Hz}  # writable, in its type's range
//                                  # and limits; unit (optional) must be the one the EDS names
// Omitted PDOs take the default layout's: position TPDO1, statusword TPDO2, controlword
// RPDO2, and the current RPDO shared by the two drives of a two-drive bus (on 0x200 + the
// bus's first node id), or a 2-byte RPDO1 of its own on a bus with another number of drives.
// The whole layout is then checked with validate_layout().
#include <string>

#include <yaml-cpp/yaml.h>

#include "pkmd/canopen/bus_config.hpp"

namespace pkmd::canopen {

// node: the mapping under `can:`; file: for error messages.
BusLayout parse_buses(const YAML::Node& node, const std::string& file);

}  // namespace pkmd::canopen
