// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/canopen_drive_bus.hpp"

namespace pkmd::canopen {

core::BusPhase to_bus_phase(MasterPhase p) noexcept {
  switch (p) {
    case MasterPhase::idle: return core::BusPhase::idle;
    case MasterPhase::starting: return core::BusPhase::starting;
    case MasterPhase::operational: return core::BusPhase::operational;
    case MasterPhase::failed: return core::BusPhase::failed;
  }
  return core::BusPhase::failed;
}

core::DriveState to_drive_state(Cia402State s) noexcept {
  switch (s) {
    case Cia402State::unknown: return core::DriveState::unknown;
    case Cia402State::not_ready_to_switch_on:
    case Cia402State::switch_on_disabled: return core::DriveState::disabled;
    case Cia402State::ready_to_switch_on:
    case Cia402State::switched_on: return core::DriveState::ready;
    case Cia402State::operation_enabled: return core::DriveState::enabled;
    case Cia402State::quick_stop_active: return core::DriveState::quick_stop;
    case Cia402State::fault_reaction_active:
    case Cia402State::fault: return core::DriveState::fault;
  }
  return core::DriveState::unknown;
}

core::LinkState to_link_state(drivers::ControllerState s) noexcept {
  switch (s) {
    case drivers::ControllerState::error_active: return core::LinkState::ok;
    case drivers::ControllerState::error_warning: return core::LinkState::warning;
    case drivers::ControllerState::error_passive: return core::LinkState::degraded;
    case drivers::ControllerState::bus_off: return core::LinkState::down;
  }
  return core::LinkState::down;
}

core::DriveInput to_drive_input(const DriveStatus& s) noexcept {
  core::DriveInput in;
  in.position = s.position_counts;
  in.fresh = s.position_fresh;
  in.missed_in_a_row = s.tpdo_missed_in_a_row;
  in.state = to_drive_state(s.state);
  in.faulted = s.faulted();
  in.fault_reported = s.fault_reported();
  in.silent = s.heartbeat != HeartbeatStatus::alive;
  in.fault_code = s.emcy_code;
  return in;
}

core::LinkHealth CanopenDriveBus::link(std::size_t b) const noexcept {
  const BusHealth h = master_.bus_health(b);
  return {to_link_state(h.status.state), h.status.error_frames};
}

}  // namespace pkmd::canopen
