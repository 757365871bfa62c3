// SPDX-License-Identifier: Apache-2.0
// The motion core over a fake drive bus, without any CANopen code: the seam core::DriveBus is
// all the cycle needs. The fake's drives follow the enable/disable requests after a fixed
// number of writes and report the positions the test gives them; the machine behind them is
// ideal (a drive is where the core last asked it to be). The expectations come from the
// core's documented rules (motion_core.hpp, CoreOptions) and from the test's own kinematics,
// not from the core's output.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "fake_drive_bus.hpp"
#include "pkmd/core/drive_bus.hpp"
#include "pkmd/core/motion_core.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/model/config.hpp"

using namespace pkmd;
using core::BusPhase;
using core::DriveState;
using core::FaultCause;
using core::LinkState;
using core::MachineState;
using core::StopCategory;

namespace {

constexpr std::size_t kDrives = test::FakeBus::kDrives;
using test::FakeBus;

// A vertical move of `height` [m] from `from` in `duration` [s], with the cosine profile
// z = z0 + h (1 - cos(pi t / D)) / 2 (at rest at both ends).
class VerticalMove final : public Trajectory {
 public:
  VerticalMove(const Model& m, const Pose& from, double height, double duration)
      : model_(m), from_(from), h_(height), d_(duration) {}
  double duration() const override { return d_; }
  void sample(double t, TrajectorySample& out) const noexcept override {
    const double s = std::numbers::pi * std::clamp(t, 0.0, d_) / d_;
    const bool inside = t > 0 && t < d_;
    Pose p = from_;
    Vec6 rate = Vec6::Zero(), accel = Vec6::Zero();
    p(2) += h_ * 0.5 * (1 - std::cos(s));
    if (inside) {
      rate(2) = h_ * 0.5 * std::numbers::pi / d_ * std::sin(s);
      accel(2) = h_ * 0.5 * (std::numbers::pi / d_) * (std::numbers::pi / d_) * std::cos(s);
    }
    set_from_pose_rates(model_, p, rate, accel, out);
  }
  Pose end() const {
    Pose p = from_;
    p(2) += h_;
    return p;
  }

 private:
  Model model_;
  Pose from_;
  double h_, d_;
};

struct Rig {
  Config cfg = load_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  Model model = make_model(cfg.machine);
  core::CoreOptions options = make_options();
  FakeBus bus;
  core::MotionCore core;
  std::int64_t now = 0;
  std::int64_t period_ns = 0;
  std::vector<core::Event> events;  // of every cycle since the last clear

  Rig() : core(bus, model, make_controller(cfg.machine), options) {
    period_ns = std::llround(options.period * 1e9);
    bus.set_positions(strut_lengths(cfg.machine.home_pose), resolution());
  }
  core::CoreOptions make_options() const {
    core::CoreOptions o;
    o.period = 1.0 / cfg.control.rate_hz;
    return o;
  }
  static ControllerConfig make_controller(const pkmd::Machine& m) {
    ControllerConfig c;
    c.gains.decoupled = {2500.0, 0.0, 100.0};
    c.limits.current = m.drives.current_limit;
    return c;
  }
  double resolution() const { return cfg.machine.drives.encoder_resolution; }
  StrutVec strut_lengths(const Pose& p) const {
    IkData<double> ik;
    inverse_kinematics(model, p, ik);
    return ik.q;
  }
  // One cycle; with `follow`, the ideal machine then stands where the core asked it to be
  // (its positions of the next cycle are this cycle's desired strut lengths).
  void cycle(bool follow = true) {
    core.begin(now);
    core.collect(now + 100'000);
    core.finish(now + 300'000);
    for (int i = 0; i < core.event_count(); ++i) events.push_back(core.event(i));
    core.clear_events();
    if (follow && core.telemetry().pose_measured) bus.set_positions(core::as_vec(core.telemetry().q_d), resolution());
    now += period_ns;
  }
  void cycles(int n) {
    for (int i = 0; i < n; ++i) cycle();
  }
  void command(core::Command::Kind k) {
    core::Command c;
    c.kind = k;
    core.handle(c);
  }
  bool enable() {
    command(core::Command::Kind::enable);
    for (int i = 0; i < 100 && core.state() != MachineState::holding; ++i) cycle();
    return core.state() == MachineState::holding;
  }
  void start(const Trajectory& t, std::uint32_t id) {
    core::Command c;
    c.kind = core::Command::Kind::motion;
    c.trajectory = &t;
    c.motion_id = id;
    core.handle(c);
  }
  const core::Telemetry& tel() const { return core.telemetry(); }
  int count(core::Event::Kind k) const {
    int n = 0;
    for (const auto& e : events) n += e.kind == k;
    return n;
  }
  const core::Event* last(core::Event::Kind k) const {
    for (auto it = events.rbegin(); it != events.rend(); ++it)
      if (it->kind == k) return &*it;
    return nullptr;
  }
};

bool all_zero(const std::array<double, kDrives>& a) {
  for (double x : a)
    if (x != 0.0) return false;
  return true;
}

}  // namespace

TEST(MotionCoreFakeBus, EnablesOnceTheDrivesAreEnabledAndHoldsTheMeasuredPose) {
  Rig m;
  m.cycles(5);
  EXPECT_EQ(m.core.state(), MachineState::disabled);
  EXPECT_EQ(m.bus.enable_requests, 0);
  EXPECT_TRUE(all_zero(m.bus.current));  // disabled: no torque
  EXPECT_EQ(m.tel().bus_phase, BusPhase::operational);

  m.command(core::Command::Kind::enable);
  EXPECT_EQ(m.core.state(), MachineState::enabling);
  EXPECT_EQ(m.bus.enable_requests, 1);
  // The fake's drives are enabled `delay` writes after the request: holding in that cycle.
  for (int i = 0; i < m.bus.delay; ++i) {
    EXPECT_EQ(m.core.state(), MachineState::enabling) << i;
    m.cycle();
  }
  m.cycle();
  EXPECT_EQ(m.core.state(), MachineState::holding);

  // At rest at the measured pose, home to within the encoder's rounding (half a count per
  // strut, i.e. under one count in q); the error is nil, and a
  // current holds the machine against gravity (the bumpless enable's and the holding one).
  const StrutVec q_home = m.strut_lengths(m.cfg.machine.home_pose);
  m.cycles(20);
  EXPECT_EQ(m.core.state(), MachineState::holding);
  const StrutVec q_d = core::as_vec(m.tel().q_d);
  EXPECT_LT((q_d - q_home).cwiseAbs().maxCoeff(), m.resolution());
  EXPECT_LT(core::as_vec(m.tel().error).cwiseAbs().maxCoeff(), 2 * m.resolution());
  double sum = 0;
  for (double a : m.bus.current) sum += a;
  EXPECT_GT(sum, 0.0) << "struts pushing up against gravity";
  EXPECT_EQ(m.tel().fresh_mask, 0x3F);
  EXPECT_EQ(m.tel().missing_positions, 0);
}

TEST(MotionCoreFakeBus, WaitsInEnablingWithoutPositionsThenTimesOutNamingTheSilentDrive) {
  Rig m;
  m.bus.drop[3] = true;
  m.command(core::Command::Kind::enable);
  const int timeout_cycles = static_cast<int>(std::lround(m.options.enable_timeout / m.options.period));
  for (int i = 0; i < timeout_cycles - 1; ++i) m.cycle();
  EXPECT_EQ(m.core.state(), MachineState::enabling);  // drives enabled, the controller not started
  EXPECT_TRUE(all_zero(m.bus.current));
  m.cycles(3);
  EXPECT_EQ(m.core.state(), MachineState::faulted);
  EXPECT_EQ(m.tel().fault, FaultCause::tpdo_missing);
  EXPECT_EQ(m.tel().fault_drive, 3);
}

TEST(MotionCoreFakeBus, MovesAlongThePathAndEndsAtItsEnd) {
  Rig m;
  ASSERT_TRUE(m.enable());
  const VerticalMove move(m.model, m.cfg.machine.home_pose, 0.02, 0.2);
  m.start(move, 42);
  EXPECT_EQ(m.core.state(), MachineState::moving);
  // Path time = machine time, one period per cycle: it ends in the cycle whose path time
  // reaches the duration (n, or n + 1 where the sum of periods falls short by rounding).
  const int n = static_cast<int>(std::lround(move.duration() / m.options.period));
  double max_q_d_error = 0;
  int k = 0;
  while (m.core.state() == MachineState::moving && k < n + 2) {
    m.cycle();
    ++k;
    if (m.core.state() != MachineState::moving) break;
    TrajectorySample s;
    move.sample(k * m.options.period, s);
    max_q_d_error = std::max(max_q_d_error, (core::as_vec(m.tel().q_d) - s.q).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(max_q_d_error, 1e-9);
  EXPECT_GE(k, n);
  EXPECT_LE(k, n + 1);
  EXPECT_EQ(m.core.state(), MachineState::holding);
  const core::Event* done = m.last(core::Event::Kind::motion_done);
  ASSERT_NE(done, nullptr);
  EXPECT_EQ(done->motion_id, 42u);
  EXPECT_EQ(done->end, core::MotionEnd::completed);
  EXPECT_EQ(m.core.take_retired(), &move);
  m.cycles(10);
  EXPECT_LT((core::as_vec(m.tel().q_d) - m.strut_lengths(move.end())).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(MotionCoreFakeBus, ExtrapolatesMissingPositionsUpToTheLimitThenFaults) {
  Rig m;
  ASSERT_TRUE(m.enable());
  const std::int32_t held = m.bus.in[2].position;
  m.bus.drop[2] = true;
  for (std::uint32_t i = 0; i < m.options.max_missing_positions; ++i) {
    m.cycle();
    EXPECT_EQ(m.core.state(), MachineState::holding) << i;
    EXPECT_EQ(m.tel().missing_positions, 1);
    EXPECT_EQ(m.tel().fresh_mask, 0b111011);
    // At rest the estimate is the last position (its rate was zero).
    EXPECT_NEAR(m.tel().q[2], held * m.resolution(), 1e-12);
  }
  m.cycle();  // one more than max_missing_positions in a row
  EXPECT_EQ(m.core.state(), MachineState::faulted);
  EXPECT_EQ(m.tel().fault, FaultCause::tpdo_missing);
  EXPECT_EQ(m.tel().fault_drive, 2);
  EXPECT_EQ(m.tel().stop, StopCategory::immediate);
  EXPECT_TRUE(all_zero(m.bus.current));
  EXPECT_EQ(m.bus.disable_requests, 1);
}

TEST(MotionCoreFakeBus, ADriveFaultIsAnImmediateStopAndEnableResetsIt) {
  Rig m;
  ASSERT_TRUE(m.enable());
  const VerticalMove move(m.model, m.cfg.machine.home_pose, 0.02, 0.2);
  m.start(move, 5);
  m.cycles(50);
  ASSERT_EQ(m.core.state(), MachineState::moving);
  m.bus.in[4].faulted = m.bus.in[4].fault_reported = true;
  m.bus.in[4].fault_code = 0x2310;
  m.bus.in[4].state = DriveState::fault;
  m.cycle();
  EXPECT_EQ(m.core.state(), MachineState::faulted);
  EXPECT_EQ(m.tel().fault, FaultCause::drive);
  EXPECT_EQ(m.tel().fault_drive, 4);
  EXPECT_EQ(m.tel().fault_drive_code, 0x2310);
  EXPECT_EQ(m.tel().stop, StopCategory::immediate);
  EXPECT_TRUE(all_zero(m.bus.current));  // torque off in the cycle it was seen
  const core::Event* done = m.last(core::Event::Kind::motion_done);
  ASSERT_NE(done, nullptr);
  EXPECT_EQ(done->end, core::MotionEnd::faulted);

  // Enable: the faulted drive is reset (only it), the fault cleared, the machine holds again.
  ASSERT_TRUE(m.enable());
  EXPECT_EQ(m.bus.resets[4], 1);
  EXPECT_EQ(m.bus.resets[0] + m.bus.resets[1] + m.bus.resets[2] + m.bus.resets[3] + m.bus.resets[5], 0);
  EXPECT_EQ(m.tel().fault, FaultCause::none);
  EXPECT_EQ(m.tel().fault_drive_code, 0);
}

TEST(MotionCoreFakeBus, ADriveThatDropsOutWithoutAFaultStopsTheMachine) {
  Rig m;
  ASSERT_TRUE(m.enable());
  m.bus.in[1].state = DriveState::disabled;  // safe torque off at the drive
  m.cycle();
  EXPECT_EQ(m.core.state(), MachineState::faulted);
  EXPECT_EQ(m.tel().fault, FaultCause::drive_dropped);
  EXPECT_EQ(m.tel().fault_drive, 1);
}

TEST(MotionCoreFakeBus, ABusFailureIsAnImmediateStop) {
  Rig m;
  ASSERT_TRUE(m.enable());
  m.bus.bus_phase = BusPhase::failed;
  m.cycle();
  EXPECT_EQ(m.core.state(), MachineState::faulted);
  EXPECT_EQ(m.tel().fault, FaultCause::bus);
  EXPECT_EQ(m.tel().fault_bus, -1);
  EXPECT_EQ(m.tel().stop, StopCategory::immediate);
  EXPECT_EQ(m.tel().bus_phase, BusPhase::failed);
}

TEST(MotionCoreFakeBus, ALinkDownNamesItsBusAndADegradedOneIsOnlyReported) {
  Rig m;
  ASSERT_TRUE(m.enable());
  m.events.clear();
  m.bus.links[1].state = LinkState::degraded;
  m.cycle();
  EXPECT_EQ(m.core.state(), MachineState::holding);
  EXPECT_EQ(m.tel().bus_degraded_mask, 0b10);
  const core::Event* e = m.last(core::Event::Kind::bus_state);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->bus, 1);
  EXPECT_EQ(e->bus_state, LinkState::degraded);
  m.cycles(10);
  EXPECT_EQ(m.count(core::Event::Kind::bus_state), 1);  // once on entering, not every cycle

  m.bus.links[1].state = LinkState::down;
  m.cycle();
  EXPECT_EQ(m.core.state(), MachineState::faulted);
  EXPECT_EQ(m.tel().fault, FaultCause::bus);
  EXPECT_EQ(m.tel().fault_bus, 1);
  EXPECT_EQ(m.tel().stop, StopCategory::immediate);
}

TEST(MotionCoreFakeBus, AStopBringsTheMotionToRestOnItsPathInTheStopTime) {
  Rig m;
  ASSERT_TRUE(m.enable());
  const VerticalMove move(m.model, m.cfg.machine.home_pose, 0.02, 0.4);
  m.start(move, 9);
  m.cycles(100);
  const double tau0 = m.tel().motion_t;
  m.command(core::Command::Kind::stop);
  EXPECT_EQ(m.core.state(), MachineState::stopping);
  // The rate ramps (1 + cos(pi s / t_stop)) / 2 from 1 to 0: at rest after t_stop, having
  // covered t_stop / 2 of path time.
  const int n = static_cast<int>(std::lround(m.options.stop_time / m.options.period));
  double tau_last = tau0;
  int k = 0;
  while (m.core.state() == MachineState::stopping && k < n + 2) {
    m.cycle();
    ++k;
    if (m.core.state() == MachineState::stopping) tau_last = m.tel().motion_t;
  }
  EXPECT_GE(k, n);
  EXPECT_LE(k, n + 1);
  EXPECT_NEAR(tau_last - tau0, 0.5 * m.options.stop_time, 2 * m.options.period);
  EXPECT_EQ(m.core.state(), MachineState::holding);
  const core::Event* done = m.last(core::Event::Kind::motion_done);
  ASSERT_NE(done, nullptr);
  EXPECT_EQ(done->end, core::MotionEnd::stopped);
  EXPECT_EQ(m.bus.disable_requests, 0);  // a stop keeps the torque on
  // At rest where the path was at tau0 + t_stop / 2: the test's own IK of that pose.
  TrajectorySample at;
  move.sample(tau0 + 0.5 * m.options.stop_time, at);
  EXPECT_LT((core::as_vec(m.tel().q_d) - at.q).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(MotionCoreFakeBus, AControlledFaultBrakesOnThePathBeforeTorqueOff) {
  Rig m;
  ASSERT_TRUE(m.enable());
  const VerticalMove move(m.model, m.cfg.machine.home_pose, 0.02, 0.4);
  m.start(move, 11);
  m.cycles(100);
  // Overruns are a controlled stop (category 1): one more in a row than allowed.
  for (std::uint32_t i = 0; i <= m.options.max_overruns_in_a_row; ++i) m.core.note_wake(true, 0);
  EXPECT_EQ(m.core.state(), MachineState::stopping);
  EXPECT_EQ(m.tel().stop, StopCategory::controlled);
  EXPECT_EQ(m.bus.disable_requests, 0);  // still braking under torque
  const int n = static_cast<int>(std::lround(m.options.stop_time / m.options.period));
  int k = 0;
  bool pending_while_braking = true;
  while (m.core.state() == MachineState::stopping && k < n + 2) {
    m.cycle();
    ++k;
    if (m.core.state() == MachineState::stopping)
      pending_while_braking = pending_while_braking && m.tel().fault_stop_pending;
  }
  EXPECT_TRUE(pending_while_braking);
  EXPECT_GE(k, n);
  EXPECT_LE(k, n + 1);
  EXPECT_EQ(m.core.state(), MachineState::faulted);
  EXPECT_EQ(m.tel().fault, FaultCause::overruns);
  EXPECT_EQ(m.bus.disable_requests, 1);
  EXPECT_TRUE(all_zero(m.bus.current));
  const core::Event* done = m.last(core::Event::Kind::motion_done);
  ASSERT_NE(done, nullptr);
  EXPECT_EQ(done->end, core::MotionEnd::faulted);
}

TEST(MotionCoreFakeBus, DisableTurnsTheTorqueOffAndWaitsForTheDrives) {
  Rig m;
  ASSERT_TRUE(m.enable());
  m.command(core::Command::Kind::disable);
  EXPECT_EQ(m.core.state(), MachineState::disabling);
  EXPECT_EQ(m.bus.disable_requests, 1);
  m.cycle();
  EXPECT_TRUE(all_zero(m.bus.current));
  for (int i = 0; i < m.bus.delay; ++i) m.cycle();
  EXPECT_EQ(m.core.state(), MachineState::disabled);
}

namespace {
double current_sum(const Rig& m) {
  double s = 0;
  for (double a : m.bus.current) s += a;
  return s;
}
}  // namespace

// New bodies (an identified overlay, at reload) come with the gains: the core copies the model
// when it takes the command (the supervisor may free it at once), applies it at standstill, and
// its feedforward then carries the new weight.
TEST(MotionCoreFakeBus, ANewModelSentWithTheGainsIsCopiedAndAppliedAtStandstill) {
  Rig m;
  ASSERT_TRUE(m.enable());
  m.cycles(20);
  const double before = current_sum(m);
  auto heavier = std::make_unique<Model>([&] {
    Machine h = m.cfg.machine;
    h.platform.mass += 5.0;  // [kg]
    return make_model(h);
  }());
  core::Command c;
  c.kind = core::Command::Kind::gains;
  c.gains = Rig::make_controller(m.cfg.machine).gains;
  c.model = heavier.get();
  m.core.handle(c);
  heavier.reset();  // the core has its copy
  m.events.clear();
  m.cycles(20);
  EXPECT_EQ(m.count(core::Event::Kind::gains_applied), 1);
  // 5 kg more on six struts standing about 63 deg from the horizontal: 49 N more of their
  // vertical sum, about 0.55 A more over the six at 100 N/A.
  const double added = current_sum(m) - before;
  EXPECT_GT(added, 0.45);
  EXPECT_LT(added, 0.75);
}

TEST(MotionCoreFakeBus, AMotionSentRightAfterNewGainsRunsOnThem) {
  Rig m;
  ASSERT_TRUE(m.enable());
  m.cycles(5);
  Machine h = m.cfg.machine;
  h.platform.mass += 5.0;
  const Model heavier = make_model(h);
  core::Command c;
  c.kind = core::Command::Kind::gains;
  c.gains = Rig::make_controller(m.cfg.machine).gains;
  c.model = &heavier;
  m.events.clear();
  m.core.handle(c);
  const VerticalMove move(m.model, m.cfg.machine.home_pose, 0.02, 0.2);
  m.start(move, 7);  // in the same cycle: before the core saw a standstill with them pending
  EXPECT_EQ(m.core.state(), MachineState::moving);
  m.cycle();
  // Without applying them first they would wait for the end of the motion.
  EXPECT_EQ(m.count(core::Event::Kind::gains_applied), 1) << "applied before the motion started";
  EXPECT_EQ(m.core.state(), MachineState::moving);
}
