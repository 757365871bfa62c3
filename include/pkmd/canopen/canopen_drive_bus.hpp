// SPDX-License-Identifier: Apache-2.0
#pragma once
// The motion core's drive bus over CANopen: core::DriveBus on a canopen::Master (SYNC, TPDO
// positions, CiA 402 states, EMCY and heartbeat supervision, RPDO currents). The master stays
// its owner's to start and to ask about start-up errors; this adapter
// only translates, allocates nothing and holds no state of its own.
#include "pkmd/canopen/master.hpp"
#include "pkmd/core/drive_bus.hpp"

namespace pkmd::canopen {

core::BusPhase to_bus_phase(MasterPhase p) noexcept;
core::DriveState to_drive_state(Cia402State s) noexcept;
core::LinkState to_link_state(drivers::ControllerState s) noexcept;
core::DriveInput to_drive_input(const DriveStatus& s) noexcept;

class CanopenDriveBus final : public core::DriveBus {
 public:
  explicit CanopenDriveBus(Master& master) noexcept : master_(master) {}

  void begin_cycle(std::int64_t t_ns) noexcept override { master_.begin_cycle(t_ns); }
  bool read(std::int64_t now_ns) noexcept override { return master_.poll(now_ns); }
  core::DriveInput input(std::size_t j) const noexcept override { return to_drive_input(master_.drive(j)); }
  void set_current(std::size_t j, double amps) noexcept override { master_.set_current(j, amps); }
  void write(std::int64_t now_ns) noexcept override { master_.end_cycle(now_ns); }
  // The transports' descriptors, as Master::wait_for_frames (same returns).
  int wait_for_inputs(std::int64_t timeout_ns) noexcept override { return master_.wait_for_frames(timeout_ns); }

  void request_enable(std::int64_t now_ns) noexcept override {
    master_.set_target(Cia402Target::operation_enabled, now_ns);
  }
  // Switch on disabled: the power stage off, as a fault's immediate stop needs.
  void request_disable(std::int64_t now_ns) noexcept override {
    master_.set_target(Cia402Target::switch_on_disabled, now_ns);
  }
  void reset_fault(std::size_t j, std::int64_t now_ns) noexcept override { master_.fault_reset(j, now_ns); }
  bool all_reached() const noexcept override { return master_.all_reached(); }

  core::BusPhase phase() const noexcept override { return to_bus_phase(master_.phase()); }
  std::size_t drive_count() const noexcept override { return master_.drive_count(); }
  std::size_t link_count() const noexcept override { return master_.bus_count(); }
  core::LinkHealth link(std::size_t b) const noexcept override;

  Master& master() noexcept { return master_; }

 private:
  Master& master_;
};

}  // namespace pkmd::canopen
