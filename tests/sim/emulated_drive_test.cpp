// SPDX-License-Identifier: Apache-2.0
#include "pkmd/sim/emulated_drive.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>
#include <vector>

#include "../support/can_rig.hpp"
#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/canopen/emcy.hpp"
#include "pkmd/canopen/heartbeat.hpp"
#include "pkmd/canopen/objects.hpp"
#include "pkmd/canopen/sdo.hpp"
#include "pkmd/canopen/sync.hpp"
#include "pkmd/drivers/loopback.hpp"

namespace pkmd::sim {
namespace {

using canopen::Cia402State;
using canopen::NmtState;
using drivers::Frame;
using drivers::IoResult;
using drivers::LoopbackBus;
using drivers::LoopbackEndpoint;
namespace obj = canopen::object;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kPeriod = 500'000;

// One emulated drive (node 1 of the default layout) and a hand-driven master endpoint.
struct Bench {
  LoopbackBus bus{"bench"};
  std::unique_ptr<LoopbackEndpoint> master = bus.open();
  std::unique_ptr<LoopbackEndpoint> port = bus.open();
  test::FakeHardware hw;
  EmulatedDriveConfig config;
  std::unique_ptr<EmulatedDrive> drive;
  std::int64_t now = 0;

  explicit Bench(EmulatedDriveConfig c = {}, bool keep_can = false) : config(c) {
    if (!keep_can) config.can = canopen::default_bus_layout().drives[0];
    drive = std::make_unique<EmulatedDrive>(config, hw, *port);
    drive->power_on(now);
  }
  void send(const Frame& f) { ASSERT_EQ(master->send(f), IoResult::ok); }
  std::vector<Frame> step(std::int64_t dt = kPeriod) {
    now += dt;
    drive->step(now);
    std::vector<Frame> out;
    Frame f;
    while (master->receive(f) == IoResult::ok) out.push_back(f);
    return out;
  }
  canopen::SdoResponse sdo(const canopen::SdoRequest& r) {
    send(canopen::encode_sdo_request(1, r));
    for (const Frame& f : step()) {
      std::uint8_t node = 0;
      canopen::SdoResponse resp;
      if (canopen::decode_sdo_response(f, node, resp) == drivers::DecodeResult::ok) return resp;
    }
    ADD_FAILURE() << "no SDO response";
    return {};
  }
  std::uint32_t write(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) {
    const canopen::SdoResponse r = sdo({canopen::SdoService::download, index, sub, size, value});
    return r.kind == canopen::SdoResponseKind::abort ? r.abort_code : 0;
  }
  std::uint32_t read(std::uint16_t index, std::uint8_t sub) {
    return sdo({canopen::SdoService::upload, index, sub, 0, 0}).value;
  }
  void controlword(std::uint16_t cw) {
    Frame f = drivers::make_frame(0x301, {});
    f.len = 2;
    drivers::put_le(f, 0, 2, cw);
    send(f);
  }
  void current_ma(std::int16_t ma) {
    Frame f = drivers::make_frame(0x201, {});
    f.len = 4;
    drivers::put_le(f, 0, 2, static_cast<std::uint16_t>(ma));
    drivers::put_le(f, 2, 2, 0xBEEF);  // the other drive's half
    send(f);
  }
  // Pre-operational -> mode 10 -> operational -> operation enabled.
  void bring_up() {
    sdo({canopen::SdoService::download, obj::kModesOfOperation, 0, 1, 10});
    send(canopen::encode_nmt(canopen::NmtCommand::start, 0));
    step();
    for (std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}}) {
      controlword(cw);
      send(canopen::encode_sync());
      current_ma(0);
      step();
    }
    ASSERT_EQ(drive->state(), Cia402State::operation_enabled);
  }
};

TEST(EmulatedDrive, BootsIntoPreOperationalWithABootUpMessage) {
  Bench b;
  Frame f;
  ASSERT_EQ(b.master->receive(f), IoResult::ok);
  std::uint8_t node = 0;
  NmtState s = NmtState::stopped;
  ASSERT_EQ(canopen::decode_heartbeat(f, node, s), drivers::DecodeResult::ok);
  EXPECT_EQ(node, 1);
  EXPECT_EQ(s, NmtState::boot_up);
  EXPECT_EQ(b.drive->nmt_state(), NmtState::pre_operational);
  EXPECT_EQ(b.drive->state(), Cia402State::switch_on_disabled);
  b.send(canopen::encode_sync());
  b.step();
  EXPECT_EQ(b.drive->counters().syncs, 0U);  // no PDOs before NMT start
}

TEST(EmulatedDrive, SdoServer) {
  Bench b;
  using canopen::SdoService;
  canopen::SdoResponse r = b.sdo({SdoService::upload, obj::kIdentity, obj::kIdentityVendor, 0, 0});
  EXPECT_EQ(r.kind, canopen::SdoResponseKind::upload_data);
  EXPECT_EQ(r.value, 0x504BU);
  EXPECT_EQ(b.sdo({SdoService::upload, obj::kIdentity, obj::kIdentityProduct, 0, 0}).value, 0x402U);
  EXPECT_EQ(b.sdo({SdoService::upload, obj::kIdentity, 0, 0, 0}).value, 4U);
  EXPECT_EQ(b.sdo({SdoService::upload, obj::kDeviceType, 0, 0, 0}).value & 0xFFFFU, 402U);
  EXPECT_EQ(b.sdo({SdoService::upload, obj::kStatusword, 0, 0, 0}).value & 0x4FU, 0x40U);  // switch-on disabled
  EXPECT_EQ(b.sdo({SdoService::upload, obj::kMotorRatedCurrent, 0, 0, 0}).value, 10000U);  // [mA]
  // Mode of operation: 10 accepted and displayed, 8 refused.
  r = b.sdo({SdoService::download, obj::kModesOfOperation, 0, 1, 10});
  EXPECT_EQ(r.kind, canopen::SdoResponseKind::download_done);
  EXPECT_EQ(b.sdo({SdoService::upload, obj::kModesDisplay, 0, 0, 0}).value, 10U);
  r = b.sdo({SdoService::download, obj::kModesOfOperation, 0, 1, 8});
  EXPECT_EQ(r.kind, canopen::SdoResponseKind::abort);
  EXPECT_EQ(r.abort_code, canopen::sdo_abort::kInvalidValue);
  // Heartbeat time.
  EXPECT_EQ(b.sdo({SdoService::download, obj::kHeartbeatProducer, 0, 2, 20}).kind,
            canopen::SdoResponseKind::download_done);
  EXPECT_EQ(b.drive->heartbeat_period_ms(), 20);
  // The abort codes a client must handle.
  EXPECT_EQ(b.sdo({SdoService::upload, 0x2222, 0, 0, 0}).abort_code, canopen::sdo_abort::kNoObject);
  EXPECT_EQ(b.sdo({SdoService::upload, obj::kIdentity, 9, 0, 0}).abort_code, canopen::sdo_abort::kNoSubindex);
  EXPECT_EQ(b.sdo({SdoService::upload, obj::kStatusword, 3, 0, 0}).abort_code, canopen::sdo_abort::kNoSubindex);
  EXPECT_EQ(b.sdo({SdoService::download, obj::kStatusword, 0, 2, 0}).abort_code, canopen::sdo_abort::kReadOnly);
  EXPECT_EQ(b.sdo({SdoService::download, obj::kHeartbeatProducer, 0, 4, 20}).abort_code,
            canopen::sdo_abort::kTypeLengthHigh);
  EXPECT_EQ(b.sdo({SdoService::download, obj::kModesOfOperation, 0, 2, 10}).abort_code,
            canopen::sdo_abort::kTypeLengthHigh);
  EXPECT_GE(b.drive->counters().sdo_aborts, 7U);
}

TEST(EmulatedDrive, HeartbeatProducer) {
  EmulatedDriveConfig c;
  c.heartbeat_period_ms = 10;
  Bench b(c);
  b.step(0);  // drop the boot-up message
  int beats = 0;
  for (int k = 0; k < 100; ++k) {  // 50 ms
    for (const Frame& f : b.step()) beats += f.id == canopen::heartbeat_id(1) ? 1 : 0;
  }
  EXPECT_EQ(beats, 5);
}

TEST(EmulatedDrive, StateMachineFollowsTheControlword) {
  Bench b;
  b.send(canopen::encode_nmt(canopen::NmtCommand::start, 1));
  b.step();
  EXPECT_EQ(b.drive->nmt_state(), NmtState::operational);
  b.controlword(0x06);
  b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::ready_to_switch_on);
  // "Switch on + enable operation" from ready to switch on: two transitions (3 then 4).
  b.controlword(0x0F);
  b.send(canopen::encode_sync());
  b.current_ma(0);
  b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::operation_enabled);
  // The statusword went out as an event-driven TPDO2.
  bool status_seen = false;
  b.controlword(0x07);
  for (const Frame& f : b.step()) {
    if (f.id == 0x281)
      status_seen =
          canopen::decode_statusword(static_cast<std::uint16_t>(drivers::get_le(f, 0, 2))) == Cia402State::switched_on;
  }
  EXPECT_TRUE(status_seen);
  b.controlword(0x00);
  b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::switch_on_disabled);
  EXPECT_FALSE(b.hw.enabled);
}

TEST(EmulatedDrive, SynchronousCommandsAndEncoderLatch) {
  Bench b;
  b.bring_up();
  b.hw.position = 12345;
  b.current_ma(-1500);  // arrives in cycle k ...
  std::vector<Frame> out = b.step();
  EXPECT_NE(b.hw.amps, -1.5);  // ... not applied without SYNC
  b.hw.position = 20000;       // the encoder is read at the SYNC below, not when the RPDO came
  b.send(canopen::encode_sync());
  b.current_ma(3000);  // the next command, sent after this SYNC in the real cycle order
  out = b.step();
  EXPECT_DOUBLE_EQ(b.hw.amps, -1.5);  // the command received before the SYNC acts at the SYNC
  EXPECT_TRUE(b.hw.enabled);
  bool tpdo = false;
  for (const Frame& f : out) {
    if (f.id == 0x181) {
      tpdo = true;
      EXPECT_EQ(f.len, 4);
      EXPECT_EQ(static_cast<std::int32_t>(drivers::get_le(f, 0, 4)), 20000);
    }
  }
  EXPECT_TRUE(tpdo);
  b.send(canopen::encode_sync());
  b.step();
  EXPECT_DOUBLE_EQ(b.hw.amps, 3.0);
  // Clamped at the current limit.
  b.current_ma(30000);
  b.send(canopen::encode_sync());
  b.step();
  EXPECT_DOUBLE_EQ(b.hw.amps, 25.0);
}

// latch_at_bus_time (pkm-plant on a kernel bus under the wall clock): the encoder is the one
// of the instant the SYNC reached the bus (its receive timestamp), not of the later instant
// the process got to it. Here the drive steps 3 ms after the SYNC was sent; the fake strut
// moves 1 count per us, so the TPDO shows the age asked for: at least 3 ms, at most the
// clamp of 10 periods (5 ms). Without the option: the position at the step, no age.
TEST(EmulatedDrive, EncoderLatchedAtTheSyncsBusTimeWhenAsked) {
  for (bool at_bus_time : {false, true}) {
    EmulatedDriveConfig c;
    c.latch_at_bus_time = at_bus_time;
    Bench b(c);
    b.bring_up();
    b.hw.position = 100000;
    b.send(canopen::encode_sync());
    std::this_thread::sleep_for(std::chrono::milliseconds(3));
    std::int32_t latched = 0;
    bool tpdo = false;
    for (const Frame& f : b.step()) {
      if (f.id != 0x181) continue;
      tpdo = true;
      latched = static_cast<std::int32_t>(drivers::get_le(f, 0, 4));
    }
    ASSERT_TRUE(tpdo);
    if (at_bus_time) {
      EXPECT_GE(b.hw.last_age_ns, 3'000'000);
      EXPECT_LE(b.hw.last_age_ns, 10 * kPeriod);
      EXPECT_EQ(latched, 100000 - static_cast<std::int32_t>(b.hw.last_age_ns / 1000));
    } else {
      EXPECT_EQ(b.hw.last_age_ns, -1);
      EXPECT_EQ(latched, 100000);
    }
  }
}

TEST(EmulatedDrive, SyncTimeoutDisablesTheOutput) {
  Bench b;
  b.bring_up();
  b.current_ma(2000);
  b.send(canopen::encode_sync());
  b.step();
  b.send(canopen::encode_sync());
  b.step();
  ASSERT_TRUE(b.hw.enabled);
  // The master falls silent: after N = 10 periods without SYNC the drive turns its output off.
  std::vector<Frame> out;
  for (int k = 0; k < 9; ++k) {
    out = b.step();
    ASSERT_EQ(b.drive->state(), Cia402State::operation_enabled) << k;
  }
  bool emcy = false;
  for (int k = 0; k < 3; ++k) {
    for (const Frame& f : b.step()) {
      std::uint8_t node = 0;
      canopen::Emcy e;
      if (canopen::decode_emcy(f, node, e) == drivers::DecodeResult::ok) {
        emcy = true;
        EXPECT_EQ(e.code, canopen::emcy_code::kCommunication);
        EXPECT_NE(e.error_register & canopen::error_register::kCommunication, 0);
      }
    }
  }
  EXPECT_TRUE(emcy);
  EXPECT_FALSE(b.hw.enabled);
  EXPECT_DOUBLE_EQ(b.hw.amps, 0.0);
  EXPECT_EQ(b.drive->state(), Cia402State::fault);
  EXPECT_EQ(b.drive->counters().sync_timeouts, 1U);
}

TEST(EmulatedDrive, RpdoTimeoutCanEndInSwitchOnDisabled) {
  EmulatedDriveConfig c;
  c.sync_loss_reaction = SyncLossReaction::switch_on_disabled;
  c.sync_timeout_periods = 4;
  Bench b(c);
  b.bring_up();
  // SYNCs keep coming, currents do not. The first SYNC still has bring_up()'s RPDO; the
  // fourth SYNC after it without one trips the watchdog.
  for (int k = 0; k < 4; ++k) {
    b.send(canopen::encode_sync());
    b.step();
    ASSERT_EQ(b.drive->state(), Cia402State::operation_enabled) << k;
  }
  b.send(canopen::encode_sync());
  b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::switch_on_disabled);
  EXPECT_FALSE(b.hw.enabled);
  EXPECT_EQ(b.drive->counters().rpdo_timeouts, 1U);
  EXPECT_EQ(b.drive->last_emcy_code(), canopen::emcy_code::kRpdoTimeout);
}

TEST(EmulatedDrive, InjectedFaultAndReset) {
  Bench b;
  b.bring_up();
  b.drive->inject_fault(canopen::emcy_code::kTemperature, canopen::error_register::kTemperature, b.now);
  std::vector<Frame> out = b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::fault);
  EXPECT_FALSE(b.hw.enabled);
  bool emcy = false;
  for (const Frame& f : out) emcy = emcy || f.id == canopen::emcy_id(1);
  EXPECT_TRUE(emcy);
  EXPECT_NE(b.drive->error_register() & canopen::error_register::kTemperature, 0);
  EXPECT_NE(b.drive->statusword() & canopen::statusword::kFault, 0);
  b.controlword(0x0F);  // enabling does nothing in fault
  b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::fault);
  b.controlword(0x80);  // the edge
  out = b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::switch_on_disabled);
  EXPECT_EQ(b.drive->error_register(), 0);
  EXPECT_EQ(b.drive->last_emcy_code(), canopen::emcy_code::kNoError);
}

// Safe torque off: power stage off, switch on disabled, no fault and no EMCY; the drive
// refuses to be walked up until the input is released, then follows the controlword again.
TEST(EmulatedDrive, SafeTorqueOffHoldsSwitchOnDisabledWithoutAFault) {
  Bench b;
  b.bring_up();
  b.drive->set_safe_torque_off(true, b.now);
  std::vector<Frame> out = b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::switch_on_disabled);
  EXPECT_FALSE(b.hw.enabled);
  for (const Frame& f : out) EXPECT_NE(f.id, canopen::emcy_id(1)) << "no EMCY";
  EXPECT_EQ(b.drive->statusword() & canopen::statusword::kFault, 0);
  for (std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}}) {
    b.controlword(cw);
    b.step();
    EXPECT_EQ(b.drive->state(), Cia402State::switch_on_disabled) << cw;
  }
  b.drive->set_safe_torque_off(false, b.now);
  for (std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}}) {
    b.controlword(cw);
    b.send(canopen::encode_sync());
    b.current_ma(0);
    b.step();
  }
  EXPECT_EQ(b.drive->state(), Cia402State::operation_enabled);
}

TEST(EmulatedDrive, StuckEncoderAndTxFaults) {
  Bench b;
  b.bring_up();
  b.hw.position = 100;
  b.send(canopen::encode_sync());
  b.current_ma(0);
  b.step();
  b.drive->set_encoder_stuck(true);
  b.hw.position = 200;
  b.send(canopen::encode_sync());
  b.current_ma(0);
  b.step();
  EXPECT_EQ(b.drive->latched_position(), 100);
  b.drive->set_encoder_stuck(false);

  // Corrupt every frame: TPDOs arrive one byte short.
  b.drive->set_tx_faults({0, 1, 0});
  b.send(canopen::encode_sync());
  b.current_ma(0);
  for (const Frame& f : b.step()) {
    if (f.id == 0x181) {
      EXPECT_EQ(f.len, 3);
    }
  }
  // Delay: the TPDO leaves 2 ms later.
  b.drive->set_tx_faults({0, 0, 2 * kMs});
  b.send(canopen::encode_sync());
  b.current_ma(0);
  int tpdos = 0;
  for (const Frame& f : b.step()) tpdos += f.id == 0x181 ? 1 : 0;
  EXPECT_EQ(tpdos, 0);
  for (int k = 0; k < 4; ++k) {
    for (const Frame& f : b.step()) tpdos += f.id == 0x181 ? 1 : 0;
  }
  EXPECT_EQ(tpdos, 1);
  // Drop every second frame.
  b.drive->set_tx_faults({2, 0, 0});
  tpdos = 0;
  for (int k = 0; k < 10; ++k) {
    b.send(canopen::encode_sync());
    b.current_ma(0);
    for (const Frame& f : b.step()) tpdos += f.id == 0x181 ? 1 : 0;
  }
  EXPECT_EQ(tpdos, 5);
  EXPECT_GE(b.drive->counters().tx_dropped, 5U);
  EXPECT_GE(b.drive->counters().tx_corrupted, 1U);
  EXPECT_GE(b.drive->counters().tx_delayed, 1U);
}

TEST(EmulatedDrive, MalformedAndForeignFramesAreCountedAndIgnored) {
  Bench b;
  b.bring_up();
  const std::uint64_t before = b.drive->counters().malformed;
  b.send(drivers::make_frame(0x201, {1, 2}));        // short RPDO
  b.send(drivers::make_frame(0x080, {0}));           // SYNC counter 0
  b.send(drivers::make_frame(0x000, {0x05, 1}));     // no such NMT command
  b.send(drivers::make_frame(0x601, {0x40, 0x41}));  // short SDO
  b.send(drivers::make_frame(0x182, {1, 2, 3, 4}));  // another node's TPDO
  b.step();
  EXPECT_EQ(b.drive->counters().malformed - before, 4U);
  EXPECT_GE(b.drive->counters().foreign, 1U);
  EXPECT_EQ(b.drive->state(), Cia402State::operation_enabled);
  // A flood of 10^5 frames on its own identifiers, in bursts the queue holds.
  for (int burst = 0; burst < 1000; ++burst) {
    for (int i = 0; i < 100; ++i) b.send(drivers::make_frame(i % 2 == 0 ? 0x201 : 0x301, {1}));
    b.send(canopen::encode_sync());
    b.current_ma(0);
    b.step();
  }
  EXPECT_EQ(b.drive->counters().malformed - before, 4U + 100000U);
  EXPECT_EQ(b.drive->state(), Cia402State::operation_enabled);
  EXPECT_EQ(b.port->counters().rx_dropped, 0U);
}

TEST(EmulatedDrive, NmtResetNodeRestarts) {
  Bench b;
  b.bring_up();
  b.send(canopen::encode_nmt(canopen::NmtCommand::reset_node, 1));
  std::vector<Frame> out = b.step();
  EXPECT_EQ(b.drive->nmt_state(), NmtState::pre_operational);
  EXPECT_EQ(b.drive->state(), Cia402State::switch_on_disabled);
  EXPECT_EQ(b.drive->mode(), 0);
  EXPECT_FALSE(b.hw.enabled);
  bool boot_up = false;
  for (const Frame& f : out) boot_up = boot_up || (f.id == 0x701 && f.data[0] == 0);
  EXPECT_TRUE(boot_up);
}

// next_due_ns: a process that blocks until then (pkm-plant) runs the watchdog and the
// heartbeat on time, and a pending state transition at once.
TEST(EmulatedDrive, NextDueTimeCoversTheWatchdogAndTheHeartbeat) {
  EmulatedDriveConfig c;
  c.heartbeat_period_ms = 10;
  c.status_event_ns = 0;
  Bench b(c);
  b.step(0);
  EXPECT_EQ(b.drive->next_due_ns(), b.now + 10'000'000);  // the next heartbeat
  b.bring_up();
  b.send(canopen::encode_sync());
  b.current_ma(0);
  b.step();
  const std::int64_t last_sync = b.now;
  // Enabled: the watchdog expires 10 periods after the last SYNC, before the next heartbeat.
  EXPECT_EQ(b.drive->next_due_ns(), last_sync + 10 * kPeriod + 1);
  b.now = b.drive->next_due_ns() - 1;
  b.step(0);
  EXPECT_EQ(b.drive->state(), Cia402State::operation_enabled);
  b.step(1);  // exactly at the due time: output off, fault reaction
  EXPECT_FALSE(b.drive->output_enabled());
  EXPECT_FALSE(b.hw.enabled);
  EXPECT_EQ(b.drive->counters().sync_timeouts, 1U);
  // A transition still to take (fault reaction -> fault): due at once.
  ASSERT_EQ(b.drive->state(), Cia402State::fault_reaction_active);
  EXPECT_EQ(b.drive->next_due_ns(), b.now);
  b.step(0);
  EXPECT_EQ(b.drive->state(), Cia402State::fault);
  EXPECT_GT(b.drive->next_due_ns(), b.now);  // only the heartbeat now
}

namespace dyn {
constexpr std::uint32_t kInvalid = 0x80000000U;
using canopen::sdo_abort::kInvalidValue;
using canopen::sdo_abort::kNoObject;
using canopen::sdo_abort::kNotMappable;
using canopen::sdo_abort::kPdoLength;
using canopen::sdo_abort::kUnsupportedAccess;
using canopen::sdo_abort::kValueTooHigh;
using canopen::sdo_abort::kValueTooLow;

// A drive fresh from its vendor: the EDS's PDO defaults.
EmulatedDriveConfig fresh() {
  EmulatedDriveConfig c;
  c.preconfigured = false;
  return c;
}
std::vector<Frame> with_id(const std::vector<Frame>& frames, std::uint32_t id) {
  std::vector<Frame> out;
  for (const Frame& f : frames)
    if (f.id == id) out.push_back(f);
  return out;
}
}  // namespace dyn

TEST(EmulatedDriveMapping, ARemappedTpduSendsTheNewLayout) {
  using namespace dyn;
  Bench b(fresh());
  b.hw.position = 0x01020304;
  // Family A's default TPDO1 is the statusword alone, event-driven: remapped to position +
  // statusword, every SYNC, by the CiA 301 procedure.
  EXPECT_EQ(b.read(0x1A00, 0), 1U);
  EXPECT_EQ(b.write(0x1800, 1, kInvalid | 0x181, 4), 0U);
  EXPECT_EQ(b.write(0x1800, 2, 1, 1), 0U);
  EXPECT_EQ(b.write(0x1A00, 0, 0, 1), 0U);
  EXPECT_EQ(b.write(0x1A00, 1, 0x60640020, 4), 0U);
  EXPECT_EQ(b.write(0x1A00, 2, 0x60410010, 4), 0U);
  EXPECT_EQ(b.write(0x1A00, 0, 2, 1), 0U);
  EXPECT_EQ(b.write(0x1800, 1, 0x181, 4), 0U);
  EXPECT_EQ(b.write(0x1801, 1, kInvalid | 0x281, 4), 0U);  // its default TPDO2 off
  b.send(canopen::encode_nmt(canopen::NmtCommand::start, 1));
  b.step();
  b.send(canopen::encode_sync());
  const std::vector<Frame> tpdo = with_id(b.step(), 0x181);
  ASSERT_EQ(tpdo.size(), 1U);
  EXPECT_EQ(tpdo[0].len, 6);
  EXPECT_EQ(drivers::get_le(tpdo[0], 0, 4), 0x01020304U);
  EXPECT_EQ(drivers::get_le(tpdo[0], 4, 2), b.drive->statusword());
  EXPECT_TRUE(with_id(b.step(), 0x281).empty()) << "TPDO2 switched off";
  // A controlword through its default RPDO2 (0x301, mode 0x6060) is not one: RPDO1 (0x201,
  // controlword + current) is. An RPDO of the wrong length is counted, not processed.
  Frame f = drivers::make_frame(0x201, {0x06, 0x00, 0x00, 0x00});
  b.send(f);
  b.step();
  EXPECT_EQ(b.drive->state(), Cia402State::ready_to_switch_on);
  b.send(drivers::make_frame(0x201, {0x07, 0x00}));
  b.step();
  EXPECT_EQ(b.drive->counters().pdo_length_errors, 1U);
  EXPECT_EQ(b.drive->state(), Cia402State::ready_to_switch_on);
}

TEST(EmulatedDriveMapping, InvalidMappingsAreAbortedWithTheirCodes) {
  using namespace dyn;
  Bench b;  // preconfigured: pkmd's layout, valid
  EXPECT_EQ(b.write(0x1A00, 0, 0, 1), kUnsupportedAccess) << "mapping of a valid PDO";
  EXPECT_EQ(b.write(0x1800, 1, 0x182, 4), kInvalidValue) << "COB-ID of a valid PDO";
  EXPECT_EQ(b.write(0x1800, 1, 0x20000181, 4), kInvalidValue) << "29-bit identifiers";
  ASSERT_EQ(b.write(0x1800, 1, kInvalid | 0x181, 4), 0U);
  EXPECT_EQ(b.write(0x1A00, 1, 0x60640020, 4), kUnsupportedAccess) << "entry while the count is not 0";
  ASSERT_EQ(b.write(0x1A00, 0, 0, 1), 0U);
  EXPECT_EQ(b.write(0x1A00, 1, 0x20000010, 4), kNoObject);
  EXPECT_EQ(b.write(0x1A00, 1, 0x10170010, 4), kNotMappable) << "0x1017 has PDOMapping=0";
  EXPECT_EQ(b.write(0x1A00, 1, 0x60640010, 4), kNotMappable) << "a 32-bit object mapped as 16";
  EXPECT_EQ(b.write(0x1A00, 1, 0x00060020, 4), kNotMappable) << "a 16-bit dummy mapped as 32";
  EXPECT_EQ(b.write(0x1A00, 1, 0x00060010, 4), kNotMappable) << "a dummy in a TPDO";
  ASSERT_EQ(b.write(0x1A00, 1, 0x60640020, 4), 0U);
  ASSERT_EQ(b.write(0x1A00, 2, 0x60640020, 4), 0U);
  ASSERT_EQ(b.write(0x1A00, 3, 0x60410010, 4), 0U);
  EXPECT_EQ(b.write(0x1A00, 0, 3, 1), kPdoLength) << "80 bits in a classical frame";
  EXPECT_EQ(b.write(0x1A00, 0, 9, 1), kValueTooHigh) << "the EDS's HighLimit=8";
  ASSERT_EQ(b.write(0x1A00, 0, 2, 1), 0U);
  EXPECT_EQ(b.write(0x1800, 2, 241, 1), kInvalidValue) << "transmission type 241..253";
  EXPECT_EQ(b.write(0x1800, 1, 0x080, 4), kInvalidValue) << "the SYNC identifier";
  EXPECT_EQ(b.write(0x1800, 1, 0x181, 4), 0U);
  // An RPDO maps only what the master may write.
  ASSERT_EQ(b.write(0x1400, 1, kInvalid | 0x201, 4), 0U);
  ASSERT_EQ(b.write(0x1600, 0, 0, 1), 0U);
  EXPECT_EQ(b.write(0x1600, 1, 0x60410010, 4), kNotMappable) << "the statusword is read-only";
  // Values against the EDS's limits and the profile's.
  EXPECT_EQ(b.write(0x1019, 0, 250, 1), kValueTooHigh);
  EXPECT_EQ(b.write(0x6007, 0, 5, 2), kValueTooHigh);
  EXPECT_EQ(b.write(0x6007, 0, static_cast<std::uint16_t>(-1), 2), kValueTooLow) << "manufacturer-specific: none";
  // CiA 301: the SYNC counter only while 0x1006 is 0; the inhibit time only while not valid.
  EXPECT_EQ(b.write(0x1019, 0, 10, 1), 0U);
  ASSERT_EQ(b.write(0x1006, 0, 500, 4), 0U);
  EXPECT_EQ(b.write(0x1019, 0, 0, 1), canopen::sdo_abort::kDeviceState);
  EXPECT_EQ(b.write(0x1801, 3, 10, 2), kInvalidValue) << "TPDO2 is valid";
  // The identifiers CiA 301 reserves.
  ASSERT_EQ(b.write(0x1801, 1, kInvalid | 0x281, 4), 0U);
  EXPECT_EQ(b.write(0x1801, 3, 10, 2), 0U);
  for (std::uint32_t id : {0x001U, 0x07FU, 0x101U, 0x180U, 0x581U, 0x601U, 0x6E0U, 0x701U, 0x7FFU})
    EXPECT_EQ(b.write(0x1801, 1, id, 4), kInvalidValue) << std::hex << id;
  EXPECT_EQ(b.write(0x1801, 1, 0x281, 4), 0U);
}

TEST(EmulatedDriveMapping, ResetCommunicationRestoresTheEdsDefaults) {
  using namespace dyn;
  Bench b(fresh());
  ASSERT_EQ(b.write(0x1800, 1, kInvalid | 0x181, 4), 0U);
  ASSERT_EQ(b.write(0x1017, 0, 30, 2), 0U);
  b.send(canopen::encode_nmt(canopen::NmtCommand::reset_communication, 0));
  b.step();
  EXPECT_EQ(b.read(0x1800, 1), 0x181U) << "$NODEID+0x180";
  EXPECT_EQ(b.read(0x1017, 0), 0U);
  EXPECT_TRUE(b.drive->tpdo_valid(0));
}

TEST(EmulatedDriveMapping, TheDeviceNameIsReadBySegmentedUpload) {
  Bench b;
  canopen::SdoClient client(1, 100'000'000);
  Frame out;
  ASSERT_TRUE(client.upload(0x1008, 0, b.now, out));
  b.send(out);
  for (int k = 0; k < 20 && client.busy(); ++k) {
    for (const Frame& f : b.step()) {
      if (!client.on_frame(f, b.now)) continue;
      if (client.take_frame(out)) b.send(out);
    }
  }
  ASSERT_EQ(client.status(), canopen::SdoStatus::done);
  const auto data = client.data();
  EXPECT_EQ(std::string(data.begin(), data.end()), "pkmd emulated linear drive A");
}

namespace {
// Enabled, consuming node 127's heartbeat with a 100 ms consumer time, no SYNC watchdog (so
// that only the consumer heartbeat acts), 0x6007 = option.
struct HeartbeatBench {
  Bench b;
  explicit HeartbeatBench(std::int16_t option) : b(config()) {
    EXPECT_EQ(b.write(0x6007, 0, static_cast<std::uint16_t>(option), 2), 0U);
    EXPECT_EQ(b.write(0x1016, 1, (127U << 16) | 100U, 4), 0U);
    b.bring_up();
  }
  static EmulatedDriveConfig config() {
    EmulatedDriveConfig c;
    c.sync_timeout_periods = 0;
    return c;
  }
  void master_heartbeat() { b.send(canopen::encode_heartbeat(127, NmtState::operational)); }
};
}  // namespace

TEST(EmulatedDriveSupervision, MonitoringStartsWithTheMastersFirstHeartbeat) {
  HeartbeatBench h(1);
  for (int k = 0; k < 1000; ++k) h.b.step();  // 500 ms, no heartbeat ever
  EXPECT_EQ(h.b.drive->state(), Cia402State::operation_enabled);
  EXPECT_EQ(h.b.drive->counters().heartbeat_losses, 0U);
}

TEST(EmulatedDriveSupervision, ASilentMasterFaultsTheDriveAfterItsConsumerTime) {
  HeartbeatBench h(1);
  h.master_heartbeat();
  h.b.step();
  for (int k = 0; k < 199; ++k) {  // 99.5 ms
    h.b.step();
    ASSERT_EQ(h.b.drive->state(), Cia402State::operation_enabled) << k;
  }
  bool emcy = false;
  for (int k = 0; k < 4; ++k) {
    for (const Frame& f : h.b.step()) {
      std::uint8_t node = 0;
      canopen::Emcy e;
      if (canopen::decode_emcy(f, node, e) == drivers::DecodeResult::ok && e.code == canopen::emcy_code::kHeartbeat)
        emcy = true;
    }
  }
  EXPECT_TRUE(emcy) << "EMCY 0x8130";
  EXPECT_EQ(h.b.drive->state(), Cia402State::fault);
  EXPECT_FALSE(h.b.hw.enabled);
  EXPECT_DOUBLE_EQ(h.b.hw.amps, 0.0);
  EXPECT_EQ(h.b.drive->counters().heartbeat_losses, 1U);
}

TEST(EmulatedDriveSupervision, AHeartbeatEveryTwentyMillisecondsKeepsItEnabled) {
  HeartbeatBench h(1);
  for (int k = 0; k < 2000; ++k) {
    if (k % 40 == 0) h.master_heartbeat();
    h.b.step();
  }
  EXPECT_EQ(h.b.drive->state(), Cia402State::operation_enabled);
}

TEST(EmulatedDriveSupervision, TheAbortConnectionOptionChoosesTheReaction) {
  for (const auto& [option, after] : {std::pair<std::int16_t, Cia402State>{2, Cia402State::switch_on_disabled},
                                      {3, Cia402State::quick_stop_active},
                                      {0, Cia402State::operation_enabled}}) {
    HeartbeatBench h(option);
    h.master_heartbeat();
    for (int k = 0; k < 203; ++k) h.b.step();
    EXPECT_EQ(h.b.drive->state(), after) << "0x6007 = " << option;
    EXPECT_EQ(h.b.drive->counters().heartbeat_losses, 1U);
    if (option != 0) {
      EXPECT_DOUBLE_EQ(h.b.hw.amps, 0.0);
    }
  }
}

TEST(EmulatedDriveSupervision, TheRpdoDeadlineActsAsTheMastersLoss) {
  HeartbeatBench h(1);
  ASSERT_EQ(h.b.write(0x1400, 5, 10, 2), 0U);  // 10 ms (the PDO is valid: the event timer may change)
  for (int k = 0; k < 10; ++k) {
    h.b.current_ma(100);
    h.b.step();
  }
  for (int k = 0; k < 19; ++k) {
    h.b.step();
    ASSERT_EQ(h.b.drive->state(), Cia402State::operation_enabled) << k;
  }
  for (int k = 0; k < 3; ++k) h.b.step();  // the deadline, then the fault reaction's end
  EXPECT_EQ(h.b.drive->state(), Cia402State::fault);
  EXPECT_EQ(h.b.drive->last_emcy_code(), canopen::emcy_code::kRpdoTimeout);
}

// The deadline runs while operational only: a drive held in pre-operational longer than it,
// then started, does not fault on the RPDO it could not have received.
TEST(EmulatedDriveSupervision, TheRpdoDeadlineIsArmedAgainOnEnteringOperational) {
  HeartbeatBench h(1);
  ASSERT_EQ(h.b.write(0x1400, 5, 10, 2), 0U);
  for (int k = 0; k < 4; ++k) {
    h.b.current_ma(100);
    h.b.step();
  }
  h.b.send(canopen::encode_nmt(canopen::NmtCommand::enter_pre_operational, 1));
  for (int k = 0; k < 300; ++k) h.b.step();  // 150 ms
  h.b.send(canopen::encode_nmt(canopen::NmtCommand::start, 1));
  for (int k = 0; k < 10; ++k) h.b.step();
  EXPECT_EQ(h.b.drive->counters().rpdo_timeouts, 0U);
  EXPECT_NE(h.b.drive->state(), Cia402State::fault);
}

TEST(EmulatedDriveFamilyB, TargetTorqueInPerMilleOfTheRatedCurrentWithinItsLimits) {
  EmulatedDriveConfig c;
  c.eds = canopen::shared_builtin_eds(canopen::BuiltinEds::emulated_b);
  c.can = canopen::default_bus_layout().drives[0];
  c.can.rpdo.entries[0].index = obj::kTargetTorque;
  c.can.current_object = obj::kTargetTorque;
  Bench b(c, true);
  EXPECT_EQ(b.read(0x1018, 2), 0x403U);
  EXPECT_EQ(b.read(obj::kMotorRatedCurrent, 0), 4000U) << "its EDS default, 4 A";
  b.bring_up();
  const auto command = [&](std::int16_t per_mille) {
    b.current_ma(per_mille);  // the same 2-byte slot, here in per mille
    b.send(canopen::encode_sync());
    b.step();
    b.send(canopen::encode_sync());
    b.step();
    return b.hw.amps;
  };
  EXPECT_DOUBLE_EQ(command(500), 2.0) << "500 per mille of 4 A";
  EXPECT_DOUBLE_EQ(command(2000), 4.0) << "clamped at 0x6073 = 1000 per mille (its default)";
  ASSERT_EQ(b.write(0x6073, 0, 5000, 2), 0U);
  ASSERT_EQ(b.write(0x6072, 0, 5000, 2), 0U);
  EXPECT_DOUBLE_EQ(command(2000), 8.0);
  ASSERT_EQ(b.write(obj::kMotorRatedCurrent, 0, 2500, 4), 0U);
  EXPECT_DOUBLE_EQ(command(-2000), -5.0) << "-2000 per mille of 2.5 A";
  EXPECT_EQ(b.write(obj::kMotorRatedCurrent, 0, 50, 4), canopen::sdo_abort::kValueTooLow);
}

}  // namespace
}  // namespace pkmd::sim
