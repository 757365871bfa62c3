// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/bus_setup.hpp"

#include "pkmd/canopen/bus_budget.hpp"
#include "pkmd/canopen/canopen_drive_bus.hpp"
#include "pkmd/canopen/master.hpp"
#include "pkmd/drivers/can_netlink.hpp"
#include "pkmd/drivers/loopback.hpp"
#include "pkmd/drivers/transport_factory.hpp"
#include "pkmd/sim/lockstep.hpp"
#include "pkmd/sim/plant_rig.hpp"

namespace pkmd::daemon {
namespace {

// A link by its configured name ("can1"), or its index where the layout has none.
std::string link_name(const canopen::BusLayout& layout, std::size_t b) {
  return b < layout.buses.size() ? layout.buses[b].name : std::to_string(b);
}

// CANopen over SocketCAN or loopback buses; members in the order they must outlive each other.
class CanopenOwner final : public BusOwner {
 public:
  drivers::LoopbackRegistry registry;
  std::vector<std::unique_ptr<drivers::Transport>> master_ports, drive_ports;
  std::unique_ptr<sim::PlantRig> rig;  // the in-process plant (loopback buses only)
  std::unique_ptr<canopen::Master> master;
  DriveDiagnostics diagnostics;  // the master's statuses, written by the RT thread

  void start(std::int64_t t0_ns) noexcept override {
    if (rig) rig->power_on(t0_ns);
    master->start(t0_ns);
  }
  void step_plant(std::int64_t now_ns) noexcept override {
    if (rig) rig->step(now_ns);
  }
  void publish_diagnostics(std::uint64_t cycle, std::int64_t now_ns) noexcept override {
    const std::size_t n = master->drive_count();
    for (std::size_t j = 0; j < n && j < kMaxDiagnosedDrives; ++j) diagnostics.recordFromRT(j, master->drive(j));
    diagnostics.publishFromRT(n, master->phase(), cycle, now_ns);
  }
  DriveDiagnosticsSnapshot drive_diagnostics() const noexcept override { return diagnostics.snapshotFromNonRT(); }
  std::string startup_error(std::size_t j) const override { return master->describe_startup_error(j); }
  std::string plant_report() const override {
    if (!rig) return {};
    const auto& rc = rig->counters();
    return "in-process plant: " + std::to_string(rc.syncs) + " periods simulated, " + std::to_string(rc.plant_faults) +
           " plant faults";
  }
  std::vector<const drivers::Transport*> transports() const override {
    std::vector<const drivers::Transport*> t;
    for (const auto& p : master_ports) t.push_back(p.get());
    for (const auto& p : drive_ports) t.push_back(p.get());
    return t;
  }
};

// A socketcan bus's interface as the kernel describes it (rtnetlink), checked against the bus's
// configuration. Loopback buses (or a spec that does not parse) have none.
struct InterfaceCheck {
  bool socketcan = false;
  std::string line;     // describe(), or why the interface could not be read
  std::string refusal;  // check_can_bitrate()'s sentence, with the bus named: start-up refuses
};

InterfaceCheck check_interface(const canopen::BusConfig& b) {
  InterfaceCheck c;
  const auto spec = drivers::parse_bus_spec(b.spec);
  if (!spec.ok || spec.spec.kind != drivers::BusKind::socket_can) return c;
  c.socketcan = true;
  const std::string which = "bus '" + b.name + "' (" + b.spec + "): ";
  const drivers::CanNetlinkResult q = drivers::query_can_interface(spec.spec.name);
  if (!q.ok()) {
    // Not read: no refusal here. A missing interface, or a kernel without SocketCAN, is what
    // opening the bus reports next, in its own words; any other failure leaves the bit rate
    // unchecked and says so in the log.
    c.line = which + "bit rate not checked: " + q.error;
    return c;
  }
  c.line = (b.name == q.info.name ? "" : "bus " + b.name + ": ") + drivers::describe(q.info);
  if (std::string e = drivers::check_can_bitrate(q.info, b.bitrate, b.fd, b.data_bitrate); !e.empty())
    c.refusal = which + e;
  return c;
}

}  // namespace

std::vector<std::string> describe_can_interfaces(const SystemConfig& cfg) {
  std::vector<std::string> lines;
  for (const auto& b : cfg.can.buses) {
    InterfaceCheck c = check_interface(b);
    if (c.socketcan) lines.push_back(std::move(c.line));
  }
  return lines;
}

BusNames describe_buses(const SystemConfig& cfg) {
  const auto& layout = cfg.can;
  BusNames n;
  for (const auto& d : layout.drives)
    n.drives.push_back("node " + std::to_string(d.node_id) + " on " + link_name(layout, d.bus));
  for (std::size_t b = 0; b < layout.buses.size(); ++b) n.links.push_back(link_name(layout, b));
  n.up = "drives up over CANopen (NMT operational)";
  n.startup = "CANopen start-up of the drives";
  // Above error-active the error counters are high: frames are lost or repeated.
  const auto high = [](const char* state) {
    return std::string("CAN controller ") + state +
           " (error counters high: frames are being lost or repeated; motion goes on, missing TPDOs are "
           "supervised)";
  };
  n.link_states = {"CAN controller error-active again", high("error-warning"), high("error-passive"), high("bus-off")};
  return n;
}

std::string check_bus_budget(const SystemConfig& cfg) {
  const canopen::BudgetReport budget = canopen::compute_budget(cfg.can, cfg.base.control.rate_hz);
  if (budget.ok) return {};
  return "CAN bus budget exceeded:\n" + canopen::format_budget(budget);
}

OpenedBus open_bus(const SystemConfig& cfg) {
  const auto& layout = cfg.can;
  OpenedBus out;
  auto fail = [&out](std::string e) {
    out.error = std::move(e);
    return std::move(out);
  };
  std::size_t loopback = 0;
  for (const auto& b : layout.buses) {
    const auto spec = drivers::parse_bus_spec(b.spec);
    if (!spec.ok) return fail("bus '" + b.name + "': " + spec.error);
    if (b.spec.rfind("loopback", 0) == 0) ++loopback;
  }
  if (loopback != 0 && loopback != layout.buses.size())
    return fail("buses mix loopback and socketcan: the in-process plant needs all buses on loopback");
  // Each socketcan interface as the kernel has it: refused at the wrong bit rate, down or
  // bus-off (check_can_bitrate), before any socket is opened on it.
  std::string interfaces;
  for (const auto& b : layout.buses) {
    InterfaceCheck c = check_interface(b);
    if (!c.refusal.empty()) return fail(std::move(c.refusal));
    if (c.socketcan) interfaces += (interfaces.empty() ? "buses: " : "; ") + c.line;
  }
  auto owner = std::make_unique<CanopenOwner>();
  std::vector<drivers::Transport*> mt;
  for (std::size_t b = 0; b < layout.buses.size(); ++b) {
    auto opened = drivers::open_configured_bus(layout.buses[b].name, layout.buses[b].spec, layout.buses[b].fd,
                                               canopen::master_receive_filters(layout, b), owner->registry);
    if (!opened.transport) return fail(opened.error);
    mt.push_back(opened.transport.get());
    owner->master_ports.push_back(std::move(opened.transport));
  }
  if (loopback) {
    // The embedded default: emulated drives and the plant in this process, stepped by the
    // RT loop in lockstep (README.md, "Running it": the loopback buses).
    std::vector<drivers::Transport*> dt;
    for (const auto& d : layout.drives) {
      auto opened =
          drivers::open_configured_bus(layout.buses[d.bus].name, layout.buses[d.bus].spec, layout.buses[d.bus].fd,
                                       sim::drive_receive_filters(d), owner->registry);
      if (!opened.transport) return fail("drive " + std::to_string(d.node_id) + ": " + opened.error);
      dt.push_back(opened.transport.get());
      owner->drive_ports.push_back(std::move(opened.transport));
    }
    sim::RigOptions ro;
    ro.period = 1.0 / cfg.base.control.rate_hz;
    ro.faults = cfg.faults;  // plant.faults: injected from power-on, on machine time
    // The physical machine: an identified overlay changes the controller's model, not this.
    owner->rig = std::make_unique<sim::PlantRig>(cfg.plant_nominal, cfg.plant, layout, dt, ro);
    out.lockstep = true;
    out.timeline = {sim::kLockstepDrivesAnswerNs, sim::kLockstepCollectNs, sim::kLockstepFinishNs,
                    sim::kLockstepDrivesApplyNs};
    out.info = "buses: " + std::to_string(loopback) + " loopback buses with the in-process plant (lockstep on SYNC)";
  }
  if (!loopback) out.info = std::move(interfaces);
  canopen::MasterOptions mo;
  mo.sdo_timeout_ns = cfg.supervision.sdo_timeout_ns;
  owner->master = std::make_unique<canopen::Master>(layout, mt, mo);
  out.drive_bus = std::make_unique<canopen::CanopenDriveBus>(*owner->master);
  out.owner = std::move(owner);
  return out;
}

}  // namespace pkmd::daemon
