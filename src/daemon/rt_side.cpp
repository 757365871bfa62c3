// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/rt_side.hpp"

namespace pkmd::daemon {

std::string open_rt_buses(RtSide& s, std::string& info) {
  OpenedBus bus = open_bus(s.cfg);
  if (!bus.error.empty()) return bus.error;
  s.bus_owner = std::move(bus.owner);
  s.drive_bus = std::move(bus.drive_bus);
  s.lockstep = bus.lockstep;
  s.timeline = bus.timeline;
  if (bus.lockstep) s.supervise_overruns = false;
  info = std::move(bus.info);
  return {};
}

}  // namespace pkmd::daemon
