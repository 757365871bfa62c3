#include "pkmd/daemon/rt_side.hpp"

#include "pkmd/drivers/transport_factory.hpp"

namespace pkmd::daemon {

std::string open_rt_buses(RtSide& s, std::string& info) {
  const auto& layout = s.cfg.can;
  std::size_t loopback = 0;
  for (const auto& b : layout.buses) {
    const auto spec = drivers::parse_bus_spec(b.spec);
    if (!spec.ok) return "bus '" + b.name + "': " + spec.error;
    if (b.spec.rfind("loopback", 0) == 0) ++loopback;
  }
  if (loopback != 0 && loopback != layout.buses.size())
    return "buses mix loopback and socketcan: the in-process plant needs all buses on loopback";
  std::vector<drivers::Transport*> mt;
  for (std::size_t b = 0; b < layout.buses.size(); ++b) {
    auto opened = drivers::open_configured_bus(layout.buses[b].name, layout.buses[b].spec, layout.buses[b].fd,
                                               canopen::master_receive_filters(layout, b), s.registry);
    if (!opened.transport) return opened.error;
    mt.push_back(opened.transport.get());
    s.master_ports.push_back(std::move(opened.transport));
  }
  if (loopback) {
    // The embedded default: emulated drives and the plant in this process, stepped by the
    // RT loop in lockstep (README.md, "Running it": the loopback buses).
    std::vector<drivers::Transport*> dt;
    for (const auto& d : layout.drives) {
      auto opened = drivers::open_configured_bus(layout.buses[d.bus].name, layout.buses[d.bus].spec,
                                                 layout.buses[d.bus].fd, sim::drive_receive_filters(d), s.registry);
      if (!opened.transport) return "drive " + std::to_string(d.node_id) + ": " + opened.error;
      dt.push_back(opened.transport.get());
      s.drive_ports.push_back(std::move(opened.transport));
    }
    sim::RigOptions ro;
    ro.period = 1.0 / s.cfg.base.control.rate_hz;
    ro.faults = s.cfg.faults;  // plant.faults: injected from power-on, on machine time
    s.rig = std::make_unique<sim::PlantRig>(s.cfg.base.machine, s.cfg.plant, layout, dt, ro);
    s.lockstep = true;
    s.supervise_overruns = false;
    info = "buses: " + std::to_string(loopback) + " loopback buses with the in-process plant (lockstep on SYNC)";
  }
  canopen::MasterOptions mo;
  mo.sdo_timeout_ns = s.cfg.supervision.sdo_timeout_ns;
  s.master = std::make_unique<canopen::Master>(layout, mt, mo);
  s.drive_bus = std::make_unique<canopen::CanopenDriveBus>(*s.master);
  return {};
}

}  // namespace pkmd::daemon
