// SPDX-License-Identifier: Apache-2.0
#pragma once
// The whole machine over loopback CAN buses, in lockstep, in one thread: the master and the
// motion core on one side, the emulated drives and the plant (the rig, with an optional fault
// schedule) on the other, wired exactly as pkmd's embedded default is. The fixture of the
// bus-level closed-loop tests and of the fault matrix. Deterministic: machine time is the
// cycle count, whatever the host's latency.
#include <array>
#include <initializer_list>
#include <memory>
#include <stdexcept>
#include <vector>

#include "pkmd/canopen/canopen_drive_bus.hpp"
#include "pkmd/canopen/master.hpp"
#include "pkmd/core/motion_core.hpp"
#include "pkmd/drivers/loopback.hpp"
#include "pkmd/sim/fault_schedule.hpp"
#include "pkmd/sim/plant_rig.hpp"
#include "pkmd/system/system_config.hpp"
#include "pkmd/sim/lockstep.hpp"

#ifndef PKMD_SOURCE_DIR
#error "define PKMD_SOURCE_DIR (the project's source directory) for the default config"
#endif

namespace pkmd::test {

// The project's default config file, loaded once.
inline const SystemConfig& palida() {
  static const SystemConfig c = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  return c;
}

// A fault schedule from pkm-plant's --fault forms ("KIND[:DRIVE][=VALUE]@T").
inline sim::FaultSchedule schedule(std::initializer_list<const char*> specs) {
  sim::FaultSchedule s;
  for (const char* spec : specs) {
    const auto p = sim::parse_fault_spec(spec);
    if (!p.ok) throw std::runtime_error(p.error);
    s.add(p.entry);
  }
  return s;
}

struct BusMachine {
  static constexpr std::int64_t kPeriod = 500'000;  // [ns]
  SystemConfig cfg;
  canopen::BusLayout layout = canopen::default_bus_layout();
  drivers::LoopbackRegistry registry;
  std::vector<std::unique_ptr<drivers::LoopbackEndpoint>> master_ports, drive_ports;
  std::unique_ptr<sim::PlantRig> rig;
  std::unique_ptr<canopen::Master> master;
  std::unique_ptr<canopen::CanopenDriveBus> drive_bus;  // the core's view of `master`
  std::unique_ptr<core::MotionCore> core;
  std::int64_t now = 0;  // [ns] start of the next cycle
  std::int64_t k = 0;    // cycles run
  // The last cycle's events, as the RT loop forwards them (fixed storage: cycle() allocates
  // nothing, for the tests that count).
  struct Events {
    std::array<core::Event, core::MotionCore::kMaxEvents> e{};
    int n = 0;
    const core::Event* begin() const { return e.data(); }
    const core::Event* end() const { return e.data() + n; }
  } events;

  // The core's thresholds are the config's supervision: section.
  explicit BusMachine(SystemConfig c = palida(), const sim::RigOptions& ro = {}) : cfg(std::move(c)) {
    std::vector<drivers::Transport*> mt, dt;
    for (std::size_t b = 0; b < layout.buses.size(); ++b) {
      auto& bus = registry.bus(layout.buses[b].name);
      master_ports.push_back(bus.open());
      master_ports.back()->set_filters(canopen::master_receive_filters(layout, b));
      mt.push_back(master_ports.back().get());
    }
    for (const auto& d : layout.drives) {
      drive_ports.push_back(registry.bus(layout.buses[d.bus].name).open());
      drive_ports.back()->set_filters(sim::drive_receive_filters(d));
      dt.push_back(drive_ports.back().get());
    }
    // The physical machine is the file's own (plant_nominal), as pkmd's loopback plant.
    rig = std::make_unique<sim::PlantRig>(cfg.plant_nominal, cfg.plant, layout, dt, ro);
    canopen::MasterOptions mo;
    mo.sdo_timeout_ns = cfg.supervision.sdo_timeout_ns;
    master = std::make_unique<canopen::Master>(layout, mt, mo);
    core::CoreOptions o = cfg.supervision.core;
    o.period = 1.0 / cfg.base.control.rate_hz;
    drive_bus = std::make_unique<canopen::CanopenDriveBus>(*master);
    core = std::make_unique<core::MotionCore>(*drive_bus, make_model(cfg.base.machine), cfg.controller, o);
    rig->power_on(now);
    master->start(now);
  }

  explicit BusMachine(const sim::RigOptions& ro, SystemConfig c = palida()) : BusMachine(std::move(c), ro) {}

  // One lockstep cycle: SYNC at t_k, the drives answer at once, the controller computes by
  // t_k + 300 us; RPDOs, SDOs and NMT reach the drives before the next SYNC.
  void cycle() {
    sim::lockstep_cycle(*rig, *core, now);
    end_cycle();
  }
  // A cycle whose TPDOs miss the deadline: SYNC, collection, controller, and only then do the
  // drives answer (counted late in the next cycle).
  void cycle_answered_late() {
    core->begin(now);
    core->collect(now + sim::kLockstepCollectNs);
    core->finish(now + sim::kLockstepFinishNs);
    rig->step(now + sim::kLockstepDrivesApplyNs);
    end_cycle();
  }
  // n slots in which the master does not run (a late wake-up, a stall, a killed pkmd): no
  // SYNC, no RPDO, no controller; the drives' side steps on (watchdogs, a wall-clock plant).
  void master_asleep(int n) {
    for (int i = 0; i < n; ++i) {
      rig->step(now + sim::kLockstepDrivesAnswerNs);
      rig->step(now + sim::kLockstepDrivesApplyNs);
      now += kPeriod;
    }
  }
  void end_cycle() {
    now += kPeriod;
    ++k;
    events.n = core->event_count();
    for (int i = 0; i < events.n; ++i) events.e[static_cast<std::size_t>(i)] = core->event(i);
    core->clear_events();
  }
  void cycles(int n) {
    for (int i = 0; i < n; ++i) cycle();
  }
  // Run until the cycle starting at time t [s] is the next one.
  void run_to(double t) {
    while (now < static_cast<std::int64_t>(t * 1e9 + 0.5)) cycle();
  }
  template <class P>
  bool run_until(P pred, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i) {
      if (pred()) return true;
      cycle();
    }
    return pred();
  }
  bool operational(int max_cycles = 2000) {
    return run_until([&] { return master->phase() == canopen::MasterPhase::operational; }, max_cycles);
  }
  // Operational, then enable and wait for holding.
  bool enable(int max_cycles = 4000) {
    if (!operational()) return false;
    core::Command c;
    c.kind = core::Command::Kind::enable;
    core->handle(c);
    return run_until([&] { return core->state() == core::MachineState::holding; }, max_cycles);
  }

  void command(const core::Command& c) { core->handle(c); }
  core::MachineState state() const { return core->state(); }
  const core::Telemetry& tel() const { return core->telemetry(); }
};

}  // namespace pkmd::test
