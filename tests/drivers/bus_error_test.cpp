// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/bus_error.hpp"

#include <gtest/gtest.h>
#include <linux/can/error.h>

namespace pkmd::drivers {
namespace {

TEST(BusError, DecodesKernelEncodedFrames) {
  Frame f;
  f.flags = drivers::frame_flags::kErr;
  f.len = 8;
  f.id = CAN_ERR_CRTL | CAN_ERR_CNT;
  f.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  f.data[6] = 130;
  f.data[7] = 12;
  BusErrorEvent e = decode_error_frame(f);
  EXPECT_TRUE(e.controller);
  EXPECT_TRUE(e.state_known);
  EXPECT_EQ(e.state, ControllerState::error_passive);
  EXPECT_TRUE(e.has_counters);
  EXPECT_EQ(e.tx_errors, 130);
  EXPECT_EQ(e.rx_errors, 12);

  f.id = CAN_ERR_CRTL;
  f.data[1] = CAN_ERR_CRTL_RX_WARNING;
  e = decode_error_frame(f);
  EXPECT_EQ(e.state, ControllerState::error_warning);
  EXPECT_FALSE(e.has_counters);

  f.id = CAN_ERR_LOSTARB;
  f.data[0] = 7;
  e = decode_error_frame(f);
  EXPECT_TRUE(e.lost_arbitration);
  EXPECT_EQ(e.arbitration_bit, 7);
  EXPECT_FALSE(e.state_known);

  f.id = CAN_ERR_BUSOFF | CAN_ERR_CRTL;  // bus-off dominates
  f.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  e = decode_error_frame(f);
  EXPECT_TRUE(e.bus_off);
  EXPECT_EQ(e.state, ControllerState::bus_off);

  f.id = CAN_ERR_PROT | CAN_ERR_ACK | CAN_ERR_TRX;
  f.data[2] = CAN_ERR_PROT_STUFF;
  f.data[3] = CAN_ERR_PROT_LOC_DATA;
  e = decode_error_frame(f);
  EXPECT_TRUE(e.protocol);
  EXPECT_EQ(e.protocol_type, CAN_ERR_PROT_STUFF);
  EXPECT_EQ(e.protocol_location, CAN_ERR_PROT_LOC_DATA);
  EXPECT_TRUE(e.no_ack);
  EXPECT_TRUE(e.transceiver);

  Frame data = drivers::make_frame(CAN_ERR_BUSOFF, {});  // a data frame with that id is not an error
  EXPECT_FALSE(decode_error_frame(data).bus_off);
}

TEST(BusError, StatusFollowsTheControllerThroughBusOffAndRestart) {
  BusStatus s;
  apply_error_event(s, decode_error_frame(make_controller_state_frame(ControllerState::error_warning, 96, 0)));
  EXPECT_EQ(s.state, ControllerState::error_warning);
  EXPECT_EQ(s.tx_errors, 96);
  apply_error_event(s, decode_error_frame(make_controller_state_frame(ControllerState::error_passive, 128, 0)));
  apply_error_event(s, decode_error_frame(make_controller_state_frame(ControllerState::error_passive, 140, 0)));
  EXPECT_EQ(s.error_passive, 1U);  // counted on entry only
  apply_error_event(s, decode_error_frame(make_bus_off_frame()));
  EXPECT_EQ(s.state, ControllerState::bus_off);
  EXPECT_EQ(s.bus_off, 1U);
  apply_error_event(s, decode_error_frame(make_restarted_frame()));
  EXPECT_EQ(s.state, ControllerState::error_active);
  EXPECT_EQ(s.restarts, 1U);
  apply_error_event(s, decode_error_frame(make_lost_arbitration_frame(3)));
  EXPECT_EQ(s.lost_arbitration, 1U);
  EXPECT_EQ(s.error_frames, 6U);
  EXPECT_STREQ(to_string(ControllerState::bus_off), "bus-off");
}

}  // namespace
}  // namespace pkmd::drivers
