// SPDX-License-Identifier: Apache-2.0
// pkmd's RT loop, the real one (rt_loop with its timer, the motion core, the master, the
// in-process plant), run for more than 10,000 cycles on its own thread while the test plays
// the supervisor: after start-up the RT thread allocates nothing and takes no lock.
#include "pkmd/daemon/rt_side.hpp"

#include <gtest/gtest.h>

#include <thread>

#include "alloc_counter.hpp"
#include "fake_drive_bus.hpp"
#include "lock_counter.hpp"
#include "pkmd/drivers/transport.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"

using namespace pkmd;

namespace {

// A clock whose sleep returns at once: the loop's code, its timer included, without waiting
// for 10,000 x 500 us of wall time (the machine time is lockstep anyway).
class InstantClock final {
 public:
  std::int64_t now_ns() const noexcept { return t_; }
  int sleep_until_ns(std::int64_t t) noexcept {
    if (t > t_) t_ = t;
    return 0;
  }

 private:
  std::int64_t t_ = 0;
};

// The RT side as pkmd builds it on the default config: loopback buses with the in-process
// plant, the motion core (`co`'s supervision, the config's period), statistics, the master
// started. Returns open_rt_buses' error ("" on success).
std::string build_rt_side(daemon::RtSide& s, core::CoreOptions co = {}) {
  s.cfg = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  s.model = make_model(s.cfg.base.machine);
  std::string info;
  if (std::string err = daemon::open_rt_buses(s, info); !err.empty()) return err;
  co.period = 1.0 / s.cfg.base.control.rate_hz;
  s.core = std::make_unique<core::MotionCore>(*s.drive_bus, s.model, s.cfg.controller, co);
  s.stats = std::make_unique<rt::TimingStats>(500'000);
  s.bus_owner->start(0);
  return {};
}

}  // namespace

TEST(RtLoop, TenThousandCyclesWithoutAllocationOrLock) {
  daemon::RtSide s;
  ASSERT_EQ(build_rt_side(s), "");

  // Start-up (SDO, NMT, enabling) may allocate nothing either, but the claim is about the
  // cyclic phase: counted from cycle 2000 on, through a whole benchmark motion.
  std::atomic<std::uint64_t> allocations{~0ull}, locks{~0ull};
  std::atomic<bool> counting{false};
  std::thread rt([&] {
    InstantClock clock;
    s.max_cycles = 2000;
    daemon::rt_loop(s, clock);  // start-up and enabling
    test::AllocationScope a;
    test::LockScope l;
    counting = true;
    s.max_cycles = 11000;
    daemon::rt_loop(s, clock);
    allocations = a.count();
    locks = l.count();
  });
  // The supervisor's part: enable at once; when enabled, start the benchmark; drain rings.
  core::Command c;
  c.kind = core::Command::Kind::enable;
  ASSERT_TRUE(s.commands.try_push(c));
  std::unique_ptr<Sequence> motion;
  core::Telemetry t;
  bool started = false;
  std::uint64_t moving_cycles = 0;
  while (allocations.load() == ~0ull) {
    while (s.telemetry.try_pop(t)) {
      if (t.state == core::MachineState::moving) ++moving_cycles;
      if (!started && counting && t.state == core::MachineState::holding) {
        auto m = make_benchmark_motion(s.model, Pose(core::as_vec(t.pose)), s.cfg.benchmark);
        ASSERT_TRUE(m);
        motion = std::make_unique<Sequence>(std::move(*m));
        c.kind = core::Command::Kind::motion;
        c.trajectory = motion.get();
        ASSERT_TRUE(s.commands.try_push(c));
        started = true;
      }
    }
    core::Event e;
    while (s.events.try_pop(e)) {}
    const Trajectory* done;
    while (s.retired.try_pop(done)) {}
    std::this_thread::yield();
  }
  rt.join();
  EXPECT_EQ(allocations.load(), 0u);
  if (test::counts_locks()) {  // (not countable under ASan)
    EXPECT_EQ(locks.load(), 0u);
  }
  EXPECT_GT(moving_cycles, 3000u);  // the counted window covered the motion
  EXPECT_GE(s.cycles.load(), 13000u);
  EXPECT_NE(s.core->state(), core::MachineState::faulted) << to_string(s.core->telemetry().fault);
}

// The loop's cycle hands each wake-up to the core's overrun supervision where the drives run
// on wall time (supervise_overruns), and not with the in-process lockstep plant, whose
// machine time is the cycle count (open_rt_buses turns it off there).
TEST(RtLoop, OverrunsReachTheCoreOnlyWhereSupervised) {
  for (bool supervised : {false, true}) {
    SCOPED_TRACE(supervised ? "supervised" : "lockstep default");
    daemon::RtSide s;
    ASSERT_EQ(build_rt_side(s, load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml").supervision.core), "");
    EXPECT_FALSE(s.supervise_overruns) << "lockstep plant: overruns are counted, not a fault";
    s.supervise_overruns = supervised;
    InstantClock clock;
    core::Command c;
    c.kind = core::Command::Kind::enable;
    ASSERT_TRUE(s.commands.try_push(c));
    std::int64_t t = 0;
    rt::CycleTick tick;
    for (int k = 0; k < 4000 && s.core->state() != core::MachineState::holding; ++k, t += 500'000) {
      tick.scheduled_ns = t;
      daemon::rt_cycle(s, clock, tick, t);
    }
    ASSERT_EQ(s.core->state(), core::MachineState::holding);
    tick.overrun = true;  // every cycle from now on ran past the next slot
    const std::uint32_t n = s.cfg.supervision.core.max_overruns_in_a_row;
    for (std::uint32_t k = 0; k <= n + 1; ++k, t += 500'000) {
      tick.scheduled_ns = t;
      daemon::rt_cycle(s, clock, tick, t);
    }
    if (supervised) {
      EXPECT_EQ(s.core->telemetry().fault, core::FaultCause::overruns);
      EXPECT_EQ(s.core->state(), core::MachineState::faulted) << "at rest already: disabled at once";
    } else {
      EXPECT_EQ(s.core->telemetry().fault, core::FaultCause::none);
      EXPECT_EQ(s.core->telemetry().overruns_in_a_row, 0u);
    }
  }
}

// A bus configured `fd: true` is opened FD, for the master and the in-process drives alike:
// before, the daemon opened every bus classical, and every PDO longer than 8 bytes was
// refused by the transport each cycle (counted, never a fault) until a watchdog tripped.
TEST(RtLoop, AnFdBusIsOpenedFd) {
  daemon::RtSide s;
  s.cfg = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  for (auto& b : s.cfg.can.buses) b.fd = true;
  s.model = make_model(s.cfg.base.machine);
  std::string info;
  ASSERT_EQ(daemon::open_rt_buses(s, info), "");
  // The master's transport of every bus, then the in-process drives' one each.
  const auto ports = s.bus_owner->transports();
  ASSERT_EQ(ports.size(), s.cfg.can.buses.size() + s.cfg.can.drives.size());
  for (const auto* p : ports) EXPECT_TRUE(p->fd_enabled());
}

// The command queue full (64 mode requests the RT thread has not taken yet): a disable is
// still carried out, by the urgent bit the cycle reads after the queue. Before, the
// supervisor replied "disabling" and the disable was dropped.
TEST(RtLoop, ADisableIsNeverLostToAFullCommandQueue) {
  daemon::RtSide s;
  ASSERT_EQ(build_rt_side(s), "");
  InstantClock clock;
  core::Command c;
  c.kind = core::Command::Kind::enable;
  ASSERT_TRUE(s.sendFromSupervisor(c));
  for (int k = 0; k < 40 && s.core->state() != core::MachineState::holding; ++k) {
    s.max_cycles = s.cycles.load() + 100;
    daemon::rt_loop(s, clock);
  }
  ASSERT_EQ(s.core->state(), core::MachineState::holding);
  c.kind = core::Command::Kind::mode;
  c.mode = ControlMode::decoupled;
  int queued = 0;
  while (s.sendFromSupervisor(c)) ++queued;
  EXPECT_GE(queued, 63);
  s.sendAlwaysFromSupervisor(core::Command::Kind::disable);
  s.max_cycles = s.cycles.load() + 200;
  daemon::rt_loop(s, clock);
  EXPECT_EQ(s.core->state(), core::MachineState::disabled);
}

// Each sample counts the commands taken from the queue up to its cycle (what the supervisor
// compares with the commands it sent, to judge a request against the state they leave);
// a disable left as an urgent bit was never counted as sent, and is not counted here.
TEST(RtLoop, EachSampleCountsTheCommandsTakenFromTheQueue) {
  daemon::RtSide s;
  ASSERT_EQ(build_rt_side(s), "");
  InstantClock clock;
  core::Command c;
  c.kind = core::Command::Kind::mode;
  c.mode = ControlMode::pid;
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(s.sendFromSupervisor(c));
  s.max_cycles = 2;
  daemon::rt_loop(s, clock);
  core::Telemetry t;
  std::vector<std::uint64_t> taken;
  while (s.telemetry.try_pop(t)) taken.push_back(t.commands_taken);
  EXPECT_EQ(taken, (std::vector<std::uint64_t>{3, 3}));
  int queued = 0;
  while (s.sendFromSupervisor(c)) ++queued;
  EXPECT_FALSE(s.sendAlwaysFromSupervisor(core::Command::Kind::disable));  // an urgent bit
  s.max_cycles = s.cycles.load() + 1;
  daemon::rt_loop(s, clock);
  ASSERT_TRUE(s.telemetry.try_pop(t));
  EXPECT_EQ(t.commands_taken, 3u + static_cast<std::uint64_t>(queued));
}

namespace {

// A clock that moves on by `step_ns` [ns] each time it is read: the receive wait's loop
// sees time pass while it waits on the bus.
class SteppingClock final {
 public:
  explicit SteppingClock(std::int64_t step_ns) : step_(step_ns) {}
  std::int64_t now_ns() noexcept { return t_ += step_; }
  int sleep_until_ns(std::int64_t t) noexcept {
    if (t > t_) t_ = t;
    return 0;
  }

 private:
  std::int64_t step_, t_ = 0;
};

}  // namespace

// The RT cycle needs nothing of CANopen: on an ideal drive bus of the test's own (no bus
// owner, no plant, wall time), it takes the enable to holding; a drive whose position does
// not come in has the cycle sleep on that bus (wait_for_inputs) up to the receive deadline,
// which is then counted as missed.
TEST(RtLoop, TheCycleRunsOnADriveBusThatIsNotCanopen) {
  daemon::RtSide s;
  s.cfg = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  s.model = make_model(s.cfg.base.machine);
  auto owned = std::make_unique<test::FakeBus>();
  test::FakeBus& bus = *owned;
  s.drive_bus = std::move(owned);
  IkData<double> ik;
  inverse_kinematics(s.model, s.cfg.base.machine.home_pose, ik);
  bus.set_positions(ik.q, s.cfg.base.machine.drives.encoder_resolution);
  core::CoreOptions co;
  co.period = 1.0 / s.cfg.base.control.rate_hz;
  s.core = std::make_unique<core::MotionCore>(*s.drive_bus, s.model, s.cfg.controller, co);
  s.stats = std::make_unique<rt::TimingStats>(500'000);
  ASSERT_FALSE(s.lockstep);

  core::Command c;
  c.kind = core::Command::Kind::enable;
  ASSERT_TRUE(s.sendFromSupervisor(c));
  InstantClock clock;
  s.max_cycles = 50;
  daemon::rt_loop(s, clock);
  EXPECT_EQ(bus.enable_requests, 1);
  EXPECT_EQ(s.core->state(), core::MachineState::holding) << to_string(s.core->telemetry().fault);
  EXPECT_EQ(bus.waits, 0) << "every input in at the first read: no wait";
  core::Telemetry t;
  std::uint64_t samples = 0;
  while (s.telemetry.try_pop(t)) ++samples;
  EXPECT_EQ(samples, 50u);
  EXPECT_EQ(t.commands_taken, 1u);

  bus.drop[2] = true;
  SteppingClock stepping(10'000);
  rt::CycleTick tick;
  tick.scheduled_ns = stepping.now_ns();
  daemon::rt_cycle(s, stepping, tick, tick.scheduled_ns);
  // 300 us of receive window read every 10 us: a wait for each read that came back short.
  EXPECT_GE(bus.waits, 10);
  EXPECT_LE(bus.waits, 31);
  EXPECT_EQ(s.stats->snapshotFromNonRT().receive_deadline_misses, 1u);
}

// The drives' status reaches the supervisor through the bus owner's seqlock, published from
// the first cycle on every diagnostics_every_cycles (20: 10 ms), with the cycle and its
// machine time: the drives' start-up and then their enable show in it.
TEST(RtLoop, TheDrivesStatusIsPublishedEveryTwentyCycles) {
  daemon::RtSide s;
  ASSERT_EQ(build_rt_side(s), "");
  ASSERT_EQ(s.diagnostics_every_cycles, 20u);
  EXPECT_EQ(s.bus_owner->drive_diagnostics().publications, 0u);
  InstantClock clock;
  rt::CycleTick tick;
  std::int64_t t = 0;
  std::uint64_t k = 0;
  auto cycle = [&] {
    tick.scheduled_ns = t;
    daemon::rt_cycle(s, clock, tick, t);
    t += 500'000;
    ++k;
  };
  cycle();
  daemon::DriveDiagnosticsSnapshot d = s.bus_owner->drive_diagnostics();
  EXPECT_EQ(d.publications, 1u);
  EXPECT_EQ(d.cycle, 0u);
  EXPECT_EQ(d.time_ns, 0);
  EXPECT_EQ(d.phase, canopen::MasterPhase::starting);
  ASSERT_EQ(d.count, s.cfg.can.drives.size());
  for (int i = 0; i < 45; ++i) cycle();  // cycles 1..45: published at 20 and 40
  d = s.bus_owner->drive_diagnostics();
  EXPECT_EQ(d.publications, 3u);
  EXPECT_EQ(d.cycle, 40u);
  EXPECT_EQ(d.time_ns, 40 * 500'000);
  // Up (NMT operational), then enabled.
  while (k < 8000 && s.core->telemetry().bus_phase != core::BusPhase::operational) cycle();
  ASSERT_EQ(s.core->telemetry().bus_phase, core::BusPhase::operational);
  core::Command c;
  c.kind = core::Command::Kind::enable;
  ASSERT_TRUE(s.sendFromSupervisor(c));
  while (k < 16000 && s.core->state() != core::MachineState::holding) cycle();
  ASSERT_EQ(s.core->state(), core::MachineState::holding);
  for (int i = 0; i < 20; ++i) cycle();  // one more publication
  d = s.bus_owner->drive_diagnostics();
  EXPECT_EQ(d.publications, (k + 19) / 20);
  EXPECT_EQ(d.cycle % 20, 0u);
  EXPECT_GT(d.cycle + 20, k - 1);
  EXPECT_EQ(d.phase, canopen::MasterPhase::operational);
  for (std::size_t j = 0; j < d.count; ++j) {
    SCOPED_TRACE(j);
    const canopen::DriveStatus& st = d.drives[j];
    EXPECT_EQ(st.node_id, s.cfg.can.drives[j].node_id);
    EXPECT_EQ(st.state, canopen::Cia402State::operation_enabled);
    EXPECT_EQ(st.nmt, canopen::NmtState::operational);
    EXPECT_EQ(st.heartbeat, canopen::HeartbeatStatus::alive);
    EXPECT_EQ(st.vendor_id, s.cfg.can.drives[j].identity.vendor_id);
  }
  // 0: never published again.
  s.diagnostics_every_cycles = 0;
  const std::uint64_t before = d.publications;
  for (int i = 0; i < 40; ++i) cycle();
  EXPECT_EQ(s.bus_owner->drive_diagnostics().publications, before);
}
