// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/transport_factory.hpp"

namespace pkmd::drivers {

OpenedTransport open_transport(std::string_view spec, const TransportOptions& options, LoopbackRegistry& registry) {
  OpenedTransport out;
  const BusSpecParse p = parse_bus_spec(spec);
  if (!p.ok) {
    out.error = p.error;
    return out;
  }
  if (p.spec.kind == BusKind::loopback) {
    LoopbackOptions lo = options.loopback;
    lo.fd = lo.fd || options.fd;
    LoopbackBus& bus = registry.bus(p.spec.name, lo);
    std::unique_ptr<LoopbackEndpoint> ep = bus.open();
    if (!ep) {
      out.error = "loopback bus '" + p.spec.name + "': all " + std::to_string(bus.options().max_endpoints) +
                  " endpoints are in use";
      return out;
    }
    if (ep->set_filters(options.filters) != IoResult::ok) {
      out.error = "loopback bus '" + p.spec.name + "': more than " + std::to_string(kMaxFilters) + " filters";
      return out;
    }
    out.transport = std::move(ep);
    return out;
  }
  SocketCanOptions so;
  so.filters = options.filters;
  so.want_fd = options.fd;
  SocketCanTransport::Opened o = SocketCanTransport::open(p.spec.name, so);
  if (!o.transport) {
    out.error = "bus spec \"" + std::string(spec) + "\": " + o.error.message;
    out.socketcan_error = o.error.kind;
    return out;
  }
  out.transport = std::move(o.transport);
  return out;
}

OpenedTransport open_configured_bus(std::string_view name, std::string_view spec, bool fd,
                                    std::vector<CanFilter> filters, LoopbackRegistry& registry) {
  TransportOptions to;
  to.filters = std::move(filters);
  to.fd = to.loopback.fd = fd;
  OpenedTransport out = open_transport(spec, to, registry);
  const std::string which = "bus '" + std::string(name) + "' (" + std::string(spec) + "): ";
  if (!out.transport) {
    out.error = which + out.error;
  } else if (fd && !out.transport->fd_enabled()) {
    out.transport.reset();
    out.error = which + "configured fd: true, but the interface does not carry CAN FD (ip link set " +
                std::string(name) + " type can bitrate ... dbitrate ... fd on)";
  }
  return out;
}

}  // namespace pkmd::drivers
