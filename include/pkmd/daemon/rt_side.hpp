// SPDX-License-Identifier: Apache-2.0
#pragma once
// What pkmd's RT thread owns, and its loop. The supervisor builds an RtSide, opens the bus
// (open_rt_buses), creates the motion core and the timing statistics, starts the bus, then
// hands the whole object to the RT thread; from then on it touches it only through the rings
// and atomics marked "supervisor side" below. The bus is seen only as the core's
// core::DriveBus and its BusOwner (bus_setup.hpp): the loop runs on any drive bus.
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>

#include "pkmd/core/drive_bus.hpp"
#include "pkmd/core/motion_core.hpp"
#include "pkmd/daemon/bus_setup.hpp"
#include "pkmd/rt/cyclic_timer.hpp"
#include "pkmd/rt/spsc_ring.hpp"
#include "pkmd/rt/timing_stats.hpp"
#include "pkmd/system/system_config.hpp"

namespace pkmd::daemon {

struct RtSide {
  SystemConfig cfg;
  Model model;
  // What keeps the bus running (transports, the bus's master, the in-process plant); may be
  // null where a test hands the core a drive bus of its own. Supervisor side, while the RT
  // thread runs: drive_diagnostics() only (the RT thread publishes it).
  std::unique_ptr<BusOwner> bus_owner;
  std::unique_ptr<core::DriveBus> drive_bus;  // the core's bus, built on *bus_owner (open_rt_buses)
  std::unique_ptr<core::MotionCore> core;
  bool lockstep = false;      // machine time = cycle index x period (in-process plant)
  LockstepTimeline timeline;  // when each side acts in a lockstep cycle (open_rt_buses)
  // Overruns are a fault only where the drives run on wall time: with the in-process
  // lockstep plant the machine's time is the cycle count, whatever the host's latency.
  // open_rt_buses sets it to !lockstep; tests may set it.
  bool supervise_overruns = true;
  double receive_deadline_ns = 300e3;  // TPDO window after SYNC [ns] (real buses)
  // The drives' field-bus status is published for the supervisor (BusOwner::drive_diagnostics)
  // every this many cycles, from the first on; 0: never.
  std::uint64_t diagnostics_every_cycles = kDiagnosticsEveryCycles;

  // Supervisor side: push commands, pop the rest; the RT thread does the opposite.
  rt::SpscRing<core::Command> commands{64};
  rt::SpscRing<core::Telemetry> telemetry{8192};  // 4 s at 2 kHz
  rt::SpscRing<core::Event> events{256};
  rt::SpscRing<const Trajectory*> retired{64};
  std::unique_ptr<rt::TimingStats> stats;           // snapshotFromNonRT() from the supervisor
  std::atomic<std::uint64_t> cycles{0};             // RT loop progress (the watchdog reads it)
  std::atomic<std::uint64_t> telemetry_dropped{0};  // samples the full ring refused (the supervisor stalled)
  std::atomic<bool> stop{false};                    // set by the supervisor to end the loop
  // Stop and disable are never lost to a full command queue: the supervisor then sets these
  // bits (kUrgentStop | kUrgentDisable), and the RT thread acts on them every cycle after
  // the queue, so at worst they win over a command queued in the same cycle.
  static constexpr std::uint8_t kUrgentStop = 1, kUrgentDisable = 2;
  std::atomic<std::uint8_t> urgent{0};
  std::uint64_t commands_taken = 0;  // RT side: popped from `commands` (Telemetry::commands_taken)

  // Supervisor side: false when the queue is full (nothing was sent).
  bool sendFromSupervisor(const core::Command& c) noexcept { return commands.try_push(c); }
  // Supervisor side: a stop or a disable (other kinds: as sendFromSupervisor), never lost.
  // True when it went through the queue, false when it was left as an urgent bit.
  bool sendAlwaysFromSupervisor(core::Command::Kind k) noexcept {
    core::Command c;
    c.kind = k;
    if (commands.try_push(c)) return true;
    if (k == core::Command::Kind::disable) urgent.fetch_or(kUrgentDisable, std::memory_order_acq_rel);
    if (k == core::Command::Kind::stop) urgent.fetch_or(kUrgentStop, std::memory_order_acq_rel);
    return false;
  }
  std::uint64_t max_cycles = 0;  // the loop ends by itself after this many; 0 = never
};

// The configured bus, opened (open_bus): bus_owner, drive_bus, and lockstep with the
// in-process plant. Returns an error message, or "" (and a line for the log in `info`).
std::string open_rt_buses(RtSide& s, std::string& info);

// One cycle, given its wake-up: commands, the bus's sync, the in-process plant, the drives'
// inputs until complete or the receive deadline, the controller, the outputs, telemetry,
// events, the drives' status every diagnostics_every_cycles, statistics. RT-safe.
template <class Clock>
void rt_cycle(RtSide& s, Clock& clock, const rt::CycleTick& tick, std::int64_t t_k) noexcept {
  s.stats->recordWakeFromRT(tick.latency_ns, tick.overrun, tick.missed);
  const std::int64_t begin_ns = clock.now_ns();
  core::Command cmd;
  while (s.commands.try_pop(cmd)) {
    s.core->handle(cmd);
    ++s.commands_taken;
  }
  if (const std::uint8_t u = s.urgent.exchange(0, std::memory_order_acq_rel); u != 0) {
    cmd = core::Command{};
    cmd.kind = (u & RtSide::kUrgentDisable) != 0 ? core::Command::Kind::disable : core::Command::Kind::stop;
    s.core->handle(cmd);
  }
  if (s.supervise_overruns) s.core->note_wake(tick.overrun, tick.missed);
  s.core->begin(t_k);
  if (s.bus_owner) s.bus_owner->step_plant(t_k + s.timeline.drives_answer_ns);
  bool complete = s.core->collect(s.lockstep ? t_k + s.timeline.collect_ns : clock.now_ns());
  // Wait for the inputs only once the drives send them (bus operational): during start-up
  // there are none, and spinning to the deadline would take 60 % of the CPU for nothing.
  const bool expect_tpdos = s.core->telemetry().bus_phase == core::BusPhase::operational;
  if (!s.lockstep && expect_tpdos) {
    const auto deadline = tick.scheduled_ns + static_cast<std::int64_t>(s.receive_deadline_ns);
    // Sleep on the bus until an input or the deadline rather than spin: the CPU stays free
    // for the rest of the controller (and, in an emulated guest, for the emulated drives).
    for (std::int64_t now = clock.now_ns(); !complete && now < deadline; now = clock.now_ns()) {
      (void)s.drive_bus->wait_for_inputs(deadline - now);  // -1 (cannot wait): read again at once
      complete = s.core->collect(clock.now_ns());
    }
  }
  if (!complete && expect_tpdos) s.stats->recordReceiveDeadlineMissFromRT();
  s.core->finish(s.lockstep ? t_k + s.timeline.finish_ns : clock.now_ns());
  if (s.bus_owner) s.bus_owner->step_plant(t_k + s.timeline.drives_apply_ns);
  // The drives' status as this cycle left it, for `pkmctl drives` (a seqlock copy).
  if (const std::uint64_t k = s.cycles.load(std::memory_order_relaxed);
      s.bus_owner && s.diagnostics_every_cycles != 0 && k % s.diagnostics_every_cycles == 0)
    s.bus_owner->publish_diagnostics(k, t_k);
  // Events before the cycle's sample: a supervisor that has read the sample of cycle k has
  // every event up to k to read (a motion's end is never seen after the sample without it).
  for (int i = 0; i < s.core->event_count(); ++i) s.events.try_push(s.core->event(i));
  s.core->clear_events();
  core::Telemetry sample = s.core->telemetry();
  sample.commands_taken = s.commands_taken;
  if (!s.telemetry.try_push(sample)) s.telemetry_dropped.fetch_add(1, std::memory_order_relaxed);
  while (const Trajectory* done = s.core->take_retired()) s.retired.try_push(done);
  s.stats->recordComputeFromRT(clock.now_ns() - begin_ns);
  s.stats->updateFromRT();
  s.cycles.fetch_add(1, std::memory_order_release);
}

// The loop: absolute-time wake-ups on the cyclic timer, one rt_cycle each, until stop (or
// max_cycles). Machine time: in lockstep every cycle is exactly one period whatever the
// host's wake-up latency; with real drives it is the clock time of the grid slot.
template <class Clock>
void rt_loop(RtSide& s, Clock& clock) noexcept {
  const auto period = static_cast<std::int64_t>(std::llround(1e9 / s.cfg.base.control.rate_hz));
  rt::CyclicTimer<Clock> timer(clock, period);
  timer.start();
  std::int64_t machine_t = 0;
  std::uint64_t n = 0;
  while (!s.stop.load(std::memory_order_acquire) && (s.max_cycles == 0 || n < s.max_cycles)) {
    const rt::CycleTick tick = timer.wait();
    rt_cycle(s, clock, tick, s.lockstep ? machine_t : tick.scheduled_ns);
    machine_t += period;
    ++n;
  }
}

}  // namespace pkmd::daemon
