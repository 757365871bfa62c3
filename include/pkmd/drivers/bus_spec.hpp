// SPDX-License-Identifier: Apache-2.0
#pragma once
#include <cstdint>
#include <string>
#include <string_view>

namespace pkmd::drivers {

// Bus specs, as written in the config and on command lines (the transports that exist):
//   "loopback"          the in-process bus called "default"
//   "loopback:NAME"     the in-process bus NAME (same NAME = same bus)
//   "socketcan:IFNAME"  a raw socket on the kernel interface IFNAME (can0, vcan0, ...), at
//                       most 15 characters (IFNAMSIZ - 1)
enum class BusKind : std::uint8_t { loopback, socket_can };

struct BusSpec {
  BusKind kind = BusKind::loopback;
  std::string name = "default";  // loopback bus name or interface name
};

struct BusSpecParse {
  bool ok = false;
  BusSpec spec;
  std::string error;  // why not, quoting the spec and listing the accepted forms
};
BusSpecParse parse_bus_spec(std::string_view text);

}  // namespace pkmd::drivers
