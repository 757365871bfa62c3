// SPDX-License-Identifier: Apache-2.0
// The CANopen drive bus's translation into the motion core's bus-neutral terms: each CiA 402
// state, each CAN controller state, and which drive conditions count as a fault, a reported
// fault and silence (the definitions of DriveInput in core/drive_bus.hpp).
#include "pkmd/canopen/canopen_drive_bus.hpp"

#include <gtest/gtest.h>

using namespace pkmd;
using canopen::Cia402State;
using core::DriveState;

TEST(CanopenDriveBus, EveryCia402StateHasItsBusNeutralState) {
  EXPECT_EQ(canopen::to_drive_state(Cia402State::unknown), DriveState::unknown);
  EXPECT_EQ(canopen::to_drive_state(Cia402State::not_ready_to_switch_on), DriveState::disabled);
  EXPECT_EQ(canopen::to_drive_state(Cia402State::switch_on_disabled), DriveState::disabled);
  EXPECT_EQ(canopen::to_drive_state(Cia402State::ready_to_switch_on), DriveState::ready);
  EXPECT_EQ(canopen::to_drive_state(Cia402State::switched_on), DriveState::ready);
  EXPECT_EQ(canopen::to_drive_state(Cia402State::operation_enabled), DriveState::enabled);
  EXPECT_EQ(canopen::to_drive_state(Cia402State::quick_stop_active), DriveState::quick_stop);
  EXPECT_EQ(canopen::to_drive_state(Cia402State::fault_reaction_active), DriveState::fault);
  EXPECT_EQ(canopen::to_drive_state(Cia402State::fault), DriveState::fault);
}

TEST(CanopenDriveBus, PhasesAndLinkStatesMapOneToOne) {
  EXPECT_EQ(canopen::to_bus_phase(canopen::MasterPhase::idle), core::BusPhase::idle);
  EXPECT_EQ(canopen::to_bus_phase(canopen::MasterPhase::starting), core::BusPhase::starting);
  EXPECT_EQ(canopen::to_bus_phase(canopen::MasterPhase::operational), core::BusPhase::operational);
  EXPECT_EQ(canopen::to_bus_phase(canopen::MasterPhase::failed), core::BusPhase::failed);
  EXPECT_EQ(canopen::to_link_state(drivers::ControllerState::error_active), core::LinkState::ok);
  EXPECT_EQ(canopen::to_link_state(drivers::ControllerState::error_warning), core::LinkState::warning);
  EXPECT_EQ(canopen::to_link_state(drivers::ControllerState::error_passive), core::LinkState::degraded);
  EXPECT_EQ(canopen::to_link_state(drivers::ControllerState::bus_off), core::LinkState::down);
  EXPECT_STREQ(core::to_string(core::BusPhase::operational), "operational");
}

TEST(CanopenDriveBus, ADriveInputCarriesPositionFreshnessAndMisses) {
  canopen::DriveStatus s;
  s.position_counts = -123456;
  s.position_fresh = true;
  s.tpdo_missed_in_a_row = 2;
  s.state = Cia402State::operation_enabled;
  s.heartbeat = canopen::HeartbeatStatus::alive;
  const core::DriveInput in = canopen::to_drive_input(s);
  EXPECT_EQ(in.position, -123456);
  EXPECT_TRUE(in.fresh);
  EXPECT_EQ(in.missed_in_a_row, 2u);
  EXPECT_EQ(in.state, DriveState::enabled);
  EXPECT_FALSE(in.faulted);
  EXPECT_FALSE(in.fault_reported);
  EXPECT_FALSE(in.silent);
  EXPECT_EQ(in.fault_code, 0);
}

TEST(CanopenDriveBus, AReportedFaultCarriesItsEmcyCode) {
  canopen::DriveStatus s;
  s.heartbeat = canopen::HeartbeatStatus::alive;
  s.emcy_latched = true;
  s.emcy_code = 0x2310;  // CiA 301: continuous over-current
  const core::DriveInput in = canopen::to_drive_input(s);
  EXPECT_TRUE(in.faulted);
  EXPECT_TRUE(in.fault_reported);
  EXPECT_EQ(in.fault_code, 0x2310);
}

TEST(CanopenDriveBus, ALostHeartbeatIsAReportedFaultAndSilence) {
  canopen::DriveStatus s;
  s.heartbeat = canopen::HeartbeatStatus::timed_out;
  const core::DriveInput in = canopen::to_drive_input(s);
  EXPECT_TRUE(in.faulted);
  EXPECT_TRUE(in.fault_reported);
  EXPECT_TRUE(in.silent);
  // Not heard since the monitoring (re)started: silent, but no fault by itself.
  s.heartbeat = canopen::HeartbeatStatus::not_seen;
  EXPECT_TRUE(canopen::to_drive_input(s).silent);
  EXPECT_FALSE(canopen::to_drive_input(s).fault_reported);
}

TEST(CanopenDriveBus, ATransitionTimeoutIsAFaultButNotAReportedOne) {
  // A drive held off by safe torque off: the master's CiA 402 walk times out, the drive says
  // nothing. The core tells the two apart at the enable timeout.
  canopen::DriveStatus s;
  s.heartbeat = canopen::HeartbeatStatus::alive;
  s.state = Cia402State::switch_on_disabled;
  s.progress = canopen::Cia402Progress::timeout;
  const core::DriveInput in = canopen::to_drive_input(s);
  EXPECT_TRUE(in.faulted);
  EXPECT_FALSE(in.fault_reported);
  EXPECT_EQ(in.state, DriveState::disabled);
}
