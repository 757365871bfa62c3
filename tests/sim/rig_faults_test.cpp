// SPDX-License-Identifier: Apache-2.0
// Each fault kind of the schedule, applied at its cycle in a lockstep rig, seen from the
// master's side of the loopback buses; and the schedule allocating nothing while it runs.
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "bus_machine.hpp"

using namespace pkmd;
using canopen::Cia402State;
using core::MachineState;
using RigMachine = test::BusMachine;

namespace {

// Faults come at T: the machine is holding well before (start-up + enable take < 0.5 s).
constexpr double kT = 1.0;
constexpr std::int64_t kCycleT = 2000;  // the cycle starting at T

sim::RigOptions with(std::initializer_list<const char*> specs) {
  sim::RigOptions o;
  o.faults = test::schedule(specs);
  return o;
}

// Enabled and holding, then run up to (not including) the cycle at T.
void hold_until_T(RigMachine& m) {
  ASSERT_TRUE(m.enable());
  ASSERT_LT(m.k, kCycleT - 10) << "start-up too slow for the schedule";
  m.run_to(kT);
  ASSERT_EQ(m.k, kCycleT);
  ASSERT_EQ(m.core->state(), MachineState::holding);
  ASSERT_EQ(m.rig->counters().faults_applied, 0U);
}

}  // namespace

TEST(RigFaults, DriveFaultAtItsCycleMasterSeesEmcyAndFault) {
  RigMachine m(with({"drive_fault:3=0x2310@1.0"}));
  ASSERT_TRUE(m.enable());
  m.run_to(kT - 0.0005);
  m.cycle();  // the cycle at T - 1 period: not yet
  EXPECT_EQ(m.rig->counters().faults_applied, 0U);
  EXPECT_EQ(m.rig->drive(3).state(), Cia402State::operation_enabled);
  m.cycle();  // the cycle at T: the rig's first step at T + 20 us applies it
  EXPECT_EQ(m.rig->counters().faults_applied, 1U);
  EXPECT_EQ(m.rig->counters().faults_by_kind[static_cast<int>(sim::FaultKind::drive_fault)], 1U);
  EXPECT_NE(m.rig->drive(3).state(), Cia402State::operation_enabled);
  EXPECT_EQ(m.rig->drive(3).last_emcy_code(), 0x2310);
  EXPECT_TRUE(m.rig->drive(3).error_register() & 0x02);  // current class
  m.cycles(5);
  const auto& d = m.master->drive(3);
  EXPECT_TRUE(d.emcy_latched);
  EXPECT_EQ(m.core->state(), MachineState::faulted) << "by the EMCY, at once";
  m.cycles(20);  // the statusword within its TPDO's inhibit time (10 ms)
  EXPECT_EQ(d.emcy_code, 0x2310);
  EXPECT_EQ(d.state, Cia402State::fault);
  EXPECT_EQ(m.core->state(), MachineState::faulted);
  EXPECT_EQ(m.core->telemetry().fault, core::FaultCause::drive);
  // The others were not faulted by the rig.
  EXPECT_EQ(m.rig->drive(2).last_emcy_code(), 0);
}

TEST(RigFaults, SilenceLosesTpdosThenHeartbeat) {
  RigMachine m(with({"silence:2@1.0"}));
  hold_until_T(m);
  const auto missed0 = m.master->drive(2).tpdo_missed;
  m.cycle();
  EXPECT_EQ(m.rig->counters().faults_applied, 1U);
  EXPECT_TRUE(m.rig->axis_faults(2).silent);
  EXPECT_GT(m.master->drive(2).tpdo_missed, missed0);
  EXPECT_EQ(m.master->drive(1).tpdo_missed_in_a_row, 0U);
  EXPECT_GT(m.rig->drive(2).counters().tx_dropped, 0U);
  // Heartbeat consumer time 60 ms (default layout): lost within ~70 ms.
  EXPECT_TRUE(m.run_until([&] { return m.master->drive(2).heartbeat == canopen::HeartbeatStatus::timed_out; }, 200));
  EXPECT_EQ(m.master->drive(1).heartbeat, canopen::HeartbeatStatus::alive);
  EXPECT_EQ(m.core->state(), MachineState::faulted);
}

TEST(RigFaults, SilenceClearedTalksAgain) {
  RigMachine m(with({"silence:2@1.0", "clear:2=silence@1.01"}));
  hold_until_T(m);
  m.cycles(5);
  EXPECT_FALSE(m.master->drive(2).position_fresh);
  m.run_to(1.011);
  EXPECT_EQ(m.rig->counters().faults_applied, 2U);
  EXPECT_FALSE(m.rig->axis_faults(2).silent);
  m.cycle();
  EXPECT_TRUE(m.master->drive(2).position_fresh);
}

TEST(RigFaults, StuckEncoderFreezesThePositionTheMasterSees) {
  sim::RigOptions o = with({"stuck_encoder:1@1.0"});
  RigMachine m(o);
  ASSERT_TRUE(m.operational());  // drives not enabled: the brake holds the platform
  m.run_to(kT);
  m.cycle();
  ASSERT_EQ(m.rig->counters().faults_applied, 1U);
  const std::int32_t p1 = m.master->position(1), p0 = m.master->position(0);
  // Move the truth by 1 mm in z (the braked platform stays there).
  Pose pose = m.rig->plant().pose();
  pose(2) += 1e-3;
  ASSERT_EQ(m.rig->plant().reset(pose), sim::PlantStatus::ok);
  m.cycles(5);
  EXPECT_EQ(m.master->position(1), p1);                  // frozen
  EXPECT_GT(std::abs(m.master->position(0) - p0), 100);  // a working encoder follows
  EXPECT_TRUE(m.master->drive(1).position_fresh);        // the TPDO still comes, with the old count
}

TEST(RigFaults, EncoderJumpAddsCountsOnce) {
  RigMachine m(with({"encoder_jump:4=250@1.0", "clear:4=encoder_jump@1.1"}));
  ASSERT_TRUE(m.operational());
  m.run_to(kT);
  const std::int32_t before = m.master->position(4);
  m.cycle();
  EXPECT_EQ(m.master->position(4) - before, 250);
  m.cycles(10);
  EXPECT_EQ(m.master->position(4) - before, 250);  // once, not per cycle
  m.run_to(1.1005);
  EXPECT_EQ(m.master->position(4), before);
}

TEST(RigFaults, BlockClampsThePlatform) {
  // Without the holding brake, a platform whose drives are off sinks under gravity; blocked,
  // it does not move at all.
  sim::RigOptions free_o;
  free_o.holding_brake = false;
  sim::RigOptions block_o = free_o;
  block_o.faults = test::schedule({"block@0.2"});
  RigMachine free_m(free_o), blocked(block_o);
  ASSERT_TRUE(free_m.operational());
  ASSERT_TRUE(blocked.operational());
  free_m.run_to(0.2);
  blocked.run_to(0.2);
  blocked.cycle();
  free_m.cycle();
  EXPECT_TRUE(blocked.rig->fault_block());
  EXPECT_TRUE(blocked.rig->plant().blocked());
  const Pose pb = blocked.rig->plant().pose(), pf = free_m.rig->plant().pose();
  free_m.cycles(400);
  blocked.cycles(400);
  EXPECT_EQ((blocked.rig->plant().pose() - pb).norm(), 0.0);
  EXPECT_GT((free_m.rig->plant().pose() - pf).norm(), 1e-6);
}

TEST(RigFaults, BlockWhileHoldingStopsAMotionBeingTracked) {
  RigMachine m(with({"block@1.0", "clear=block@1.2"}));
  hold_until_T(m);
  m.cycle();
  EXPECT_TRUE(m.rig->plant().blocked());
  m.run_to(1.2005);
  EXPECT_FALSE(m.rig->fault_block());
  EXPECT_FALSE(m.rig->plant().blocked());  // all drives enabled: the brake is released too
}

TEST(RigFaults, BusOffReachesTheMastersTransport) {
  RigMachine m(with({"bus_off:0@1.0", "clear:0=bus_off@1.05"}));
  hold_until_T(m);
  m.cycles(2);
  EXPECT_EQ(m.rig->counters().faults_applied, 1U);
  ASSERT_NE(m.rig->loopback_bus(0), nullptr);
  EXPECT_TRUE(m.rig->loopback_bus(0)->bus_off());
  EXPECT_EQ(m.rig->loopback_bus(0), m.rig->loopback_bus(1));  // drives 0 and 1 share can0
  EXPECT_FALSE(m.rig->loopback_bus(2)->bus_off());
  EXPECT_EQ(m.master_ports[0]->bus_status().state, drivers::ControllerState::bus_off);
  EXPECT_EQ(m.master->bus_health(0).status.state, drivers::ControllerState::bus_off);
  EXPECT_NE(m.master->bus_health(1).status.state, drivers::ControllerState::bus_off);
  EXPECT_GT(m.rig->drive(0).counters().tx_failed, 0U);
  EXPECT_EQ(m.rig->drive(2).counters().tx_failed, 0U);
  // The drives on can0 can no longer send: their TPDOs go missing, the machine faults.
  EXPECT_TRUE(m.run_until([&] { return m.core->state() == MachineState::faulted; }, 50));
  m.run_to(1.0505);
  EXPECT_FALSE(m.rig->loopback_bus(0)->bus_off());
}

TEST(RigFaults, DropDelayCorruptTx) {
  RigMachine m(with({"drop_tx:4=2@1.0", "corrupt_tx:5=1@1.0", "delay_tx:0=1000@1.0"}));
  hold_until_T(m);
  const auto missed4 = m.master->drive(4).tpdo_missed, malformed5 = m.master->drive(5).malformed;
  const auto missed0 = m.master->drive(0).tpdo_missed;
  m.cycles(20);
  EXPECT_EQ(m.rig->counters().faults_applied, 3U);
  EXPECT_GT(m.rig->drive(4).counters().tx_dropped, 5U);
  EXPECT_GT(m.master->drive(4).tpdo_missed, missed4);
  EXPECT_GT(m.rig->drive(5).counters().tx_corrupted, 10U);
  EXPECT_GT(m.master->drive(5).malformed, malformed5);
  EXPECT_GT(m.rig->drive(0).counters().tx_delayed, 10U);
  // 1 ms = two periods: the first two cycles after T get no position from drive 0.
  EXPECT_GE(m.master->drive(0).tpdo_missed, missed0 + 2);
  EXPECT_EQ(m.rig->axis_faults(0).tx.delay_ns, 1'000'000);
}

TEST(RigFaults, AllDrivesAndClearAll) {
  RigMachine m(with({"silence@1.0", "stuck_encoder@1.0", "clear@1.1"}));
  hold_until_T(m);
  m.cycle();
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_TRUE(m.rig->axis_faults(j).silent);
    EXPECT_TRUE(m.rig->axis_faults(j).encoder_stuck);
  }
  m.run_to(1.1005);
  EXPECT_EQ(m.rig->counters().faults_applied, 3U);
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_FALSE(m.rig->axis_faults(j).silent);
    EXPECT_FALSE(m.rig->axis_faults(j).encoder_stuck);
  }
}

namespace {
// A transport that is not a loopback endpoint (and carries nothing).
struct NullTransport final : drivers::Transport {
  drivers::IoResult send(const drivers::Frame&) noexcept override { return drivers::IoResult::ok; }
  drivers::IoResult receive(drivers::Frame&) noexcept override { return drivers::IoResult::would_block; }
  drivers::IoResult set_filters(std::span<const drivers::CanFilter>) noexcept override { return drivers::IoResult::ok; }
  drivers::TransportCounters counters() const noexcept override { return {}; }
  drivers::BusStatus bus_status() const noexcept override { return {}; }
  bool fd_enabled() const noexcept override { return false; }
  const char* kind() const noexcept override { return "null"; }
};
}  // namespace

TEST(RigFaults, BusOffOnANonLoopbackBusIsCountedAsUnsupported) {
  std::array<NullTransport, 6> t;
  std::vector<drivers::Transport*> dt;
  for (auto& x : t) dt.push_back(&x);
  sim::RigOptions o = with({"bus_off@0.001", "silence:1@0.001"});
  sim::PlantRig r(test::palida().base.machine, test::palida().plant, canopen::default_bus_layout(), dt, o);
  r.power_on(0);
  r.step(1'000'000);
  EXPECT_EQ(r.counters().faults_unsupported, 1U);
  EXPECT_EQ(r.counters().faults_applied, 1U);
  EXPECT_EQ(r.faults_fired(), 2U);
}

TEST(RigFaults, WallClockAdvancesWithoutSync) {
  std::array<NullTransport, 6> t;
  std::vector<drivers::Transport*> dt;
  for (auto& x : t) dt.push_back(&x);
  sim::RigOptions o;
  o.clock = sim::RigClock::wall;
  o.max_catch_up_periods = 4;
  sim::PlantRig r(test::palida().base.machine, test::palida().plant, canopen::default_bus_layout(), dt, o);
  r.power_on(1'000'000'000);
  r.step(1'000'000'000 + 1'250'000);  // 2.5 periods: 2 integrated
  EXPECT_EQ(r.counters().syncs, 2U);
  EXPECT_NEAR(r.plant().time(), 1e-3, 1e-12);
  r.step(1'000'000'000 + 6'000'000);  // 10 more due (from 1.0 ms), 4 integrated, 6 skipped
  EXPECT_EQ(r.counters().syncs, 6U);
  EXPECT_EQ(r.counters().periods_skipped, 6U);
  // Lockstep: no SYNC, no motion.
  sim::PlantRig l(test::palida().base.machine, test::palida().plant, canopen::default_bus_layout(), dt, {});
  l.power_on(0);
  l.step(10'000'000);
  EXPECT_EQ(l.counters().syncs, 0U);
}

TEST(RigFaults, ScheduleAllocatesNothingWhileStepping) {
  RigMachine m(with({"drive_fault:3=0x2310@1.0", "silence:2@1.0", "stuck_encoder:1@1.0", "encoder_jump:4=10@1.0",
                     "drop_tx:5=3@1.0", "delay_tx:0=500@1.0", "corrupt_tx:1=7@1.0", "bus_off:4@1.001", "block@1.0",
                     "clear:2=silence@1.002", "clear:4=bus_off@1.003", "clear@1.004"}));
  ASSERT_TRUE(m.operational());
  m.run_to(0.99);
  std::uint64_t allocations = 0;
  while (m.now < static_cast<std::int64_t>(1.01e9)) {
    m.core->begin(m.now);
    {
      test::AllocationScope scope;
      m.rig->step(m.now + sim::kLockstepDrivesAnswerNs);
      allocations += scope.count();
    }
    m.core->collect(m.now + sim::kLockstepCollectNs);
    m.core->finish(m.now + sim::kLockstepFinishNs);
    {
      test::AllocationScope scope;
      m.rig->step(m.now + sim::kLockstepDrivesApplyNs);
      allocations += scope.count();
    }
    m.now += RigMachine::kPeriod;
  }
  EXPECT_EQ(m.rig->counters().faults_applied, 12U);
  EXPECT_EQ(allocations, 0U);
}
