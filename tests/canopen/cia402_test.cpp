// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/cia402.hpp"

#include <gtest/gtest.h>

namespace pkmd::canopen {
namespace {

using S = Cia402State;
using C = Cia402Command;

TEST(Cia402, StatuswordDecoding) {
  // CiA 402 Table 30, with don't-care bits set to show they are ignored.
  EXPECT_EQ(decode_statusword(0x0000), S::not_ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0230), S::not_ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0040), S::switch_on_disabled);
  EXPECT_EQ(decode_statusword(0x0270), S::switch_on_disabled);
  EXPECT_EQ(decode_statusword(0x0021), S::ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0231), S::ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0023), S::switched_on);
  EXPECT_EQ(decode_statusword(0x0027), S::operation_enabled);
  EXPECT_EQ(decode_statusword(0x0637), S::operation_enabled);
  EXPECT_EQ(decode_statusword(0x0007), S::quick_stop_active);
  EXPECT_EQ(decode_statusword(0x0017), S::quick_stop_active);
  EXPECT_EQ(decode_statusword(0x000F), S::fault_reaction_active);
  EXPECT_EQ(decode_statusword(0x0008), S::fault);
  EXPECT_EQ(decode_statusword(0x0088), S::fault);
  EXPECT_EQ(decode_statusword(0x0001), S::unknown);  // no such pattern
  for (S s : {S::not_ready_to_switch_on, S::switch_on_disabled, S::ready_to_switch_on, S::switched_on,
              S::operation_enabled, S::quick_stop_active, S::fault_reaction_active, S::fault}) {
    EXPECT_EQ(decode_statusword(encode_statusword(s, statusword::kRemote | statusword::kVoltageEnabled)), s)
        << to_string(s);
  }
}

TEST(Cia402, ControlwordCommands) {
  EXPECT_EQ(decode_controlword(0x06, 0), C::shutdown);
  EXPECT_EQ(decode_controlword(0x07, 0), C::switch_on);
  EXPECT_EQ(decode_controlword(0x0F, 0), C::enable_operation);
  EXPECT_EQ(decode_controlword(0x00, 0), C::disable_voltage);
  EXPECT_EQ(decode_controlword(0x0D, 0), C::disable_voltage);  // bit 1 low is disable voltage
  EXPECT_EQ(decode_controlword(0x02, 0), C::quick_stop);
  EXPECT_EQ(decode_controlword(0x0B, 0), C::quick_stop);
  EXPECT_EQ(decode_controlword(0x80, 0x00), C::fault_reset);  // the rising edge
  EXPECT_EQ(decode_controlword(0x80, 0x80), C::none);         // held: no second reset
}

TEST(Cia402, DeviceTransitionTable) {
  EXPECT_EQ(device_transition(S::switch_on_disabled, C::shutdown), S::ready_to_switch_on);        // 2
  EXPECT_EQ(device_transition(S::ready_to_switch_on, C::switch_on), S::switched_on);              // 3
  EXPECT_EQ(device_transition(S::switched_on, C::enable_operation), S::operation_enabled);        // 4
  EXPECT_EQ(device_transition(S::operation_enabled, C::switch_on), S::switched_on);               // 5
  EXPECT_EQ(device_transition(S::switched_on, C::shutdown), S::ready_to_switch_on);               // 6
  EXPECT_EQ(device_transition(S::ready_to_switch_on, C::quick_stop), S::switch_on_disabled);      // 7
  EXPECT_EQ(device_transition(S::operation_enabled, C::shutdown), S::ready_to_switch_on);         // 8
  EXPECT_EQ(device_transition(S::operation_enabled, C::disable_voltage), S::switch_on_disabled);  // 9
  EXPECT_EQ(device_transition(S::switched_on, C::disable_voltage), S::switch_on_disabled);        // 10
  EXPECT_EQ(device_transition(S::operation_enabled, C::quick_stop), S::quick_stop_active);        // 11
  EXPECT_EQ(device_transition(S::quick_stop_active, C::disable_voltage), S::switch_on_disabled);  // 12
  EXPECT_EQ(device_transition(S::fault, C::fault_reset), S::switch_on_disabled);                  // 15
  EXPECT_EQ(device_transition(S::fault, C::enable_operation), S::fault);
  EXPECT_EQ(device_transition(S::switch_on_disabled, C::enable_operation), S::switch_on_disabled);
  EXPECT_EQ(device_transition(S::ready_to_switch_on, C::enable_operation), S::switched_on);  // 3, then 4
}

// A device that follows the controlword instantly, to drive the master against.
struct InstantDevice {
  S state = S::switch_on_disabled;
  std::uint16_t previous = 0;
  std::uint16_t apply(std::uint16_t cw) {
    state = device_transition(state, decode_controlword(cw, previous));
    previous = cw;
    return encode_statusword(state);
  }
};

TEST(Cia402Master, WalksUpToOperationEnabledOneTransitionAtATime) {
  Cia402Master m;
  EXPECT_EQ(m.step(0), Cia402Progress::no_status);
  InstantDevice dev;
  m.set_target(Cia402Target::operation_enabled, 0);
  m.on_statusword(encode_statusword(dev.state), 0);
  std::vector<std::uint16_t> sent;
  for (int k = 1; k < 10 && m.step(k) != Cia402Progress::reached; ++k) {
    sent.push_back(m.controlword());
    m.on_statusword(dev.apply(m.controlword()), k);
  }
  EXPECT_TRUE(m.reached());
  EXPECT_EQ(m.state(), S::operation_enabled);
  EXPECT_EQ(sent, (std::vector<std::uint16_t>{0x06, 0x07, 0x0F}));
  EXPECT_EQ(m.controlword(), 0x0F);  // held while enabled
}

TEST(Cia402Master, DisableAndQuickStop) {
  Cia402Master m;
  m.on_statusword(encode_statusword(S::operation_enabled), 0);
  m.set_target(Cia402Target::switched_on, 0);
  m.step(1);
  EXPECT_EQ(m.controlword(), controlword::kDisableOperation);
  m.set_target(Cia402Target::switch_on_disabled, 1);
  m.step(2);
  EXPECT_EQ(m.controlword(), controlword::kDisableVoltage);
  m.set_target(Cia402Target::quick_stop, 2);
  m.step(3);
  EXPECT_EQ(m.controlword(), controlword::kQuickStop);
  m.on_statusword(encode_statusword(S::quick_stop_active), 3);
  EXPECT_EQ(m.step(4), Cia402Progress::reached);
  m.on_statusword(encode_statusword(S::switch_on_disabled), 5);  // after the ramp
  EXPECT_EQ(m.step(6), Cia402Progress::reached);
}

// The statusword TPDO has an inhibit time: the statusword in hand may predate a command. A
// disable then an enable within it must not read the old "operation enabled" as reached; a
// target the drive is already in (no change, so no statusword) is reached after the grace.
TEST(Cia402Master, ATargetIsReachedOnAStatuswordNewerThanItOrAfterTheGrace) {
  Cia402Timeouts t;
  t.status_grace_ns = 25;
  Cia402Master m(t);
  m.on_statusword(encode_statusword(S::operation_enabled), 0);
  m.set_target(Cia402Target::operation_enabled, 0);
  EXPECT_EQ(m.step(1), Cia402Progress::reached);
  m.set_target(Cia402Target::switch_on_disabled, 2);  // the drive goes there; its statusword is held
  m.step(3);
  m.set_target(Cia402Target::operation_enabled, 4);  // the stale statusword still says enabled
  EXPECT_EQ(m.step(5), Cia402Progress::in_progress) << "not on a statusword older than the target";
  m.on_statusword(encode_statusword(S::switch_on_disabled), 12);  // the held one arrives
  EXPECT_EQ(m.step(13), Cia402Progress::in_progress);
  EXPECT_EQ(m.controlword(), controlword::kShutdown) << "walked up from switch on disabled";
  // Held in switch on disabled (safe torque off), asked to disable: no change, no statusword.
  Cia402Master h(t);
  h.on_statusword(encode_statusword(S::switch_on_disabled), 0);
  h.set_target(Cia402Target::operation_enabled, 10);
  h.step(11);
  h.set_target(Cia402Target::switch_on_disabled, 20);
  EXPECT_EQ(h.step(30), Cia402Progress::in_progress);
  EXPECT_EQ(h.step(46), Cia402Progress::reached) << "after the grace";
}

TEST(Cia402Master, TransitionTimeout) {
  Cia402Master m({1000});
  m.on_statusword(encode_statusword(S::switch_on_disabled), 0);
  m.set_target(Cia402Target::operation_enabled, 0);
  EXPECT_EQ(m.step(0), Cia402Progress::in_progress);  // shutdown commanded at 0: the clock starts
  EXPECT_EQ(m.step(500), Cia402Progress::in_progress);
  EXPECT_EQ(m.step(1000), Cia402Progress::in_progress);
  EXPECT_EQ(m.step(1001), Cia402Progress::timeout);
  EXPECT_EQ(m.timeouts(), 1U);
  EXPECT_EQ(m.timeout_state(), S::switch_on_disabled);
  m.on_statusword(encode_statusword(S::ready_to_switch_on), 1100);  // late answer: still latched
  EXPECT_EQ(m.step(1100), Cia402Progress::timeout);
  m.set_target(Cia402Target::operation_enabled, 1200);  // the caller retries
  EXPECT_EQ(m.step(1200), Cia402Progress::in_progress);
  EXPECT_EQ(m.controlword(), controlword::kSwitchOn);
}

TEST(Cia402Master, FaultNeedsAnExplicitResetWithAnEdge) {
  Cia402Master m({1000});
  m.set_target(Cia402Target::operation_enabled, 0);
  m.on_statusword(encode_statusword(S::fault), 0);
  EXPECT_EQ(m.step(1), Cia402Progress::fault);
  EXPECT_EQ(m.step(5000), Cia402Progress::fault);  // no auto-reset, no timeout
  EXPECT_EQ(m.controlword(), controlword::kDisableVoltage);
  m.request_fault_reset(5000);
  EXPECT_EQ(m.step(5001), Cia402Progress::in_progress);
  EXPECT_EQ(m.controlword() & 0x80, 0);  // bit 7 low first ...
  m.step(5002);
  EXPECT_EQ(m.controlword(), controlword::kFaultReset);  // ... then the edge
  InstantDevice dev{S::fault, 0};
  dev.apply(0x00);
  m.on_statusword(dev.apply(m.controlword()), 5003);
  EXPECT_EQ(m.state(), S::switch_on_disabled);
  m.step(5004);
  EXPECT_EQ(m.controlword(), controlword::kShutdown);  // back on the way to the target, bit 7 low
}

TEST(Cia402Master, FaultResetThatDoesNotTakeTimesOut) {
  Cia402Master m({1000});
  m.on_statusword(encode_statusword(S::fault), 0);
  m.request_fault_reset(0);
  m.step(1);
  m.step(2);
  EXPECT_EQ(m.step(1500), Cia402Progress::timeout);
  EXPECT_EQ(m.step(1600), Cia402Progress::fault);  // the request is spent
}

}  // namespace
}  // namespace pkmd::canopen
