// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/master.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <limits>

#include <random>

#include "../support/can_rig.hpp"
#include "../support/drive_families.hpp"
#include "pkmd/canopen/eds.hpp"
#include "pkmd/canopen/emcy.hpp"
#include "pkmd/canopen/objects.hpp"

namespace pkmd::canopen {
namespace {

using test::BackdatingPort;
using test::CanRig;

TEST(Master, StartsUpEnablesAndCommandsCurrents) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  rig.cycle();  // NMT start was sent at the end of the last cycle
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(rig.master->drive(j).startup, StartupPhase::ready);
    EXPECT_EQ(rig.master->drive(j).vendor_id, 0x504BU);
    EXPECT_EQ(rig.drives[j]->mode(), 10);
    EXPECT_EQ(rig.drives[j]->heartbeat_period_ms(), 20);
    EXPECT_EQ(rig.drives[j]->nmt_state(), NmtState::operational);
  }
  ASSERT_TRUE(rig.enable());
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(rig.drives[j]->state(), Cia402State::operation_enabled);
    EXPECT_EQ(rig.master->drive(j).state, Cia402State::operation_enabled);
  }
  // Positions flow every cycle; currents act one SYNC after they were sent.
  for (std::size_t j = 0; j < 6; ++j) rig.hw[j].position = 1000 * static_cast<std::int32_t>(j) - 2500;
  for (std::size_t j = 0; j < 6; ++j) rig.master->set_current(j, 0.5 * static_cast<double>(j) - 1.25);
  rig.cycle();  // sends the RPDOs
  for (std::size_t j = 0; j < 6; ++j) EXPECT_DOUBLE_EQ(rig.hw[j].amps, 0.0) << "not before the next SYNC";
  rig.cycle();  // SYNC: applied
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_NEAR(rig.hw[j].amps, 0.5 * static_cast<double>(j) - 1.25, 1e-3) << j;
    EXPECT_TRUE(rig.hw[j].enabled);
    EXPECT_TRUE(rig.master->drive(j).position_fresh);
    EXPECT_EQ(rig.master->position(j), 1000 * static_cast<std::int32_t>(j) - 2500);
    EXPECT_EQ(rig.master->drive(j).tpdo_missed_in_a_row, 0U);
  }
  EXPECT_TRUE(rig.master->all_fresh());
  EXPECT_FALSE(rig.master->any_faulted());
  for (std::size_t b = 0; b < 3; ++b) {
    const BusHealth h = rig.master->bus_health(b);
    EXPECT_EQ(h.unknown_frames, 0U);
    EXPECT_EQ(h.malformed_frames, 0U);
    EXPECT_EQ(h.send_failures, 0U);
    EXPECT_EQ(h.transport.rx_dropped, 0U);
  }
}

// A TPDO stamped before this cycle's SYNC answered the previous one, however late; read after
// the SYNC (past the drain of begin_cycle) it must not count as this cycle's position.
TEST(Master, ATpdoStampedBeforeTheSyncIsLateNotFresh) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  const std::uint64_t late0 = rig.master->drive(0).tpdo_late;
  rig.master_view[0]->id = 0x181;  // drive 0 (node 1, bus 0)
  rig.master_view[0]->by_ns = 5'000'000;
  rig.master->begin_cycle(rig.now);
  for (auto& d : rig.drives) d->step(rig.now);
  rig.master->poll(rig.now + sim::kLockstepCollectNs);
  EXPECT_FALSE(rig.master->drive(0).position_fresh);
  EXPECT_EQ(rig.master->drive(0).tpdo_late, late0 + 1);
  for (std::size_t j = 1; j < 6; ++j) EXPECT_TRUE(rig.master->drive(j).position_fresh) << j;
  rig.master->end_cycle(rig.now + sim::kLockstepFinishNs);
  rig.now += CanRig::kPeriod;
  rig.master_view[0]->id = 0;  // stamped as sent: fresh again
  rig.cycle();
  rig.master->begin_cycle(rig.now);
  for (auto& d : rig.drives) d->step(rig.now);
  EXPECT_TRUE(rig.master->poll(rig.now + sim::kLockstepCollectNs));
}

TEST(Master, DisableAndQuickStop) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  rig.master->set_current(0, 2.0);
  rig.cycle();
  rig.cycle();
  EXPECT_NEAR(rig.hw[0].amps, 2.0, 1e-9);
  // Disable operation: switched on, no torque.
  rig.master->set_target(Cia402Target::switched_on, rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master->all_reached(); }, 100));
  EXPECT_EQ(rig.drives[0]->state(), Cia402State::switched_on);
  EXPECT_FALSE(rig.hw[0].enabled);
  // Back up, then quick stop.
  ASSERT_TRUE(rig.enable());
  rig.master->set_target(Cia402Target::quick_stop, rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master->all_reached(); }, 100));
  // In quick stop, or past its 5 ms ramp already: the statusword TPDO's 10 ms inhibit time
  // may report the state after the ramp.
  EXPECT_TRUE(rig.drives[0]->state() == Cia402State::quick_stop_active ||
              rig.drives[0]->state() == Cia402State::switch_on_disabled);
  EXPECT_DOUBLE_EQ(rig.hw[0].amps, 0.0);
  // The drive's quick-stop ramp ends in switch-on disabled; still "reached".
  rig.run_until([&] { return rig.drives[0]->state() == Cia402State::switch_on_disabled; }, 100);
  EXPECT_EQ(rig.drives[0]->state(), Cia402State::switch_on_disabled);
  rig.cycle();
  EXPECT_TRUE(rig.master->all_reached());
  // Disable voltage from anywhere.
  ASSERT_TRUE(rig.enable());
  rig.master->set_target(Cia402Target::switch_on_disabled, rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master->all_reached(); }, 100));
  EXPECT_EQ(rig.drives[3]->state(), Cia402State::switch_on_disabled);
}

TEST(Master, DriveFaultWithEmcyAndFaultReset) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  rig.drives[2]->inject_fault(emcy_code::kCurrent, error_register::kCurrent, rig.now);
  rig.cycle();
  rig.cycle();
  const DriveStatus& s = rig.master->drive(2);
  // The EMCY at once; the statusword within its TPDO's inhibit time (10 ms).
  EXPECT_TRUE(s.emcy_latched);
  EXPECT_TRUE(s.faulted());
  ASSERT_TRUE(rig.run_until([&] { return s.state == Cia402State::fault; }, 20));
  EXPECT_EQ(s.state, Cia402State::fault);
  EXPECT_EQ(s.progress, Cia402Progress::fault);
  EXPECT_TRUE(s.emcy_latched);
  EXPECT_EQ(s.emcy_code, emcy_code::kCurrent);
  EXPECT_TRUE(s.faulted());
  EXPECT_TRUE(rig.master->any_faulted());
  EXPECT_FALSE(rig.hw[2].enabled);
  EXPECT_EQ(rig.master->drive(3).state, Cia402State::operation_enabled);  // the bus neighbour is fine
  // Stays in fault until reset.
  for (int k = 0; k < 20; ++k) rig.cycle();
  EXPECT_EQ(rig.drives[2]->state(), Cia402State::fault);
  rig.master->fault_reset(2, rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master->all_reached(); }, 100));
  EXPECT_EQ(rig.drives[2]->state(), Cia402State::operation_enabled);
  EXPECT_FALSE(rig.master->drive(2).emcy_latched);
  EXPECT_EQ(rig.master->drive(2).emcy_count, 2U);  // the fault and the "error reset" EMCY
  EXPECT_FALSE(rig.master->any_faulted());
}

TEST(Master, HeartbeatLossIsDetected) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  rig.run_until([&] { return rig.master->drive(4).heartbeat == HeartbeatStatus::alive; }, 100);
  ASSERT_EQ(rig.master->drive(4).heartbeat, HeartbeatStatus::alive);
  rig.drives[4]->set_tx_faults({1, 0, 0});  // drive 4 falls silent
  // 60 ms consumer time = 120 cycles after the last heartbeat.
  ASSERT_TRUE(rig.run_until([&] { return rig.master->drive(4).heartbeat == HeartbeatStatus::timed_out; }, 200));
  EXPECT_TRUE(rig.master->drive(4).faulted());
  EXPECT_GT(rig.master->drive(4).tpdo_missed_in_a_row, 90U);
  EXPECT_EQ(rig.master->drive(5).heartbeat, HeartbeatStatus::alive);
  EXPECT_EQ(rig.master->drive(5).tpdo_missed, 0U);
}

// After the fault reset of a lost node its monitoring restarts armed: still silent one
// consumer time later, it is lost again. Before, it stayed "not seen", unsupervised for good.
TEST(Master, ALostHeartbeatIsSupervisedAgainAfterTheFaultReset) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  rig.drives[4]->set_tx_faults({1, 0, 0});  // drive 4 falls silent
  ASSERT_TRUE(rig.run_until([&] { return rig.master->drive(4).heartbeat == HeartbeatStatus::timed_out; }, 200));
  rig.master->fault_reset(4, rig.now);
  EXPECT_EQ(rig.master->drive(4).heartbeat, HeartbeatStatus::not_seen);
  // 60 ms consumer time = 120 cycles from the reset.
  EXPECT_TRUE(rig.run_until([&] { return rig.master->drive(4).heartbeat == HeartbeatStatus::timed_out; }, 130));
  EXPECT_TRUE(rig.master->drive(4).faulted());
  rig.drives[4]->set_tx_faults({});  // talking again: a reset then brings it back
  rig.cycle();
  rig.master->fault_reset(4, rig.now);
  EXPECT_TRUE(rig.run_until([&] { return rig.master->drive(4).heartbeat == HeartbeatStatus::alive; }, 100));
}

TEST(Master, ADriveThatResetsItselfIsAFault) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  rig.drives[1]->power_on(rig.now);  // a brown-out: boot-up message, configuration lost
  rig.cycle();
  rig.cycle();
  EXPECT_EQ(rig.master->drive(1).boot_ups, 1U);
  EXPECT_TRUE(rig.master->drive(1).faulted());
  EXPECT_FALSE(rig.master->drive(0).faulted());
}

// A drive that resets after it was configured but before NMT start (a brown-out while a
// slower drive is still on its SDOs) has lost its mode of operation. Before, the master
// started and enabled it as configured and commanded current to a drive in mode 0. Now it is
// configured again from the first step; one that keeps resetting fails start-up.
TEST(Master, ADriveThatResetsWhileOthersAreConfiguredIsConfiguredAgain) {
  CanRig rig;
  rig.drives[5]->set_tx_faults({0, 0, 5'000'000});  // drive 5 answers 5 ms late: start-up takes long
  rig.master->start(rig.now);
  bool reset = false;
  std::uint32_t restarts = 0;  // its power-on boot-up, when it arrives after start()
  for (int k = 0; k < 4000 && rig.master->phase() == MasterPhase::starting; ++k) {
    if (!reset && rig.master->drive(0).startup == StartupPhase::ready) {
      ASSERT_NE(rig.master->drive(5).startup, StartupPhase::ready) << "drive 5 must still be configuring";
      restarts = rig.master->drive(0).startup_restarts;
      rig.drives[0]->power_on(rig.now);
      reset = true;
    }
    rig.cycle();
  }
  ASSERT_TRUE(reset);
  ASSERT_EQ(rig.master->phase(), MasterPhase::operational) << to_string(rig.master->drive(0).startup_error);
  EXPECT_EQ(rig.master->drive(0).startup_restarts, restarts + 1);
  EXPECT_EQ(rig.drives[0]->mode(), 10) << "cyclic synchronous torque again";
  rig.drives[5]->set_tx_faults({});
  EXPECT_TRUE(rig.enable());
  EXPECT_FALSE(rig.master->any_faulted());
}

TEST(Master, ADriveThatKeepsResettingFailsStartUp) {
  CanRig rig;
  rig.drives[5]->set_tx_faults({0, 0, 5'000'000});
  rig.master->start(rig.now);
  for (int k = 0; k < 2000 && rig.master->phase() == MasterPhase::starting; ++k) {
    if (k % 20 == 10) rig.drives[0]->power_on(rig.now);
    rig.cycle();
  }
  EXPECT_EQ(rig.master->phase(), MasterPhase::failed);
  EXPECT_EQ(rig.master->drive(0).startup_error, StartupError::rebooting);
  EXPECT_NE(rig.master->describe_startup_error(0).find("kept resetting"), std::string::npos);
}

TEST(Master, IdentityMismatchFailsStartUp) {
  BusLayout l = default_bus_layout();
  l.drives[3].identity.product_code = 0x999;
  CanRig rig(l);
  // The emulated drive reports what its config says; make drive 3 differ from the master's view.
  sim::EmulatedDriveConfig c = rig.drives[3]->config();
  c.can.identity.product_code = 0x402;
  rig.drives[3] = std::make_unique<sim::EmulatedDrive>(c, rig.hw[3], *rig.drive_ports[3]);
  rig.drives[3]->power_on(rig.now);
  EXPECT_FALSE(rig.start_up());
  EXPECT_EQ(rig.master->phase(), MasterPhase::failed);
  EXPECT_EQ(rig.master->drive(3).startup_error, StartupError::product_mismatch);
  EXPECT_EQ(rig.master->drive(3).value_read, 0x402U);
  EXPECT_EQ(rig.master->describe_startup_error(3),
            "drive 3 (node 4, bus can1): step 3/39 check 0x1018:02 == 0x00000999  product code  "
            "[can.drives[3].identity.product_code]: product code mismatch: expected 0x00000999, read 0x00000402");
  EXPECT_EQ(rig.master->describe_startup_error(0), "");
}

TEST(Master, SilentDriveIsABootTimeout) {
  MasterOptions o;
  o.boot_timeout_ns = 30'000'000;
  CanRig rig(default_bus_layout(), o);
  rig.drives[5]->set_tx_faults({1, 0, 0});
  EXPECT_FALSE(rig.start_up());
  EXPECT_EQ(rig.master->drive(5).startup_error, StartupError::boot_timeout);
  EXPECT_EQ(rig.master->drive(5).failed_step, kNoStep);
  // 30 ms at 0.5 ms a cycle: failed after about 60 cycles, not at the first silence.
  EXPECT_GE(rig.master->cycles(), 60U);
  EXPECT_LE(rig.master->cycles(), 65U);
  EXPECT_NE(rig.master->describe_startup_error(5).find("no boot-up after reset communication within 30 ms"),
            std::string::npos)
      << rig.master->describe_startup_error(5);
}

// A drive that booted and then falls silent: each exchange is sent again sdo_retries times,
// then start-up fails naming the step.
TEST(Master, DriveSilentAfterBootUpIsAnSdoTimeoutAfterTheRetries) {
  MasterOptions o;
  o.sdo_timeout_ns = 20'000'000;
  o.sdo_retries = 2;
  CanRig rig(default_bus_layout(), o);
  rig.master->start(rig.now);
  rig.run_until([&] { return rig.master->drive(5).startup == StartupPhase::commissioning; }, 20);
  ASSERT_EQ(rig.master->drive(5).startup, StartupPhase::commissioning);
  const std::uint64_t from = rig.master->cycles();
  rig.drives[5]->set_tx_faults({1, 0, 0});
  rig.run_until([&] { return rig.master->phase() != MasterPhase::starting; }, 400);
  EXPECT_EQ(rig.master->drive(5).startup_error, StartupError::sdo_timeout);
  EXPECT_NE(rig.master->drive(5).failed_step, kNoStep);
  EXPECT_EQ(rig.master->drive(5).sdo_retries, 2U);
  // 3 x 20 ms at 0.5 ms a cycle: about 120 cycles, not at the first silence.
  EXPECT_GE(rig.master->cycles() - from, 120U);
  EXPECT_LE(rig.master->cycles() - from, 130U);
  EXPECT_NE(rig.master->describe_startup_error(5).find("(no answer in 20 ms, 3 times)"), std::string::npos)
      << rig.master->describe_startup_error(5);
}

TEST(Master, SdoAbortFailsStartUpWithTheAbortCode) {
  CanRig rig;
  rig.master->start(rig.now);
  // Node 2's first request (device type) is out; answer it with an abort before the drive does.
  rig.run_until([&] { return rig.master->drive(1).sdo_exchanges == 1; }, 20);
  auto spare = rig.registry.bus("can0").open();
  const Frame abort = encode_sdo_abort(sdo_response_id(2), object::kDeviceType, 0, sdo_abort::kNoObject);
  ASSERT_EQ(spare->send(abort), drivers::IoResult::ok);
  rig.run_until([&] { return rig.master->phase() != MasterPhase::starting; }, 50);
  EXPECT_EQ(rig.master->phase(), MasterPhase::failed);
  EXPECT_EQ(rig.master->drive(1).startup_error, StartupError::sdo_abort);
  EXPECT_EQ(rig.master->drive(1).sdo_abort_code, sdo_abort::kNoObject);
  EXPECT_NE(rig.master->describe_startup_error(1).find("0x06020000 (object does not exist in the object dictionary)"),
            std::string::npos)
      << rig.master->describe_startup_error(1);
}

TEST(Master, FloodOfGarbageIsCountedAndIgnored) {
  CanRig rig(default_bus_layout(), {}, {}, /*filters=*/false);  // no filters: everything reaches the master
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  auto spare = rig.registry.bus("can0").open();
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> byte(0, 255), len(0, 8), id(0, 0x7FF);
  std::uint64_t sent = 0;
  for (int burst = 0; burst < 1000; ++burst) {
    for (int i = 0; i < 100; ++i) {
      Frame f = make_frame(static_cast<std::uint32_t>(id(rng)), {});
      // Keep the flood off the identifiers the master acts on, except for wrong-length copies.
      if (f.id == 0x181 || f.id == 0x182 || f.id == 0x281 || f.id == 0x282) f.id = 0x7F0;
      if (f.id == 0x581 || f.id == 0x582) f.id = 0x7F1;
      if (f.id == 0x081 || f.id == 0x082 || f.id == 0x701 || f.id == 0x702) f.id = 0x7F2;
      if (f.id == 0x000 || f.id == 0x080 || f.id == 0x201 || f.id == 0x301 || f.id == 0x302 || f.id == 0x601 ||
          f.id == 0x602) {
        f.id = 0x7F3;  // no garbage commands to the drives either
      }
      f.len = static_cast<std::uint8_t>(len(rng));
      for (std::uint8_t k = 0; k < f.len; ++k) f.data[k] = static_cast<std::uint8_t>(byte(rng));
      if (i == 0) f = make_frame(0x181, {1, 2, 3});  // a short position TPDO: malformed
      if (i == 1) f = make_frame(0x701, {0x33});     // a heartbeat with no such state
      ASSERT_EQ(spare->send(f), drivers::IoResult::ok);
      ++sent;
    }
    rig.cycle();
  }
  EXPECT_EQ(sent, 100000U);
  const BusHealth h = rig.master->bus_health(0);
  EXPECT_EQ(h.transport.rx_dropped, 0U);
  EXPECT_EQ(h.malformed_frames, 2000U);
  EXPECT_GT(h.unknown_frames, 90000U);
  EXPECT_EQ(rig.master->drive(0).malformed, 2000U);
  // The machine is unharmed: still enabled, positions fresh, no faults.
  EXPECT_TRUE(rig.master->all_reached());
  EXPECT_FALSE(rig.master->any_faulted());
  EXPECT_TRUE(rig.master->all_fresh());
  EXPECT_EQ(rig.drives[0]->state(), Cia402State::operation_enabled);
}

TEST(Master, ReceiveFiltersCoverTheBusesIdentifiers) {
  const BusLayout l = default_bus_layout();
  const auto f = master_receive_filters(l, 1);
  EXPECT_EQ(f.size(), 10U);  // two drives x (TPDO, status TPDO, EMCY, heartbeat, SDO response)
  auto has = [&](std::uint32_t id) {
    for (const auto& x : f) {
      if (x.id == id && x.mask == 0x7FF) return true;
    }
    return false;
  };
  EXPECT_TRUE(has(0x183));
  EXPECT_TRUE(has(0x284));
  EXPECT_TRUE(has(0x083));
  EXPECT_TRUE(has(0x704));
  EXPECT_TRUE(has(0x583));
  EXPECT_FALSE(has(0x181));
}

TEST(Master, WrongTransportCountFails) {
  const BusLayout l = default_bus_layout();
  std::vector<drivers::Transport*> none;
  Master m(l, none);
  EXPECT_EQ(m.phase(), MasterPhase::failed);
}

}  // namespace
}  // namespace pkmd::canopen

namespace pkmd::canopen {
namespace {
// A transport whose descriptor is a pipe's read end: readable when the test writes a byte.
class PipeTransport final : public pkmd::drivers::Transport {
 public:
  PipeTransport() { EXPECT_EQ(::pipe(fds_), 0); }
  ~PipeTransport() override {
    ::close(fds_[0]);
    ::close(fds_[1]);
  }
  void make_readable() { ASSERT_EQ(::write(fds_[1], "x", 1), 1); }
  pkmd::drivers::IoResult send(const pkmd::drivers::Frame&) noexcept override { return pkmd::drivers::IoResult::ok; }
  pkmd::drivers::IoResult receive(pkmd::drivers::Frame&) noexcept override {
    return pkmd::drivers::IoResult::would_block;
  }
  pkmd::drivers::IoResult set_filters(std::span<const pkmd::drivers::CanFilter>) noexcept override {
    return pkmd::drivers::IoResult::ok;
  }
  pkmd::drivers::TransportCounters counters() const noexcept override { return {}; }
  pkmd::drivers::BusStatus bus_status() const noexcept override { return {}; }
  bool fd_enabled() const noexcept override { return false; }
  const char* kind() const noexcept override { return "pipe"; }
  int poll_fd() const noexcept override { return fds_[0]; }

 private:
  int fds_[2] = {-1, -1};
};
}  // namespace

// The RT loop sleeps on the buses' descriptors until a frame or the deadline instead of
// spinning: a readable descriptor on any bus ends the wait; none times out; loopback buses
// (no descriptor) say so and the caller polls.
TEST(Master, WaitForFramesSleepsOnTheDescriptors) {
  const BusLayout layout = default_bus_layout();
  PipeTransport a, b, c;
  std::array<pkmd::drivers::Transport*, 3> t{&a, &b, &c};
  Master m(layout, t);
  EXPECT_EQ(m.wait_for_frames(1'000'000), 0) << "nothing pending: timeout";
  c.make_readable();
  EXPECT_EQ(m.wait_for_frames(10'000'000'000), 1) << "the third bus has a frame: no 10 s wait";

  CanRig rig(default_bus_layout());
  EXPECT_EQ(rig.master->wait_for_frames(1'000'000), -1) << "loopback: no descriptors";
}

namespace {

namespace commissioning {

// Family B on the drives whose index is in `b`: 0x6071 in per mille of 2.5 A.
BusLayout with_family_b(std::initializer_list<std::size_t> b) {
  BusLayout l = default_bus_layout();
  for (std::size_t j : b) test::make_family_b(l, j);
  EXPECT_EQ(validate_layout(l), "");
  return l;
}

std::size_t writes_in(const CommissioningPlan& p) {
  std::size_t n = 0;
  for (const CommissioningStep& s : p.steps) n += s.kind == StepKind::write ? 1 : 0;
  return n;
}

}  // namespace commissioning

// Drives fresh from the vendor (the EDS's PDO defaults) are commissioned from their plans:
// every write is read back (two exchanges), every other step one, and the drives end with
// pkmd's layout, mode, heartbeat and supervision of the master.
TEST(MasterCommissioning, EveryWriteIsReadBackAndTheDrivesEndAsPlanned) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up()) << rig.master->describe_startup_error(0);
  for (std::size_t j = 0; j < 6; ++j) {
    const CommissioningPlan& p = rig.master->plan(j);
    const std::size_t writes = commissioning::writes_in(p);
    EXPECT_GT(writes, 25U);
    // The poll of 0x6061 may take more than one exchange; here the drive shows the mode at once.
    EXPECT_EQ(rig.master->drive(j).sdo_exchanges, p.steps.size() + writes) << j;
    const sim::ObjectDictionary& od = rig.drives[j]->dictionary();
    EXPECT_EQ(od.get(0x1016, 1), (127U << 16) | 100U);
    EXPECT_EQ(od.get_integer(0x6007, 0), 1);
    EXPECT_EQ(od.get(0x1006, 0), 500U);
    EXPECT_EQ(rig.drives[j]->tpdo(0), rig.layout.drives[j].tpdo);
    EXPECT_EQ(rig.drives[j]->tpdo(1), rig.layout.drives[j].status_tpdo);
    EXPECT_EQ(rig.drives[j]->rpdo(0), rig.layout.drives[j].rpdo);
    EXPECT_EQ(rig.drives[j]->rpdo(1), rig.layout.drives[j].control_rpdo);
  }
  ASSERT_TRUE(rig.enable());
}

// The statusword is read by SDO as the last step: the master knows each drive's state before
// its first controlword, whether or not the drive sends its TPDO on entering operational.
TEST(MasterCommissioning, TheStateIsKnownBeforeAnyStatuswordTpdo) {
  CanRig rig;
  rig.master->start(rig.now);
  rig.run_until([&] { return rig.master->phase() != MasterPhase::starting; }, 2000);
  ASSERT_EQ(rig.master->phase(), MasterPhase::operational);
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(rig.drives[j]->nmt_state(), NmtState::pre_operational) << "NMT start is only now on its way";
    EXPECT_EQ(rig.master->drive(j).state, Cia402State::switch_on_disabled) << j;
  }
}

TEST(MasterCommissioning, AReadBackMismatchFailsStartUpNamingDriveObjectWrittenAndRead) {
  CanRig rig;
  BackdatingPort& port = *rig.master_view[1];  // bus can1: drives 2 and 3
  port.tamper_id = sdo_response_id(4);
  port.tamper_index = 0x1A00;
  port.tamper_sub = 1;
  port.tamper_xor = 0x00000010;  // the mapping entry reads back 16 bits longer
  EXPECT_FALSE(rig.start_up());
  EXPECT_EQ(rig.master->drive(3).startup_error, StartupError::readback_mismatch);
  const std::string why = rig.master->describe_startup_error(3);
  EXPECT_NE(why.find("drive 3 (node 4, bus can1): step "), std::string::npos) << why;
  EXPECT_NE(why.find("write 0x1A00:01 = 0x60640020"), std::string::npos) << why;
  EXPECT_NE(why.find("wrote 0x60640020, read 0x60640030"), std::string::npos) << why;
  for (std::size_t j : {0U, 1U, 2U, 4U, 5U}) EXPECT_EQ(rig.master->drive(j).startup_error, StartupError::none) << j;
}

TEST(MasterCommissioning, ADriveThatBootsLateIsCommissionedOnceItBoots) {
  CanRig rig;
  rig.drives[4]->set_tx_faults({1, 0, 0});  // powered, but not on the bus yet
  rig.master->start(rig.now);
  for (int k = 0; k < 400; ++k) rig.cycle();  // 200 ms
  EXPECT_EQ(rig.master->phase(), MasterPhase::starting);
  EXPECT_EQ(rig.master->drive(4).startup, StartupPhase::wait_boot);
  EXPECT_EQ(rig.master->drive(0).startup, StartupPhase::ready) << "the others are configured meanwhile";
  rig.drives[4]->set_tx_faults({});
  rig.drives[4]->power_on(rig.now);
  EXPECT_TRUE(rig.run_until([&] { return rig.master->phase() != MasterPhase::starting; }, 2000));
  EXPECT_EQ(rig.master->phase(), MasterPhase::operational) << rig.master->describe_startup_error(4);
  EXPECT_EQ(rig.master->drive(4).startup_restarts, 0U) << "a first boot-up is not a restart";
  EXPECT_TRUE(rig.enable());
}

TEST(MasterCommissioning, ADriveThatBootsAgainWhileRunningIsCommissionedAgainAndReported) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  rig.drives[2]->power_on(rig.now);  // a brown-out: everything it was told is gone
  rig.cycle();
  rig.cycle();
  EXPECT_EQ(rig.master->drive(2).boot_ups, 1U);
  EXPECT_TRUE(rig.master->drive(2).faulted()) << "motion stops: the drive lost its state";
  EXPECT_EQ(rig.master->drive(2).startup, StartupPhase::commissioning);
  EXPECT_TRUE(rig.run_until([&] { return rig.master->drive(2).recommissioned == 1; }, 2000));
  rig.cycle();
  EXPECT_EQ(rig.drives[2]->nmt_state(), NmtState::operational);
  EXPECT_EQ(rig.drives[2]->mode(), 10);
  EXPECT_EQ(rig.drives[2]->heartbeat_period_ms(), 20);
  EXPECT_EQ(rig.master->phase(), MasterPhase::operational) << "the others ran on";
  EXPECT_EQ(rig.drives[0]->state(), Cia402State::operation_enabled);
  EXPECT_TRUE(rig.master->drive(2).faulted()) << "reported until a fault reset";
  // Not walked back up on its own, and no current, until the reset and an enable.
  rig.master->set_current(2, 3.0);
  for (int k = 0; k < 200; ++k) {
    rig.cycle();
    ASSERT_NE(rig.drives[2]->state(), Cia402State::operation_enabled) << k;
    ASSERT_DOUBLE_EQ(rig.hw[2].amps, 0.0) << k;
  }
  rig.master->fault_reset(2, rig.now);
  EXPECT_FALSE(rig.master->drive(2).faulted());
  EXPECT_TRUE(rig.enable());
  EXPECT_EQ(rig.drives[2]->state(), Cia402State::operation_enabled);
}

// pkmd killed: no SYNC, no RPDO, no heartbeat. With the drives' own SYNC watchdog off, what
// switches them off is their consumer heartbeat of the master (0x1016, 100 ms) and 0x6007.
TEST(MasterCommissioning, APkmdThatFallsSilentHasEveryDriveSwitchOffWithinItsConsumerTime) {
  sim::EmulatedDriveConfig base;
  base.sync_timeout_periods = 0;
  BusLayout l = default_bus_layout();
  for (DriveConfig& d : l.drives) d.rpdo_timeout_ms = 0;
  CanRig rig(l, {}, base);
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  for (std::size_t j = 0; j < 6; ++j) rig.master->set_current(j, 1.0);
  for (int k = 0; k < 80; ++k) rig.cycle();  // the master's heartbeats reach every drive
  for (std::size_t j = 0; j < 6; ++j) ASSERT_TRUE(rig.hw[j].enabled) << j;
  const std::int64_t died = rig.now;
  std::array<std::int64_t, 6> off{};
  off.fill(-1);
  for (int k = 0; k < 400; ++k) {  // only the drives run now
    for (auto& d : rig.drives) d->step(rig.now);
    for (std::size_t j = 0; j < 6; ++j)
      if (off[j] < 0 && !rig.hw[j].enabled) off[j] = rig.now - died;
    rig.now += CanRig::kPeriod;
  }
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_GT(off[j], 80'000'000) << j << ": not before the consumer time (100 ms since the last heartbeat)";
    EXPECT_LE(off[j], 101'000'000) << j;
    EXPECT_EQ(rig.drives[j]->state(), Cia402State::fault) << j;
    EXPECT_EQ(rig.drives[j]->last_emcy_code(), emcy_code::kHeartbeat) << j;
  }
}

// Supervision while running (CiA 301/402 as real masters do it).
TEST(MasterSupervision, AnInformationalEmcyIsCountedAndRiddenThroughAFaultOneIsNot) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  auto spare = rig.registry.bus("can1").open();
  for (std::uint16_t code : {emcy_code::kErrorPassive, emcy_code::kCanOverrun, emcy_code::kBusOffRecovered}) {
    Emcy e;
    e.code = code;
    e.error_register = error_register::kCommunication;
    ASSERT_EQ(spare->send(encode_emcy(3, e)), drivers::IoResult::ok);
    rig.cycle();
    EXPECT_FALSE(rig.master->drive(2).faulted()) << std::hex << code;
    EXPECT_EQ(rig.master->drive(2).last_emcy_code, code);
  }
  EXPECT_EQ(rig.master->drive(2).emcy_informational, 3U);
  EXPECT_EQ(rig.master->drive(2).error_register, error_register::kCommunication);
  EXPECT_FALSE(rig.master->drive(2).emcy_latched);
  Emcy e;
  e.code = emcy_code::kTemperature;
  ASSERT_EQ(spare->send(encode_emcy(3, e)), drivers::IoResult::ok);
  rig.cycle();
  EXPECT_TRUE(rig.master->drive(2).faulted());
  EXPECT_EQ(rig.master->drive(2).emcy_code, emcy_code::kTemperature);
}

TEST(MasterSupervision, ADriveThatFallsToPreOperationalIsAFaultNamingItAndIsStartedAgainOnReset) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  for (int k = 0; k < 100; ++k) rig.cycle();  // heartbeats show every drive operational
  auto spare = rig.registry.bus("can2").open();
  ASSERT_EQ(spare->send(encode_nmt(NmtCommand::enter_pre_operational, 6)), drivers::IoResult::ok);
  ASSERT_TRUE(rig.run_until([&] { return rig.master->drive(5).nmt_dropped; }, 60)) << "within a heartbeat period";
  EXPECT_TRUE(rig.master->drive(5).faulted());
  EXPECT_FALSE(rig.master->drive(4).faulted());
  rig.master->fault_reset(5, rig.now);
  rig.cycle();
  EXPECT_EQ(rig.drives[5]->nmt_state(), NmtState::operational) << "NMT start sent with the reset";
  EXPECT_TRUE(rig.enable());
  EXPECT_FALSE(rig.master->any_faulted());
  // A reset whose NMT start does not take (lost, or undone at once): within the drive's
  // heartbeat consumer time the drop is reported again, not left to an enable timeout.
  ASSERT_EQ(spare->send(encode_nmt(NmtCommand::enter_pre_operational, 6)), drivers::IoResult::ok);
  ASSERT_TRUE(rig.run_until([&] { return rig.master->drive(5).nmt_dropped; }, 60));
  rig.master->fault_reset(5, rig.now);
  rig.cycle();
  ASSERT_EQ(spare->send(encode_nmt(NmtCommand::enter_pre_operational, 6)), drivers::IoResult::ok);
  rig.cycle();
  EXPECT_FALSE(rig.master->drive(5).nmt_dropped);
  EXPECT_TRUE(rig.run_until([&] { return rig.master->drive(5).nmt_dropped; }, 200)) << "60 ms consumer time";
}

TEST(MasterSupervision, ADriveUnderLocalControlIsAFaultAfterTheGrace) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  for (int k = 0; k < 100; ++k) rig.cycle();
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_NE(rig.master->drive(j).statusword & statusword::kTargetUsed, 0) << "CST: the target is used";
    EXPECT_NE(rig.master->drive(j).statusword & statusword::kRemote, 0);
  }
  rig.drives[1]->set_local_control(true);  // someone took the drive at its panel
  rig.master->set_current(1, 1.0);
  // The statusword TPDO (10 ms inhibit), then the 25 ms grace.
  for (int k = 0; k < 40; ++k) {
    rig.cycle();
    ASSERT_FALSE(rig.master->drive(1).faulted()) << k;
  }
  EXPECT_TRUE(rig.run_until([&] { return rig.master->drive(1).not_obeying; }, 60));
  EXPECT_TRUE(rig.master->drive(1).faulted());
  EXPECT_DOUBLE_EQ(rig.hw[1].amps, 0.0) << "the drive itself ignores the bus";
  rig.drives[1]->set_local_control(false);
  rig.master->fault_reset(1, rig.now);
  for (int k = 0; k < 40; ++k) rig.cycle();
  EXPECT_FALSE(rig.master->drive(1).faulted());
}

// A drive mounted against the strut: pkmd applies the direction and offset from the config,
// to the position it reads and the current it writes.
TEST(MasterCommissioning, DirectionAndOffsetAreAppliedToPositionAndCurrent) {
  BusLayout l = default_bus_layout();
  l.drives[3].direction = -1;
  l.drives[3].position_offset = 1'000'000;
  l.drives[4].position_offset = -20;
  CanRig rig(l);
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  for (std::size_t j = 0; j < 6; ++j) rig.hw[j].position = 250'000;
  rig.master->set_current(3, 2.5);
  rig.master->set_current(4, 2.5);
  rig.cycle();
  rig.cycle();
  EXPECT_EQ(rig.master->position(3), 1'000'000 - 250'000);
  EXPECT_EQ(rig.master->position(4), 250'000 - 20);
  EXPECT_EQ(rig.master->position(2), 250'000);
  EXPECT_NEAR(rig.hw[3].amps, -2.5, 1e-9) << "the drive's force points the other way";
  EXPECT_NEAR(rig.hw[4].amps, 2.5, 1e-9);
  // Wrapping as the counter does: a direction of -1 on INT32_MIN.
  rig.hw[3].position = std::numeric_limits<std::int32_t>::min();
  rig.cycle();
  EXPECT_EQ(rig.master->position(3), static_cast<std::int32_t>(static_cast<std::uint32_t>(0x80000000U) + 1'000'000U));
}

// One drive's commissioning failing while the others run fails that drive only: SYNC, the
// heartbeat and controlwords keep reaching the others, so the stop can still disable them.
TEST(MasterCommissioning, ARecommissioningThatFailsFaultsThatDriveAloneAndTheOthersCanBeDisabled) {
  sim::EmulatedDriveConfig base;
  base.sync_timeout_periods = 0;  // only what the master sends keeps or takes their state
  BusLayout l = default_bus_layout();
  for (DriveConfig& d : l.drives) {
    d.rpdo_timeout_ms = 0;
    d.master_heartbeat_timeout_ms = 0;
  }
  MasterOptions o;
  o.sdo_timeout_ns = 20'000'000;
  o.sdo_retries = 0;
  CanRig rig(l, o, base);
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  for (std::size_t j = 0; j < 6; ++j) rig.master->set_current(j, 3.0);
  rig.drives[2]->power_on(rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master->drive(2).startup == StartupPhase::commissioning; }, 10));
  rig.drives[2]->set_tx_faults({1, 0, 0});  // and silent from now on
  ASSERT_TRUE(rig.run_until([&] { return rig.master->drive(2).startup == StartupPhase::failed; }, 200));
  EXPECT_EQ(rig.master->drive(2).startup_error, StartupError::sdo_timeout);
  EXPECT_EQ(rig.master->phase(), MasterPhase::operational);
  EXPECT_TRUE(rig.master->drive(2).faulted());
  EXPECT_NE(rig.master->describe_startup_error(2), "");
  // The stop: every other drive disabled.
  rig.master->set_target(Cia402Target::switch_on_disabled, rig.now);
  for (int k = 0; k < 100; ++k) rig.cycle();
  for (std::size_t j : {0U, 1U, 3U, 4U, 5U}) {
    EXPECT_EQ(rig.drives[j]->state(), Cia402State::switch_on_disabled) << j;
    EXPECT_FALSE(rig.hw[j].enabled) << j;
  }
  // A fault reset commissions it again once it talks.
  rig.drives[2]->set_tx_faults({});
  rig.master->fault_reset(2, rig.now);
  EXPECT_TRUE(rig.run_until([&] { return rig.master->drive(2).startup == StartupPhase::ready; }, 2000));
}

// start() again (a second start-up): nothing of the first run carries over, and no drive
// is enabled before it is asked to be.
TEST(MasterCommissioning, ASecondStartBeginsFromNothing) {
  CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  for (std::size_t j = 0; j < 6; ++j) rig.master->set_current(j, 2.0);
  auto spare = rig.registry.bus("can0").open();
  for (int k = 0; k < 100; ++k) rig.cycle();
  ASSERT_EQ(spare->send(encode_nmt(NmtCommand::enter_pre_operational, 1)), drivers::IoResult::ok);
  ASSERT_TRUE(rig.run_until([&] { return rig.master->drive(0).nmt_dropped; }, 60));
  ASSERT_TRUE(rig.start_up());
  rig.cycle();
  for (int k = 0; k < 100; ++k) rig.cycle();
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_FALSE(rig.master->drive(j).faulted()) << j;
    EXPECT_NE(rig.drives[j]->state(), Cia402State::operation_enabled) << j << ": not before an enable";
    EXPECT_DOUBLE_EQ(rig.hw[j].amps, 0.0) << j;
  }
  EXPECT_TRUE(rig.enable());
  rig.cycle();
  rig.cycle();
  EXPECT_DOUBLE_EQ(rig.hw[0].amps, 0.0) << "the first run's current is not commanded again";
}

class MasterFamilies : public ::testing::TestWithParam<int> {};

// The same master on family A, family B and a mix: commissioned, enabled, and a current in
// amperes arrives as that current at every drive, whatever its unit.
TEST_P(MasterFamilies, CommissionEnableAndCommandInAmperes) {
  const int which = GetParam();
  const BusLayout l = which == 0   ? default_bus_layout()
                      : which == 1 ? commissioning::with_family_b({0, 1, 2, 3, 4, 5})
                                   : commissioning::with_family_b({1, 2, 5});
  CanRig rig(l);
  ASSERT_TRUE(rig.start_up()) << rig.master->describe_startup_error(1);
  ASSERT_TRUE(rig.enable());
  for (std::size_t j = 0; j < 6; ++j) rig.master->set_current(j, 7.3 - 2.9 * static_cast<double>(j));
  rig.cycle();
  rig.cycle();
  for (std::size_t j = 0; j < 6; ++j) {
    const bool b = rig.layout.drives[j].current_unit == CurrentUnit::per_mille_rated;
    EXPECT_NEAR(rig.hw[j].amps, 7.3 - 2.9 * static_cast<double>(j), b ? 1.25e-3 : 0.5e-3) << j;
    EXPECT_EQ(rig.master->drive(j).product_code, b ? 0x403U : 0x402U);
  }
  // The peak current gets through family B's limits, raised at commissioning from 1000 per mille.
  rig.master->set_current(1, 24.0);
  rig.cycle();
  rig.cycle();
  EXPECT_NEAR(rig.hw[1].amps, 24.0, 1.25e-3);
}

INSTANTIATE_TEST_SUITE_P(AOrBOrAMix, MasterFamilies, ::testing::Values(0, 1, 2), [](const auto& p) {
  return p.param == 0 ? std::string("FamilyA") : p.param == 1 ? std::string("FamilyB") : std::string("Mixed");
});

}  // namespace
}  // namespace pkmd::canopen
