// SPDX-License-Identifier: Apache-2.0
// The machine's cycle over the loopback buses: start-up over CANopen, enabling, the
// benchmark motion with the same tracking as the in-process simulation, stop, faults.
#include "pkmd/core/motion_core.hpp"

#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "bus_machine.hpp"
#include "pkmd/sim/closed_loop.hpp"
#include "pkmd/canopen/pdo.hpp"
#include "pkmd/canopen/objects.hpp"

using namespace pkmd;
using core::MachineState;

namespace {

const SystemConfig& config() {
  static const SystemConfig c = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  return c;
}

struct Tracking {
  StrutVec sum_sq = StrutVec::Zero(), max = StrutVec::Zero();
  int n = 0;
  StrutVec rms() const { return (sum_sq / n).cwiseSqrt(); }
};

// Enables, runs approach + benchmark from the pose where the machine stands, returns the
// tracking against the plant's truth over the motion (as pkm-sim measures it).
Tracking run_benchmark_over_bus(test::BusMachine& m, ControlMode mode) {
  core::Command c;
  c.kind = core::Command::Kind::mode;
  c.mode = mode;
  m.command(c);
  c.kind = core::Command::Kind::enable;
  m.command(c);
  EXPECT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000))
      << "state " << to_string(m.state());
  const Model model = make_model(m.cfg.base.machine);
  auto motion = make_benchmark_motion(model, Pose(core::as_vec(m.core->telemetry().pose)), m.cfg.benchmark);
  EXPECT_TRUE(motion) << motion.error();
  c.kind = core::Command::Kind::motion;
  c.trajectory = &*motion;
  c.motion_id = 7;
  m.command(c);
  Tracking tr;
  for (int k = 0; k < 20000 && m.state() == MachineState::moving; ++k) {
    m.cycle();
    if (m.state() != MachineState::moving) break;
    // q_d(t_k) - q(t_k) as the controller measured it (1 um encoder): the plant has already
    // advanced to t_k+1 when the cycle returns, so its truth is not the same instant.
    const StrutVec e = core::as_vec(m.core->telemetry().error);
    tr.sum_sq += e.cwiseAbs2();
    tr.max = tr.max.cwiseMax(e.cwiseAbs());
    ++tr.n;
  }
  EXPECT_EQ(m.state(), MachineState::holding) << to_string(m.core->telemetry().fault);
  EXPECT_EQ(m.core->take_retired(), &*motion);
  return tr;
}

}  // namespace

TEST(MotionCore, StartsUpOverCanopenAndEnables) {
  test::BusMachine m(config());
  EXPECT_TRUE(m.run_until([&] { return m.master->phase() == canopen::MasterPhase::operational; }, 2000));
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m.command(c);
  ASSERT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000));
  for (std::size_t j = 0; j < 6; ++j) EXPECT_EQ(m.rig->drive(j).state(), canopen::Cia402State::operation_enabled);
  // Holding: the platform stays where it was (within a few um) with the brake released.
  const Pose p0 = m.rig->plant().pose();
  for (int k = 0; k < 400; ++k) m.cycle();
  EXPECT_EQ(m.state(), MachineState::holding);
  EXPECT_LT((m.rig->plant().pose() - p0).head<3>().norm(), 20e-6);
}

// Bumpless enable: the brake opens at the first SYNC at which every drive is enabled, and
// the current that SYNC applies must already hold the machine. Here the master then misses
// 8 cycles (4 ms: a late wake-up, below the drives' 5 ms SYNC watchdog) while the plant runs
// on the wall clock. Starting with zero current, the platform would fall freely for those
// 4.5 ms: g t^2 / 2 = 99 um along the vertical struts. With the holding current commanded
// from the first measured positions on, what is left is the plant's model error, held by
// the loop: a few um.
TEST(MotionCore, EnableIsBumplessWhenTheFirstCyclesAfterTheBrakeOpensAreLate) {
  for (ControlMode mode : {ControlMode::feedforward, ControlMode::decoupled}) {
    sim::RigOptions ro;
    ro.clock = sim::RigClock::wall;
    test::BusMachine m(config(), ro);
    core::Command c;
    c.kind = core::Command::Kind::mode;
    c.mode = mode;
    m.command(c);
    ASSERT_TRUE(m.operational());
    const StrutVec q0 = m.rig->plant().q();
    c.kind = core::Command::Kind::enable;
    m.command(c);
    ASSERT_TRUE(m.run_until([&] { return !m.rig->plant().blocked(); }, 4000)) << "the brake never opened";
    m.master_asleep(8);
    double sag = 0;
    for (int k = 0; k < 400; ++k) {
      m.cycle();
      sag = std::max(sag, (q0 - m.rig->plant().q()).cwiseAbs().maxCoeff());
    }
    EXPECT_EQ(m.state(), MachineState::holding) << to_string(mode) << ": " << to_string(m.tel().fault);
    EXPECT_LT(sag, 10e-6) << to_string(mode);
  }
}

// Skipped slots (a late wake-up on real buses, where machine time is the cycle grid's clock):
// the drives keep applying the last current and the machine moves on, so the motion's time
// must advance by the slots skipped, not by one period. The rig runs on the wall clock (the
// plant integrates every period, SYNC or not); every 100th cycle the master sleeps through 4
// slots (2 ms). Had the trajectory paused there, the machine would run ahead of it by
// 1.5 ms at up to 1 m/s each time: errors of about 1.5 mm. Bound: the run without skips plus
// what 2.5 ms on the last current can add (0.2 mm). Second variant: the first cycle after
// each skip also gets no TPDO in time (the drives answer after its deadline), so the position
// is extrapolated over the 5 periods elapsed: at the last measured rate times the elapsed time,
// not by one period's step (that would lag 4 periods behind: up to 2 mm).
// The benchmark in mode decoupled over the bus, from enabling to holding; step(m, k) runs
// the k-th cycle of the motion (a test's pattern of sleeps and late answers). Returns the
// largest tracking error while moving [m].
template <class Step>
double benchmark_worst_error(test::BusMachine& m, Step step) {
  core::Command c;
  c.kind = core::Command::Kind::mode;
  c.mode = ControlMode::decoupled;
  m.command(c);
  EXPECT_TRUE(m.enable());
  const Model model = make_model(m.cfg.base.machine);
  auto motion = make_benchmark_motion(model, Pose(core::as_vec(m.tel().pose)), m.cfg.benchmark);
  EXPECT_TRUE(motion) << motion.error();
  if (!motion) return 1.0;
  c.kind = core::Command::Kind::motion;
  c.trajectory = &*motion;
  c.motion_id = 1;
  m.command(c);
  double worst = 0;
  for (int k = 0; k < 40000 && m.state() == MachineState::moving; ++k) {
    step(m, k);
    if (m.state() == MachineState::moving) worst = std::max(worst, core::as_vec(m.tel().error).cwiseAbs().maxCoeff());
  }
  EXPECT_EQ(m.state(), MachineState::holding) << to_string(m.tel().fault);
  EXPECT_EQ(m.core->take_retired(), &*motion);
  return worst;
}

TEST(MotionCore, MotionTimeAdvancesBySkippedSlots) {
  auto run = [](bool skip, bool late_after_skip = false) {
    sim::RigOptions ro;
    ro.clock = sim::RigClock::wall;
    test::BusMachine m(config(), ro);
    int skips = 0;
    const double worst = benchmark_worst_error(m, [&](test::BusMachine& bm, int k) {
      if (skip && k % 100 == 99) {
        bm.master_asleep(4);  // the plant runs on
        ++skips;
        if (late_after_skip) {
          bm.cycle_answered_late();
          return;
        }
      }
      bm.cycle();
    });
    if (skip) {
      EXPECT_GT(skips, 30);
    }
    return worst;
  };
  const double plain = run(false), skipped = run(true), late = run(true, true);
  EXPECT_LT(skipped, plain + 200e-6) << "without skips " << plain * 1e6 << " um";
  EXPECT_LT(late, plain + 200e-6) << "without skips " << plain * 1e6 << " um";
}

// Every other cycle's TPDOs late for the whole benchmark (a drive or a bus answering right at
// the deadline): each missing position is extrapolated at the last measured rate, so the
// controller tracks as if every position had come (77.5 um against 76.1 um; holding the last
// position instead, half a millimetre behind at 1 m/s on every other cycle, faults the run).
TEST(MotionCore, EveryOtherTpdoLateStillTracks) {
  auto run = [](bool alternate) {
    test::BusMachine m(config());
    int late = 0;
    const double worst = benchmark_worst_error(m, [&](test::BusMachine& bm, int k) {
      if (alternate && k % 2 == 1) {
        bm.cycle_answered_late();
        ++late;
      } else {
        bm.cycle();
      }
    });
    if (alternate) {
      EXPECT_GT(late, 1000);
    }
    return worst;
  };
  const double plain = run(false), alternate = run(true);
  EXPECT_LT(alternate, plain + 100e-6) << "every TPDO in time: " << plain * 1e6 << " um";
}

// The acceptance test of the bus layer: the same controller over CANopen tracks as it does
// in the in-process simulation. Tolerance: RMS per drive within 5 % + 2 um of pkm-sim's.
// (They differ in the start: the bus run enables from a braked machine and holds first.)
TEST(MotionCore, BenchmarkOverTheBusTracksLikeTheSimulation) {
  for (ControlMode mode : {ControlMode::feedforward, ControlMode::decoupled}) {
    test::BusMachine m(config());
    const Tracking bus = run_benchmark_over_bus(m, mode);
    const sim::SimResult simulated = sim::run_benchmark(config().base.machine, closed_loop_options(config(), mode));
    ASSERT_GT(bus.n, 3000);
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(bus.rms()(j), simulated.rms_error(j), 0.05 * simulated.rms_error(j) + 2e-6)
          << to_string(mode) << " drive " << j + 1;
    }
  }
}

TEST(MotionCore, ControlledStopEndsAtRestOnThePath) {
  test::BusMachine m(config());
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m.command(c);
  ASSERT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000));
  const Model model = make_model(m.cfg.base.machine);
  auto motion = make_benchmark_motion(model, Pose(core::as_vec(m.core->telemetry().pose)), m.cfg.benchmark);
  ASSERT_TRUE(motion);
  c.kind = core::Command::Kind::motion;
  c.trajectory = &*motion;
  m.command(c);
  // Into the full-speed turn, then stop.
  m.run_until([&] { return m.core->telemetry().motion_t > motion->duration() * 0.6; }, 10000);
  ASSERT_EQ(m.state(), MachineState::moving);
  c.kind = core::Command::Kind::stop;
  m.command(c);
  EXPECT_EQ(m.state(), MachineState::stopping);
  double max_err = 0;
  for (int k = 0; k < 2000 && m.state() == MachineState::stopping; ++k) {
    m.cycle();
    max_err = std::max(max_err, core::as_vec(m.core->telemetry().error).cwiseAbs().maxCoeff());
  }
  EXPECT_EQ(m.state(), MachineState::holding);
  EXPECT_LT(max_err, 500e-6);  // no jolt: the decoupled mode stays within its usual errors
  for (int k = 0; k < 200; ++k) m.cycle();
  EXPECT_LT(m.rig->plant().twist().head<3>().norm(), 2e-3);  // at rest
}

TEST(MotionCore, DriveFaultDisablesAtOnceAndLatchesUntilEnable) {
  test::BusMachine m(config());
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m.command(c);
  ASSERT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000));
  m.rig->drive(2).inject_fault(0x2310, 0x01, m.now);  // over-current, EMCY
  ASSERT_TRUE(m.run_until([&] { return m.state() == MachineState::faulted; }, 20));
  EXPECT_EQ(m.core->telemetry().fault, core::FaultCause::drive);
  EXPECT_EQ(m.core->telemetry().fault_drive, 2);
  for (int k = 0; k < 20; ++k) m.cycle();
  EXPECT_TRUE(core::as_vec(m.core->telemetry().current).isZero());
  for (std::size_t j = 0; j < 6; ++j) EXPECT_FALSE(m.rig->drive(j).output_enabled()) << j;
  EXPECT_EQ(m.state(), MachineState::faulted);  // latched
  c.kind = core::Command::Kind::enable;
  m.command(c);
  EXPECT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000));
}

// A drive that leaves operation enabled without a fault while holding (here a controlword
// "disable voltage" from elsewhere on the bus: another master, a service tool) is a fault as
// soon as its statusword says so (within the statusword TPDO's inhibit time, 10 ms). Before,
// the master walked it back up within 3 cycles and it carried the load again with no fault
// and no event.
TEST(MotionCore, ADriveThatLeavesOperationEnabledIsAFaultNotWalkedBackUp) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.enable());
  m.cycles(200);
  sim::EmulatedDrive& d = m.rig->drive(2);
  const auto& rpdo = d.config().can.control_rpdo;
  drivers::Frame f = drivers::make_frame(rpdo.cob_id, {});
  f.len = rpdo.length_bytes();
  canopen::write_slot(f, canopen::find_slot(rpdo, canopen::object::kControlword, 0), 0x0000);
  d.on_frame(f, m.now);
  ASSERT_EQ(d.state(), canopen::Cia402State::switch_on_disabled);
  ASSERT_TRUE(m.run_until([&] { return m.state() == MachineState::faulted; }, 23));
  EXPECT_EQ(m.core->telemetry().fault, core::FaultCause::drive_dropped);
  EXPECT_EQ(m.core->telemetry().fault_drive, 2);
  EXPECT_EQ(m.core->telemetry().stop, core::StopCategory::immediate);
  for (int k = 0; k < 200; ++k) m.cycle();
  EXPECT_EQ(m.state(), MachineState::faulted);
  for (std::size_t j = 0; j < 6; ++j) EXPECT_FALSE(m.rig->drive(j).output_enabled()) << j;
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m.command(c);
  EXPECT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000));
}

// Enable sent while the master is still starting up: the first TPDOs arrive while enabling.
// A drive's first sample has no rate; were it taken against the zero the counts start from,
// one late TPDO right after it would extrapolate to twice the absolute position (q 0.92 m ->
// 1.84 m), an encoder jump at enable. Now the enable goes through.
TEST(MotionCore, ALateTpdoRightAfterTheFirstSampleIsHeldNotExtrapolatedFromZero) {
  test::BusMachine m(config());
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m.command(c);
  ASSERT_TRUE(m.run_until([&] { return m.tel().fresh_mask == 0x3f; }, 4000));
  const StrutVec q_first = core::as_vec(m.tel().q);
  m.cycle_answered_late();
  EXPECT_NE(m.state(), MachineState::faulted)
      << to_string(m.tel().fault) << " " << to_string(m.tel().controller_status);
  EXPECT_LT((core::as_vec(m.tel().q) - q_first).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000)) << to_string(m.tel().fault);
}

TEST(MotionCore, MotionRefusedUnlessHolding) {
  test::BusMachine m(config());
  const Model model = make_model(m.cfg.base.machine);
  auto motion = make_benchmark_motion(model, model.machine.home_pose, m.cfg.benchmark);
  ASSERT_TRUE(motion);
  core::Command c;
  c.kind = core::Command::Kind::motion;
  c.trajectory = &*motion;
  m.command(c);
  EXPECT_EQ(m.state(), MachineState::disabled);
  EXPECT_EQ(m.core->take_retired(), &*motion);  // handed back at once
}

TEST(MotionCore, CycleAllocatesNothing) {
  test::BusMachine m(config());
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m.command(c);
  ASSERT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000));
  const Model model = make_model(m.cfg.base.machine);
  auto motion = make_benchmark_motion(model, Pose(core::as_vec(m.core->telemetry().pose)), m.cfg.benchmark);
  ASSERT_TRUE(motion);
  c.kind = core::Command::Kind::motion;
  c.trajectory = &*motion;
  test::AllocationScope scope;
  m.command(c);
  for (int k = 0; k < 3000; ++k) m.cycle();
  EXPECT_EQ(scope.count(), 0u);
}

// ---- every way a motion ends: exactly one motion_done event, with its outcome ----------------

namespace {

// The benchmark from where the machine holds, commanded as motion `id`; the test keeps it.
struct RunningMotion {
  std::unique_ptr<Trajectory> trajectory;
  std::uint32_t id = 0;
};

// The benchmark from `from`, sent as motion `id`.
RunningMotion start_benchmark_from(test::BusMachine& m, const Pose& from, std::uint32_t id) {
  const Model model = make_model(m.cfg.base.machine);
  auto b = make_benchmark_motion(model, from, m.cfg.benchmark);
  EXPECT_TRUE(b) << b.error();
  RunningMotion r{std::make_unique<Sequence>(std::move(*b)), id};
  core::Command c;
  c.kind = core::Command::Kind::motion;
  c.trajectory = r.trajectory.get();
  c.motion_id = id;
  m.command(c);
  return r;
}

RunningMotion start_benchmark(test::BusMachine& m, std::uint32_t id) {
  return start_benchmark_from(m, Pose(core::as_vec(m.tel().pose)), id);
}

core::Command command(core::Command::Kind k) {
  core::Command c;
  c.kind = k;
  return c;
}

// The motion_done events of the cycles run until `until` holds (at most `max_cycles`).
struct Endings {
  std::vector<core::Event> events;
  const core::Event* only() const { return events.size() == 1 ? &events[0] : nullptr; }
};
template <class P>
Endings run_collecting_endings(test::BusMachine& m, P until, int max_cycles) {
  Endings out;
  for (int k = 0; k < max_cycles && !until(); ++k) {
    m.cycle();
    for (const core::Event& e : m.events)
      if (e.kind == core::Event::Kind::motion_done) out.events.push_back(e);
  }
  return out;
}

}  // namespace

TEST(MotionCore, ADisableDuringAMotionEndsItWithOneEvent) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.enable());
  RunningMotion r = start_benchmark(m, 11);
  m.cycles(500);
  ASSERT_EQ(m.state(), MachineState::moving);
  m.command(command(core::Command::Kind::disable));
  const Endings e = run_collecting_endings(
      m, [&] { return m.state() == MachineState::disabled; }, 4000);
  EXPECT_EQ(m.state(), MachineState::disabled);
  ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
  EXPECT_EQ(e.only()->motion_id, 11u);
  EXPECT_EQ(e.only()->end, core::MotionEnd::disabled);
  EXPECT_FALSE(e.only()->completed);
  EXPECT_EQ(m.tel().motion_id, 0u);
  EXPECT_EQ(m.core->take_retired(), r.trajectory.get());
}

// The same while a stop brakes it, and with stop and disable handled in one cycle.
TEST(MotionCore, ADisableWhileAStopBrakesTheMotionEndsItWithOneEvent) {
  for (const bool same_cycle : {false, true}) {
    SCOPED_TRACE(same_cycle ? "stop and disable in one cycle" : "disable while stopping");
    test::BusMachine m(config());
    ASSERT_TRUE(m.enable());
    RunningMotion r = start_benchmark(m, 12);
    m.cycles(500);
    m.command(command(core::Command::Kind::stop));
    if (!same_cycle) {
      m.cycles(50);
      ASSERT_EQ(m.state(), MachineState::stopping);
    }
    m.command(command(core::Command::Kind::disable));
    const Endings e = run_collecting_endings(
        m, [&] { return m.state() == MachineState::disabled; }, 4000);
    EXPECT_EQ(m.state(), MachineState::disabled);
    ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
    EXPECT_EQ(e.only()->motion_id, 12u);
    EXPECT_EQ(e.only()->end, core::MotionEnd::disabled);
    EXPECT_EQ(m.core->take_retired(), r.trajectory.get());
  }
}

TEST(MotionCore, ACompletedMotionEndsWithOneEventSayingCompleted) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.enable());
  RunningMotion r = start_benchmark(m, 13);
  const Endings e = run_collecting_endings(
      m, [&] { return m.state() == MachineState::holding; }, 40000);
  ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
  EXPECT_EQ(e.only()->motion_id, 13u);
  EXPECT_EQ(e.only()->end, core::MotionEnd::completed);
  EXPECT_TRUE(e.only()->completed);
  // Nothing more afterwards.
  EXPECT_TRUE(run_collecting_endings(
                  m, [] { return false; }, 200)
                  .events.empty());
}

TEST(MotionCore, AStoppedMotionEndsWithOneEventSayingStopped) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.enable());
  RunningMotion r = start_benchmark(m, 14);
  m.cycles(500);
  m.command(command(core::Command::Kind::stop));
  m.command(command(core::Command::Kind::stop));  // a second stop changes nothing
  const Endings e = run_collecting_endings(
      m, [&] { return m.state() == MachineState::holding; }, 4000);
  ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
  EXPECT_EQ(e.only()->end, core::MotionEnd::stopped);
  EXPECT_EQ(m.core->take_retired(), r.trajectory.get());
}

// An immediate fault during the motion: a drive's EMCY, and a drive that drops out of
// operation enabled without a fault (a stray controlword: safe torque off, a local stop).
TEST(MotionCore, AnImmediateFaultDuringAMotionEndsItWithOneEventSayingFaulted) {
  for (const bool dropped : {false, true}) {
    SCOPED_TRACE(dropped ? "drive dropped" : "drive fault");
    test::BusMachine m(config());
    ASSERT_TRUE(m.enable());
    RunningMotion r = start_benchmark(m, 15);
    m.cycles(500);
    sim::EmulatedDrive& d = m.rig->drive(2);
    if (dropped) {
      const auto& rpdo = d.config().can.control_rpdo;
      drivers::Frame f = drivers::make_frame(rpdo.cob_id, {});
      f.len = rpdo.length_bytes();
      canopen::write_slot(f, canopen::find_slot(rpdo, canopen::object::kControlword, 0), 0x0000);
      d.on_frame(f, m.now);
    } else {
      d.inject_fault(0x2310, 0x01, m.now);
    }
    const Endings e = run_collecting_endings(
        m, [&] { return m.state() == MachineState::faulted; }, 50);
    EXPECT_EQ(m.state(), MachineState::faulted);
    EXPECT_EQ(m.tel().fault, dropped ? core::FaultCause::drive_dropped : core::FaultCause::drive);
    ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
    EXPECT_EQ(e.only()->motion_id, 15u);
    EXPECT_EQ(e.only()->end, core::MotionEnd::faulted);
    EXPECT_TRUE(run_collecting_endings(
                    m, [] { return false; }, 200)
                    .events.empty());
    EXPECT_EQ(m.core->take_retired(), r.trajectory.get());
  }
}

// A controlled fault (overruns in a row) brakes on the path, then disables: one event, at rest.
TEST(MotionCore, AControlledFaultEndsTheMotionOnceAtRestSayingFaulted) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.enable());
  RunningMotion r = start_benchmark(m, 16);
  m.cycles(500);
  for (int k = 0; k < 11; ++k) m.core->note_wake(true, 0);
  m.cycle();
  ASSERT_EQ(m.state(), MachineState::stopping);
  EXPECT_EQ(m.tel().motion_id, 16u);  // still on its path while braking
  const Endings e = run_collecting_endings(
      m, [&] { return m.state() == MachineState::faulted; }, 4000);
  EXPECT_EQ(m.tel().fault, core::FaultCause::overruns);
  ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
  EXPECT_EQ(e.only()->end, core::MotionEnd::faulted);
  EXPECT_FALSE(e.only()->completed);
}

// Refused: the machine not holding, or another motion running (which goes on, untouched).
TEST(MotionCore, ARefusedMotionEndsWithOneEventSayingRefused) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.operational());
  RunningMotion early = start_benchmark(m, 17);  // disabled
  Endings e = run_collecting_endings(
      m, [] { return false; }, 1);
  ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
  EXPECT_EQ(e.only()->motion_id, 17u);
  EXPECT_EQ(e.only()->end, core::MotionEnd::refused);
  EXPECT_EQ(m.core->take_retired(), early.trajectory.get());
  ASSERT_TRUE(m.enable());
  RunningMotion first = start_benchmark(m, 18);
  m.cycles(100);
  RunningMotion second = start_benchmark(m, 19);
  e = run_collecting_endings(
      m, [] { return false; }, 1);
  ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
  EXPECT_EQ(e.only()->motion_id, 19u);
  EXPECT_EQ(e.only()->end, core::MotionEnd::refused);
  EXPECT_EQ(m.core->take_retired(), second.trajectory.get());
  EXPECT_EQ(m.state(), MachineState::moving);
  EXPECT_EQ(m.tel().motion_id, 18u);
}

// Many events in one cycle (here mode changes at standstill): the motion's end is not the one
// dropped.
TEST(MotionCore, AMotionEndIsNotDroppedAmongManyEventsInOneCycle) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.operational());
  core::Command c = command(core::Command::Kind::mode);
  c.mode = ControlMode::pid;
  for (int k = 0; k < 3 * core::MotionCore::kMaxEvents; ++k) m.command(c);
  RunningMotion r = start_benchmark(m, 20);
  for (int k = 0; k < 3 * core::MotionCore::kMaxEvents; ++k) m.command(c);
  const Endings e = run_collecting_endings(
      m, [] { return false; }, 1);
  ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
  EXPECT_EQ(e.only()->motion_id, 20u);
  EXPECT_EQ(e.only()->end, core::MotionEnd::refused);
}

// A mode change's event names the new mode: the supervisor streams it from the event, since
// its last sample may be of the cycle before the change (it named the old mode then).
TEST(MotionCore, AModeChangeEventNamesTheNewMode) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.operational());
  for (const ControlMode mode : {ControlMode::pid, ControlMode::feedforward, ControlMode::decoupled}) {
    core::Command c = command(core::Command::Kind::mode);
    c.mode = mode;
    m.command(c);
    m.cycle();
    bool seen = false;
    for (int i = 0; i < m.events.n; ++i) {
      const core::Event& e = m.events.e[static_cast<std::size_t>(i)];
      if (e.kind != core::Event::Kind::mode_changed) continue;
      seen = true;
      EXPECT_EQ(e.mode, mode) << to_string(mode);
    }
    EXPECT_TRUE(seen) << to_string(mode);
  }
}

// An enable right after a disable (handled while disabling) is carried out, not ignored.
TEST(MotionCore, AnEnableWhileDisablingEnablesAgain) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.enable());
  m.command(command(core::Command::Kind::disable));
  ASSERT_EQ(m.state(), MachineState::disabling);
  m.command(command(core::Command::Kind::enable));
  EXPECT_TRUE(m.run_until([&] { return m.state() == MachineState::holding; }, 4000)) << to_string(m.state());
}

// A motion starts where the desired motion stands. One planned from a pose 50 um from the
// one being held (a hold that moved since the supervisor planned it: a disable and enable in
// between) would step q_d by that much in one cycle: refused, and the machine keeps holding.
// The held pose itself (telemetry pose_d) is accepted.
TEST(MotionCore, AMotionThatDoesNotStartAtTheHeldPoseIsRefused) {
  test::BusMachine m(config());
  ASSERT_TRUE(m.operational());
  ASSERT_TRUE(m.enable());
  const Pose held = core::as_vec(m.tel().pose_d);
  Pose off = held;
  off(2) += 50e-6;  // 50 um higher
  RunningMotion bad = start_benchmark_from(m, off, 31);
  Endings e = run_collecting_endings(
      m, [] { return false; }, 1);
  ASSERT_NE(e.only(), nullptr) << e.events.size() << " motion_done events";
  EXPECT_EQ(e.only()->motion_id, 31u);
  EXPECT_EQ(e.only()->end, core::MotionEnd::refused);
  EXPECT_EQ(m.state(), MachineState::holding);
  EXPECT_EQ(m.core->take_retired(), bad.trajectory.get());
  RunningMotion good = start_benchmark_from(m, held, 32);
  m.cycles(2);
  EXPECT_EQ(m.state(), MachineState::moving);
  EXPECT_EQ(m.tel().motion_id, 32u);
}
