// SPDX-License-Identifier: Apache-2.0
#pragma once
// Bus specs, as written in the config and on command lines, to transports:
//   "loopback"          the in-process bus called "default"
//   "loopback:NAME"     the in-process bus NAME (same NAME = same bus)
//   "socketcan:IFNAME"  a raw socket on the kernel interface IFNAME (can0, vcan0, ...)
// Off the RT path: parsing and opening allocate.
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "pkmd/drivers/bus_spec.hpp"
#include "pkmd/drivers/loopback.hpp"
#include "pkmd/drivers/socketcan.hpp"
#include "pkmd/drivers/transport.hpp"

namespace pkmd::drivers {

struct TransportOptions {
  std::vector<CanFilter> filters;  // identifiers this endpoint receives; empty = all
  bool fd = false;                 // want CAN FD (loopback: the bus carries FD if created so)
  LoopbackOptions loopback;        // used when a loopback bus is created by this call
};

struct OpenedTransport {
  std::unique_ptr<Transport> transport;  // null on failure
  std::string error;
  SocketCanErrorKind socketcan_error = SocketCanErrorKind::none;  // socketcan failures only
};

// Loopback buses are looked up (or created) in `registry`, which must outlive the transport.
OpenedTransport open_transport(std::string_view spec, const TransportOptions& options, LoopbackRegistry& registry);

// An endpoint on bus `bus` (an index into layout.buses) of a configured layout, receiving
// `filters`: what pkmd and pkm-plant open for the master (one per bus) and for the drives (one
// per drive). CAN FD as the bus is configured (a loopback bus this call creates carries FD
// frames then); refused when the bus is configured FD but the interface does not carry FD,
// which would refuse every PDO over 8 bytes, cycle after cycle. The error names the bus:
// "bus 'NAME' (SPEC): why"; the caller says whose endpoint it was.
// `name` is how the config calls the bus, `spec` its transport, `fd` whether it is configured FD.
OpenedTransport open_configured_bus(std::string_view name, std::string_view spec, bool fd,
                                    std::vector<CanFilter> filters, LoopbackRegistry& registry);

}  // namespace pkmd::drivers
