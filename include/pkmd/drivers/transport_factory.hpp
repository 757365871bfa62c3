#pragma once
// Bus specs, as written in the config and on command lines, to transports:
//   "loopback"          the in-process bus called "default"
//   "loopback:NAME"     the in-process bus NAME (same NAME = same bus)
//   "socketcan:IFNAME"  a raw socket on the kernel interface IFNAME (can0, vcan0, ...)
// Off the RT path: parsing and opening allocate.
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

}  // namespace pkmd::drivers
