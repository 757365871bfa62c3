// SPDX-License-Identifier: Apache-2.0
// The fault matrix (docs/faults.md): every fault a user can meet on the bus or
// the machine, injected through the rig's fault schedule (pkm-plant's --fault switches, the
// config's plant.faults) or straight on the loopback bus, with the machine running the
// benchmark in lockstep. Each test checks the detection (cause, drive or bus, how soon), the
// reaction (stop category, drives' outputs, where the machine comes to rest), that it is
// latched and recoverable by enable, and that nothing else is lost (the other drives, the
// motion when the fault is one the controller rides through).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "bus_machine.hpp"
#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/control/point_to_point.hpp"
#include "pkmd/drivers/bus_error.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd {
namespace {

using core::FaultCause;
using core::MachineState;
using core::StopCategory;
using test::BusMachine;

// Faults are scheduled at this machine time [s]: the benchmark is under way by then (the
// drives are up and enabled after ~0.2 s, approach + circle last ~2.0 s); each test asserts it.
constexpr double kT = 1.0;
constexpr int kMaxCycles = 12000;

sim::RigOptions with(std::initializer_list<const char*> faults) {
  sim::RigOptions o;
  o.faults = test::schedule(faults);
  return o;
}

// What happened from the fault time on.
struct Watch {
  int fault_cycle = -1;  // cycles after kT until the fault was latched (-1: never)
  FaultCause cause = FaultCause::none;
  StopCategory stop = StopCategory::none;
  int drive = -1, bus = -1;
  ControllerStatus controller = ControllerStatus::ok;
  int torque_off_cycle = -1;         // cycles after kT until every drive's output was off
  bool completed = false;            // the motion reached its end
  double max_error = 0;              // [m] |q_d - q| as measured, while controlling, over the motion
  double max_q = 0, min_q = 1e9;     // [m] the plant's true strut lengths, from kT on
  std::vector<MachineState> states;  // state changes from kT on
  std::uint16_t missing_total = 0;   // TPDOs extrapolated from kT on
};

class FaultMatrix : public ::testing::Test {
 protected:
  std::unique_ptr<BusMachine> m;
  std::unique_ptr<Trajectory> motion;

  void start(sim::RigOptions ro, SystemConfig cfg = test::palida()) {
    m = std::make_unique<BusMachine>(ro, std::move(cfg));
    ASSERT_TRUE(m->enable()) << to_string(m->state()) << " " << to_string(m->tel().fault);
    const Model model = make_model(m->cfg.base.machine);
    auto b = make_benchmark_motion(model, Pose(core::as_vec(m->tel().pose)), m->cfg.benchmark);
    ASSERT_TRUE(b) << b.error();
    command_motion(std::make_unique<Sequence>(std::move(*b)));
    ASSERT_LT(static_cast<double>(m->now) * 1e-9, kT - 0.1) << "start-up took too long for the schedule";
  }
  void command_motion(std::unique_ptr<Trajectory> t) {
    motion = std::move(t);
    core::Command c;
    c.kind = core::Command::Kind::motion;
    c.trajectory = motion.get();
    c.motion_id = 1;
    m->command(c);
    m->cycle();
    ASSERT_EQ(m->state(), MachineState::moving);
  }
  bool all_outputs_off() const {
    for (std::size_t j = 0; j < m->rig->drive_count(); ++j)
      if (m->rig->drive(j).output_enabled()) return false;
    return true;
  }
  // Runs to kT, then until the machine is at rest (holding or faulted) or max cycles.
  Watch run(int max_after = kMaxCycles) {
    m->run_to(kT);
    EXPECT_EQ(m->state(), MachineState::moving) << "the fault must hit a moving machine";
    Watch w;
    MachineState last = m->state();
    for (int i = 0; i < max_after; ++i) {
      m->cycle();
      const core::Telemetry& t = m->tel();
      for (const core::Event& e : m->events)
        if (e.kind == core::Event::Kind::motion_done && e.completed) w.completed = true;
      if (t.state != last) w.states.push_back(last = t.state);
      if (w.fault_cycle < 0 && t.fault != FaultCause::none) {
        w.fault_cycle = i;
        w.cause = t.fault;
        w.stop = t.stop;
        w.drive = t.fault_drive;
        w.bus = t.fault_bus;
        w.controller = t.controller_status;
      }
      if (w.torque_off_cycle < 0 && all_outputs_off()) w.torque_off_cycle = i;
      w.missing_total = static_cast<std::uint16_t>(w.missing_total + t.missing_positions);
      if (t.state == MachineState::moving || t.state == MachineState::stopping || t.state == MachineState::holding)
        for (double e : t.error) w.max_error = std::max(w.max_error, std::abs(e));
      const StrutVec q = m->rig->plant().q();
      w.max_q = std::max(w.max_q, q.maxCoeff());
      w.min_q = std::min(w.min_q, q.minCoeff());
      if (t.state == MachineState::holding || t.state == MachineState::faulted) {
        if (t.state == MachineState::faulted && w.torque_off_cycle < 0) continue;  // until off
        break;
      }
    }
    return w;
  }
  // Latched: stays faulted with the drives off for 0.2 s; enable then brings it back to holding.
  void expect_latched_then_recovers() {
    const FaultCause cause = m->tel().fault;
    m->cycles(400);
    EXPECT_EQ(m->state(), MachineState::faulted);
    EXPECT_EQ(m->tel().fault, cause) << "the cause stays what it was";
    EXPECT_TRUE(all_outputs_off());
    core::Command c;
    c.kind = core::Command::Kind::enable;
    m->command(c);
    EXPECT_TRUE(m->run_until([&] { return m->state() == MachineState::holding; }, 6000))
        << to_string(m->state()) << " " << to_string(m->tel().fault);
    EXPECT_EQ(m->tel().fault, FaultCause::none);
  }
};

// A TPDO lost once: the position is extrapolated for that cycle and counted; nothing stops.
TEST_F(FaultMatrix, OneLostTpdoIsExtrapolatedAndCounted) {
  start(with({"drop_tx:2=1@1.0", "clear:2=drop_tx@1.0003"}));
  const Watch w = run();
  EXPECT_EQ(w.fault_cycle, -1) << to_string(w.cause);
  EXPECT_TRUE(w.completed);
  EXPECT_EQ(m->master->drive(2).tpdo_missed, 1u);
  EXPECT_EQ(w.missing_total, 1);
  for (std::size_t j = 0; j < 6; ++j) {
    if (j != 2) {
      EXPECT_EQ(m->master->drive(j).tpdo_missed, 0u) << "drive " << j;
    }
  }
  EXPECT_LT(w.max_error, 150e-6);  // the decoupled mode's undisturbed bound (README)
}

// A run of lost TPDOs: max_missing_positions (3) are extrapolated, the 4th is an immediate stop.
TEST_F(FaultMatrix, RunOfLostTpdosIsAnImmediateStop) {
  start(with({"silence:2@1.0", "clear:2=silence@1.1"}));
  const Watch w = run();
  EXPECT_EQ(w.cause, FaultCause::tpdo_missing);
  EXPECT_EQ(w.drive, 2);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  EXPECT_EQ(w.fault_cycle, 3) << "the 4th missing TPDO in a row";
  EXPECT_LE(w.torque_off_cycle, w.fault_cycle + 2) << "every drive disabled, not only drive 2";
  EXPECT_FALSE(w.completed);
  expect_latched_then_recovers();
}

// Frames that arrive after the receive deadline: counted late, the cycle extrapolates; one is
// ridden through, a run of them is the missing-TPDO fault.
TEST_F(FaultMatrix, OneLateFrameIsExtrapolatedAndCountedLate) {
  start(with({"delay_tx:1=300@1.0", "clear:1=delay_tx@1.0003"}));
  const Watch w = run();
  EXPECT_EQ(w.fault_cycle, -1) << to_string(w.cause);
  EXPECT_TRUE(w.completed);
  EXPECT_EQ(m->master->drive(1).tpdo_missed, 1u);
  EXPECT_GE(m->master->drive(1).tpdo_late, 1u);
  EXPECT_LT(w.max_error, 150e-6);
}

TEST_F(FaultMatrix, LateFramesInARowAreAnImmediateStop) {
  start(with({"delay_tx:1=300@1.0", "clear:1=delay_tx@1.1"}));
  const Watch w = run();
  EXPECT_EQ(w.cause, FaultCause::tpdo_missing);
  EXPECT_EQ(w.drive, 1);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  EXPECT_EQ(w.fault_cycle, 3);
  EXPECT_GE(m->master->drive(1).tpdo_late, 3u);
  expect_latched_then_recovers();
}

// Runs of late TPDOs, each within max_missing_positions (3), one in time between them: drive 1
// answers late 3 cycles of 4 for 16 ms of the benchmark (8 runs, 24 TPDOs late). The machine
// does nothing unphysical (the plant moves as commanded), so nothing may trip. Were the rate
// of a fresh sample taken against an extrapolated count, or the jump and the speed judged
// against one, each run would multiply the extrapolation's error by about -3 (a run's error
// lands in one period's rate, which the next run extrapolates over 3 periods): from a count's
// rounding to more than the speed limit, or the 2 mm jump limit, within the 8 runs.
sim::RigOptions late_runs() {
  sim::RigOptions ro;
  for (int r = 0; r < 8; ++r) {
    const double t0 = kT + 2e-3 * r;  // 4 cycles per run: 3 late, 1 in time
    char on[64], off[64];
    std::snprintf(on, sizeof on, "delay_tx:1=300@%.4f", t0);
    std::snprintf(off, sizeof off, "clear:1=delay_tx@%.4f", t0 + 1.5e-3);
    ro.faults.add(sim::parse_fault_spec(on).entry);
    ro.faults.add(sim::parse_fault_spec(off).entry);
  }
  return ro;
}

TEST_F(FaultMatrix, RunsOfLateTpdosWithinTheLimitAreRiddenThrough) {
  start(late_runs());
  const Watch w = run();
  EXPECT_EQ(w.fault_cycle, -1) << to_string(w.cause) << " " << to_string(w.controller) << " drive " << w.drive;
  EXPECT_TRUE(w.completed);
  EXPECT_EQ(m->master->drive(1).tpdo_missed, 24u);
  EXPECT_EQ(w.missing_total, 24);
  EXPECT_LT(w.max_error, 300e-6) << "within twice the decoupled mode's undisturbed bound";
}

// The same with the speed and following-error limits out of the way (the qemu test loosened
// both): what is left is the jump check, which must not read the extrapolation's error as a
// jump. (Before, it tripped encoder_jump on drive 1 at the 8th run's fresh sample.)
TEST_F(FaultMatrix, RunsOfLateTpdosAreNoEncoderJump) {
  SystemConfig cfg = test::palida();
  cfg.controller.limits.strut_velocity = 100.0;
  cfg.controller.limits.following_error = 0.05;
  start(late_runs(), cfg);
  const Watch w = run();
  EXPECT_EQ(w.fault_cycle, -1) << to_string(w.cause) << " " << to_string(w.controller) << " drive " << w.drive;
  EXPECT_TRUE(w.completed);
  EXPECT_EQ(m->master->drive(1).tpdo_missed, 24u);
  EXPECT_LT(w.max_error, 300e-6);
}

// Positions that never arrive in time while enabling (every TPDO late): the controller is
// not started from counts it never received; the enable ends in tpdo_missing at its timeout.
TEST_F(FaultMatrix, LateFramesWhileEnablingDoNotStartTheController) {
  m = std::make_unique<BusMachine>(with({"delay_tx:3=300@0.0"}));
  ASSERT_TRUE(m->operational());
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m->command(c);
  const double t_enable = static_cast<double>(m->now) * 1e-9;
  ASSERT_TRUE(m->run_until([&] { return m->state() != MachineState::enabling; }, 6000));
  EXPECT_EQ(m->state(), MachineState::faulted);
  EXPECT_EQ(m->tel().fault, FaultCause::tpdo_missing);
  EXPECT_EQ(m->tel().fault_drive, 3);
  EXPECT_NEAR(static_cast<double>(m->now) * 1e-9 - t_enable, m->cfg.supervision.core.enable_timeout, 0.01);
  EXPECT_GT(m->master->drive(3).tpdo_late, 1000u);
}

// A corrupted frame (wrong length on a TPDO's identifier): counted malformed, ignored.
TEST_F(FaultMatrix, CorruptedFrameIsCountedAndIgnored) {
  start(with({"corrupt_tx:4=1@1.0", "clear:4=corrupt_tx@1.0003"}));
  const Watch w = run();
  EXPECT_EQ(w.fault_cycle, -1) << to_string(w.cause);
  EXPECT_TRUE(w.completed);
  EXPECT_GE(m->master->drive(4).malformed + m->master->bus_health(2).malformed_frames, 1u);
  EXPECT_EQ(m->master->drive(4).tpdo_missed, 1u);
  EXPECT_LT(w.max_error, 150e-6);
}

// A babbling node floods bus can1 with 1000 frames per cycle on identifiers the master
// listens to (a TPDO's and a statusword's, wrong lengths). The loopback queue (like a
// socket's receive buffer) drops what does not fit and counts it; the master reads a bounded
// number per poll and counts the rest malformed; the drives' TPDOs still arrive: no fault.
TEST_F(FaultMatrix, FrameFloodIsBoundedCountedAndRiddenThrough) {
  start(with({}));
  auto babbler = m->registry.bus("can1").open();
  m->run_to(kT);
  const std::uint64_t malformed_before = m->master->drive(2).malformed;
  for (int i = 0; i < 200; ++i) {  // 0.1 s of flood
    for (int n = 0; n < 1000; ++n) {
      drivers::Frame f = drivers::make_frame(n % 2 ? 0x183 : 0x283, {});
      f.len = 7;
      (void)babbler->send(f);
    }
    m->cycle();
    ASSERT_NE(m->state(), MachineState::faulted) << to_string(m->tel().fault) << " at flood cycle " << i;
  }
  const Watch w = run();
  EXPECT_EQ(w.fault_cycle, -1) << to_string(w.cause);
  EXPECT_TRUE(w.completed);
  EXPECT_GT(m->master->drive(2).malformed - malformed_before, 10'000u);
  const drivers::TransportCounters c = m->master->bus_health(1).transport;
  EXPECT_GT(c.rx_dropped + babbler->counters().tx_dropped, 100'000u) << "the queue bounded the flood";
  EXPECT_LT(w.max_error, 150e-6);
}

// A drive faults (EMCY 0x2310, overcurrent): every drive disabled at once, the code kept.
TEST_F(FaultMatrix, DriveFaultWithEmcyIsAnImmediateStop) {
  start(with({"drive_fault:3=0x2310@1.0"}));
  const Watch w = run();
  EXPECT_EQ(w.cause, FaultCause::drive);
  EXPECT_EQ(w.drive, 3);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  EXPECT_LE(w.fault_cycle, 1);
  EXPECT_LE(w.torque_off_cycle, w.fault_cycle + 2);
  EXPECT_EQ(m->master->drive(3).emcy_code, 0x2310);
  EXPECT_EQ(m->tel().fault_drive_code, 0x2310) << "the status message names the code";
  expect_latched_then_recovers();  // enable sends the fault reset
}

// A drive stopped at the drive: its safe-torque-off input (or a local stop) takes it to
// switch on disabled with no fault and no EMCY. Before, the master walked it straight back
// to operation enabled under the running motion: an automatic restart. Now it is a fault at
// once, naming the drive; enable works again once the input is released.
TEST_F(FaultMatrix, DriveStoppedAtTheDriveIsAnImmediateStopNotARestart) {
  start(with({"safe_torque_off:2@1.0", "clear:2=safe_torque_off@1.3"}));
  const Watch w = run();
  EXPECT_EQ(w.cause, FaultCause::drive_dropped);
  EXPECT_EQ(w.drive, 2);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  EXPECT_LE(w.fault_cycle, 2);
  EXPECT_LE(w.torque_off_cycle, w.fault_cycle + 2);
  EXPECT_EQ(m->tel().fault_drive_code, 0) << "no EMCY: only the statusword told";
  EXPECT_NE(m->rig->drive(2).state(), canopen::Cia402State::operation_enabled);
  expect_latched_then_recovers();  // the input is released at 1.3 s, within the enable timeout
}

// Enabling while a drive's safe-torque-off input is active: it stays in switch on disabled
// without a fault, so the enable times out, and the fault names that drive.
TEST_F(FaultMatrix, EnableWithADriveHeldOffBySafeTorqueOffNamesTheDrive) {
  m = std::make_unique<BusMachine>(with({"safe_torque_off:4@0.0"}));
  ASSERT_TRUE(m->operational());
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m->command(c);
  ASSERT_TRUE(m->run_until([&] { return m->state() == MachineState::faulted; }, 6000)) << to_string(m->state());
  EXPECT_EQ(m->tel().fault, FaultCause::enable_timeout);
  EXPECT_EQ(m->tel().fault_drive, 4);
  EXPECT_TRUE(all_outputs_off());
}

// A drive's heartbeat lost: while moving its TPDOs stop with it and trip first (above); at
// rest (disabled) the consumer times out after 60 ms and the next enable fails on that drive.
TEST_F(FaultMatrix, HeartbeatLostAtRestRefusesTheEnable) {
  m = std::make_unique<BusMachine>(with({"silence:5@0.5", "clear:5=silence@3.0"}));
  ASSERT_TRUE(m->operational());
  m->run_to(0.5);
  const int timeout_cycles = m->layout.drives[5].heartbeat_timeout_ms * 2;
  ASSERT_TRUE(m->run_until([&] { return m->master->drive(5).heartbeat == canopen::HeartbeatStatus::timed_out; },
                           timeout_cycles + 100));
  EXPECT_GE(static_cast<double>(m->now) * 1e-9 - 0.5, 0.060 - 0.021) << "timed out at 60 ms (+/- one 20 ms beat)";
  EXPECT_TRUE(m->master->drive(5).faulted());
  core::Command c;
  c.kind = core::Command::Kind::enable;
  m->command(c);
  ASSERT_TRUE(m->run_until([&] { return m->state() == MachineState::faulted; }, 5000));
  EXPECT_EQ(m->tel().fault, FaultCause::drive);
  EXPECT_EQ(m->tel().fault_drive, 5);
  EXPECT_TRUE(m->tel().fault_drive_silent) << "the status message says the heartbeat was lost";
  m->run_to(3.1);  // the drive talks again
  m->command(c);
  EXPECT_TRUE(m->run_until([&] { return m->state() == MachineState::holding; }, 6000)) << to_string(m->tel().fault);
}

// Bus-off: the bus carries nothing more; a fault at once, naming the bus.
TEST_F(FaultMatrix, BusOffIsAnImmediateStopNamingTheBus) {
  start(with({"bus_off:0@1.0", "clear:0=bus_off@1.05"}));
  const Watch w = run();
  EXPECT_EQ(w.cause, FaultCause::bus);
  EXPECT_EQ(w.bus, 0);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  EXPECT_LE(w.fault_cycle, 1) << "before the TPDOs are missed three times";
  expect_latched_then_recovers();
}

// Error-passive (and back): an event and a telemetry bit, no stop; frames still flow.
TEST_F(FaultMatrix, ErrorPassiveIsReportedAndRiddenThrough) {
  start(with({}));
  m->run_to(kT);
  m->registry.bus("can1").inject_error_frame(
      drivers::make_controller_state_frame(drivers::ControllerState::error_passive, 130, 12));
  m->cycle();
  bool reported = false;
  for (const core::Event& e : m->events)
    reported =
        reported || (e.kind == core::Event::Kind::bus_state && e.bus == 1 && e.bus_state == core::LinkState::degraded);
  EXPECT_TRUE(reported);
  EXPECT_EQ(m->tel().bus_degraded_mask, 0b010);
  m->cycles(100);
  m->registry.bus("can1").inject_error_frame(
      drivers::make_controller_state_frame(drivers::ControllerState::error_active, 20, 0));
  m->cycle();
  EXPECT_EQ(m->tel().bus_degraded_mask, 0);
  const Watch w = run();
  EXPECT_EQ(w.fault_cycle, -1) << to_string(w.cause);
  EXPECT_TRUE(w.completed);
  EXPECT_LT(w.max_error, 150e-6);
}

// A stuck encoder: the plant moves on, the measurement does not; the following error grows
// at the strut's speed and trips the immediate stop.
TEST_F(FaultMatrix, StuckEncoderTripsTheFollowingError) {
  start(with({"stuck_encoder:1@1.0", "clear:1=stuck_encoder@1.2"}));
  const Watch w = run();
  EXPECT_EQ(w.cause, FaultCause::controller);
  EXPECT_EQ(w.controller, ControllerStatus::following_error);
  EXPECT_EQ(w.drive, 1);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  EXPECT_GT(w.fault_cycle, 0);
  EXPECT_LT(w.fault_cycle, 100) << "5 mm at the strut's speed takes < 50 ms";
  expect_latched_then_recovers();
}

// An encoder jump of 3 mm in one cycle (more than 4 m/s): the implausible step is an
// immediate stop in the cycle it is seen.
TEST_F(FaultMatrix, EncoderJumpIsAnImmediateStop) {
  const auto jump = static_cast<long>(std::lround(3e-3 / test::palida().base.machine.drives.encoder_resolution));
  const std::string spec = "encoder_jump:4=" + std::to_string(jump) + "@1.0";
  start(with({spec.c_str(), "clear:4=encoder_jump@1.1"}));
  const Watch w = run();
  EXPECT_EQ(w.cause, FaultCause::controller);
  EXPECT_EQ(w.controller, ControllerStatus::encoder_jump);
  EXPECT_EQ(w.drive, 4);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  EXPECT_LE(w.fault_cycle, 1);
  expect_latched_then_recovers();
}

// A collision (the platform blocked): following error, immediate stop.
TEST_F(FaultMatrix, FollowingErrorExceededIsAnImmediateStop) {
  start(with({"block@1.0", "clear=block@1.2"}));
  const Watch w = run();
  EXPECT_EQ(w.cause, FaultCause::controller);
  EXPECT_EQ(w.controller, ControllerStatus::following_error);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  EXPECT_LT(w.fault_cycle, 100);
  expect_latched_then_recovers();
}

// The stroke end approached at speed by a motion that no check stopped (given to the core
// directly, as a bug in a planner would): the look-ahead starts a controlled stop while the
// braking distance still fits, the machine comes to rest inside the stroke, then disables.
// No clamp at the stroke end: the controller's own stroke fault never fires.
TEST_F(FaultMatrix, StrokeApproachedAtSpeedBrakesInTime) {
  start(with({}));
  m->run_until([&] { return m->state() == MachineState::holding; }, kMaxCycles);  // benchmark done
  ASSERT_EQ(m->state(), MachineState::holding);
  const Model model = make_model(m->cfg.base.machine);
  const double q_max = m->cfg.base.machine.stroke_max;
  const double q_min = m->cfg.base.machine.stroke_min;
  const double guard = m->cfg.supervision.core.stroke_guard;
  const Pose from(core::as_vec(m->tel().pose));
  // Straight along z until some strut is 50 mm past a stroke end (found with the IK).
  Pose to = from;
  bool found = false;
  for (double dz = 0; dz < 1.0 && !found; dz += 1e-3) {
    for (double sign : {-1.0, 1.0}) {
      to = from;
      to(2) = from(2) + sign * dz;
      IkData<double> ik;
      inverse_kinematics(model, to, ik);
      if (ik.q.maxCoeff() > q_max + 0.05 || ik.q.minCoeff() < q_min - 0.05) {
        found = true;
        break;
      }
    }
  }
  ASSERT_TRUE(found);
  PtpLimits fast;
  fast.linear_velocity = 0.5;
  fast.linear_acceleration = 5.0;
  auto p = PointToPoint::create(model, from, to, fast);
  ASSERT_TRUE(p) << p.error();
  command_motion(std::make_unique<PointToPoint>(std::move(*p)));
  Watch w;
  double speed_at_trip = 0;
  MachineState last = m->state();
  for (int i = 0; i < kMaxCycles && m->state() != MachineState::faulted; ++i) {
    m->cycle();
    const StrutVec q = m->rig->plant().q();
    w.max_q = std::max(w.max_q, q.maxCoeff());
    w.min_q = std::min(w.min_q, q.minCoeff());
    if (m->state() != last) w.states.push_back(last = m->state());
    if (w.fault_cycle < 0 && m->tel().fault != FaultCause::none) {
      w.fault_cycle = i;
      w.cause = m->tel().fault;
      w.stop = m->tel().stop;
      speed_at_trip = m->rig->plant().q_dot().cwiseAbs().maxCoeff();
    }
  }
  EXPECT_EQ(w.cause, FaultCause::stroke_ahead);
  EXPECT_EQ(w.stop, StopCategory::controlled);
  EXPECT_GT(speed_at_trip, 0.2) << "[m/s] the stroke end was approached at speed";
  ASSERT_GE(w.states.size(), 2u);
  EXPECT_EQ(w.states[0], MachineState::stopping) << "braked on the path first";
  EXPECT_EQ(w.states.back(), MachineState::faulted) << "then disabled";
  EXPECT_LT(w.max_q, q_max - guard + 0.5e-3) << "came to rest inside the stroke (guard less tracking error)";
  EXPECT_GT(w.min_q, q_min + guard - 0.5e-3);
  EXPECT_LT(m->rig->plant().q_dot().cwiseAbs().maxCoeff(), 5e-3) << "at rest when disabled";
  EXPECT_TRUE(all_outputs_off());
}

// Current saturated longer than max_saturation_time (the controller's current limit cut to
// 3 A, under the benchmark's 3.9 A peak): a controlled stop, then disabled.
TEST_F(FaultMatrix, CurrentSaturatedTooLongIsAControlledStop) {
  SystemConfig cfg = test::palida();
  cfg.controller.limits.current = 3.0;
  start(with({}), cfg);
  Watch w;
  MachineState last = m->state();
  for (int i = 0; i < kMaxCycles && m->state() != MachineState::faulted && m->state() != MachineState::holding; ++i) {
    m->cycle();
    if (m->state() != last) w.states.push_back(last = m->state());
    if (w.fault_cycle < 0 && m->tel().fault != FaultCause::none) {
      w.cause = m->tel().fault;
      w.stop = m->tel().stop;
      w.fault_cycle = i;
    }
  }
  EXPECT_EQ(w.cause, FaultCause::current_saturated);
  EXPECT_EQ(w.stop, StopCategory::controlled);
  ASSERT_GE(w.states.size(), 2u);
  EXPECT_EQ(w.states[0], MachineState::stopping);
  EXPECT_EQ(w.states.back(), MachineState::faulted);
  EXPECT_TRUE(all_outputs_off());
  expect_latched_then_recovers();
}

// RT overruns in a row (as the RT loop reports its wake-ups): more than max_overruns_in_a_row
// (10) is a controlled stop; a single long stall that misses 20 slots is one too.
TEST_F(FaultMatrix, OverrunsInARowAreAControlledStop) {
  start(with({}));
  m->run_to(kT);
  const std::uint32_t n = m->cfg.supervision.core.max_overruns_in_a_row;
  for (std::uint32_t i = 0; i < n; ++i) {
    m->core->note_wake(true, 0);
    m->cycle();
    ASSERT_EQ(m->tel().fault, FaultCause::none) << "overrun " << i + 1 << " of " << n << " allowed";
  }
  m->core->note_wake(false, 0);  // one on time resets the count
  m->cycle();
  for (std::uint32_t i = 0; i <= n; ++i) {
    m->core->note_wake(true, 0);
    m->cycle();
  }
  EXPECT_EQ(m->tel().fault, FaultCause::overruns);
  EXPECT_EQ(m->tel().stop, StopCategory::controlled);
  EXPECT_EQ(m->state(), MachineState::stopping);
  EXPECT_TRUE(m->run_until([&] { return m->state() == MachineState::faulted; }, 1000));
  expect_latched_then_recovers();
}

TEST_F(FaultMatrix, ALongStallIsAnOverrunFault) {
  start(with({}));
  m->run_to(kT);
  m->core->note_wake(true, 20);  // 10 ms late
  m->cycle();
  EXPECT_EQ(m->tel().fault, FaultCause::overruns);
  EXPECT_EQ(m->tel().stop, StopCategory::controlled);
}

// The controller killed (no more SYNC, no more RPDOs): every emulated drive switches its
// output off by its own watchdog within sync_timeout_periods, and says so by EMCY.
TEST_F(FaultMatrix, ControllerKilledDrivesTimeOut) {
  start(with({}));
  m->run_to(kT);
  ASSERT_FALSE(all_outputs_off());
  const std::uint32_t n = m->rig->options().sync_timeout_periods;
  std::uint32_t off_after = 0;
  for (std::uint32_t i = 1; i <= n + 5 && !all_outputs_off(); ++i) {
    m->master_asleep(1);
    off_after = i;
  }
  EXPECT_TRUE(all_outputs_off());
  EXPECT_LE(off_after, n + 1) << "periods until the last output went off";
  EXPECT_GE(off_after, n - 1) << "not before the watchdog's time";
  for (std::size_t j = 0; j < m->rig->drive_count(); ++j) EXPECT_NE(m->rig->drive(j).last_emcy_code(), 0) << j;
}

// Drives that came up once and are disabled by their watchdog: a fault when the master comes
// back, which enable resets (the restart of a killed pkmd is a new master: start-up again).
TEST_F(FaultMatrix, TheFaultedDrivesAreSeenAndResetAfterwards) {
  start(with({}));
  m->run_to(kT);
  m->master_asleep(40);
  const Watch w = run(200);
  EXPECT_EQ(w.cause, FaultCause::drive);
  EXPECT_EQ(w.stop, StopCategory::immediate);
  expect_latched_then_recovers();
}

}  // namespace
}  // namespace pkmd
