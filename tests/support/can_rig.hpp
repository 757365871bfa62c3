// SPDX-License-Identifier: Apache-2.0
#pragma once
// Test rig: the master and six emulated drives on loopback buses, stepped in lockstep in one
// thread. Each cycle: SYNC at t_k, the drives react (apply last cycle's command, latch, send
// their TPDO), the master collects and answers; frames sent at the end of a cycle reach the
// drives before the next SYNC, as on a real bus.
#include <array>
#include <memory>
#include <vector>

#include "pkmd/canopen/master.hpp"
#include "pkmd/sim/emulated_drive.hpp"
#include "pkmd/sim/lockstep.hpp"
#include "pkmd/sim/plant_rig.hpp"
#include "pkmd/drivers/loopback.hpp"

namespace pkmd::test {

struct FakeHardware final : sim::DriveHardware {
  std::int32_t position = 0;  // [counts]
  double amps = 0.0;          // [A] last applied
  bool enabled = false;
  int applies = 0;
  std::int64_t last_age_ns = -1;  // [ns] the last position_counts_at_age() request
  std::int32_t position_counts() override { return position; }
  // A strut moving at 1 count per us: the latched value shows the age the drive asked for.
  std::int32_t position_counts_at_age(std::int64_t age_ns) override {
    last_age_ns = age_ns;
    return position - static_cast<std::int32_t>(age_ns / 1000);
  }
  void apply_current(double a, bool e) override {
    amps = a;
    enabled = e;
    ++applies;
  }
};

// The master's side of a loopback bus, able to back-date the receive timestamp of one
// identifier's frames (a frame sent before the SYNC that reaches the master after it).
struct BackdatingPort final : drivers::Transport {
  drivers::Transport* inner = nullptr;
  std::uint32_t id = 0;    // the identifier to back-date; 0: none
  std::int64_t by_ns = 0;  // [ns]
  // And able to falsify one object's SDO upload responses (a drive that does not keep what it
  // was told): bytes 4..7 of expedited upload responses for (index, sub) on tamper_id XORed.
  std::uint32_t tamper_id = 0;
  std::uint16_t tamper_index = 0;
  std::uint8_t tamper_sub = 0;
  std::uint32_t tamper_xor = 0;
  explicit BackdatingPort(drivers::Transport* t) : inner(t) {}
  drivers::IoResult send(const drivers::Frame& f) noexcept override { return inner->send(f); }
  drivers::IoResult receive(drivers::Frame& f) noexcept override {
    const drivers::IoResult r = inner->receive(f);
    if (r == drivers::IoResult::ok && id != 0 && f.id == id) f.timestamp_ns -= by_ns;
    if (r == drivers::IoResult::ok && tamper_id != 0 && f.id == tamper_id && f.len == 8 && (f.data[0] & 0xE2) == 0x42 &&
        drivers::get_le(f, 1, 2) == tamper_index && f.data[3] == tamper_sub)
      drivers::put_le(f, 4, 4, drivers::get_le(f, 4, 4) ^ tamper_xor);
    return r;
  }
  drivers::IoResult set_filters(std::span<const drivers::CanFilter> fl) noexcept override {
    return inner->set_filters(fl);
  }
  drivers::TransportCounters counters() const noexcept override { return inner->counters(); }
  drivers::BusStatus bus_status() const noexcept override { return inner->bus_status(); }
  bool fd_enabled() const noexcept override { return inner->fd_enabled(); }
  const char* kind() const noexcept override { return inner->kind(); }
};

struct CanRig {
  static constexpr std::int64_t kPeriod = 500'000;  // [ns] 2 kHz

  canopen::BusLayout layout;
  drivers::LoopbackRegistry registry;
  std::vector<std::unique_ptr<drivers::LoopbackEndpoint>> master_ports;
  std::vector<std::unique_ptr<BackdatingPort>> master_view;  // what the master reads through
  std::vector<std::unique_ptr<drivers::LoopbackEndpoint>> drive_ports;
  std::array<FakeHardware, 6> hw{};
  std::vector<std::unique_ptr<sim::EmulatedDrive>> drives;
  std::unique_ptr<canopen::Master> master;
  std::int64_t now = 0;

  explicit CanRig(canopen::BusLayout l = canopen::default_bus_layout(), canopen::MasterOptions mo = {},
                  sim::EmulatedDriveConfig base = {}, bool filters = true)
      : layout(std::move(l)) {
    std::vector<drivers::Transport*> transports;
    for (std::size_t b = 0; b < layout.buses.size(); ++b) {
      auto& bus = registry.bus(layout.buses[b].name);
      master_ports.push_back(bus.open());
      if (filters) master_ports.back()->set_filters(canopen::master_receive_filters(layout, b));
      master_view.push_back(std::make_unique<BackdatingPort>(master_ports.back().get()));
      transports.push_back(master_view.back().get());
    }
    for (std::size_t j = 0; j < layout.drives.size(); ++j) {
      auto& bus = registry.bus(layout.buses[layout.drives[j].bus].name);
      drive_ports.push_back(bus.open());
      if (filters) drive_ports.back()->set_filters(sim::drive_receive_filters(layout.drives[j]));
      sim::EmulatedDriveConfig c = base;
      c.can = layout.drives[j];
      if (j < layout.commissioning.size() && !c.eds) c.eds = layout.commissioning[j].eds_data;
      c.preconfigured = false;  // as from the vendor: the master's commissioning maps the PDOs
      c.sync_period_ns = kPeriod;
      drives.push_back(std::make_unique<sim::EmulatedDrive>(c, hw[j], *drive_ports.back()));
    }
    master = std::make_unique<canopen::Master>(layout, transports, mo);
    for (auto& d : drives) d->power_on(now);
  }

  void cycle() {
    master->begin_cycle(now);
    for (auto& d : drives) d->step(now);
    master->poll(now + sim::kLockstepCollectNs);
    master->end_cycle(now + sim::kLockstepFinishNs);
    now += kPeriod;
  }
  // Cycle until pred() or max cycles; true if pred() held.
  template <class P>
  bool run_until(P pred, int max_cycles) {
    for (int k = 0; k < max_cycles; ++k) {
      if (pred()) return true;
      cycle();
    }
    return pred();
  }
  bool start_up(int max_cycles = 2000) {
    master->start(now);
    return run_until([&] { return master->phase() != canopen::MasterPhase::starting; }, max_cycles) &&
           master->phase() == canopen::MasterPhase::operational;
  }
  bool enable(int max_cycles = 200) {
    master->set_target(canopen::Cia402Target::operation_enabled, now);
    return run_until([&] { return master->all_reached(); }, max_cycles);
  }
};

}  // namespace pkmd::test
