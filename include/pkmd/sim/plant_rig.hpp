// SPDX-License-Identifier: Apache-2.0
#pragma once
// The test rig: six emulated CiA 402 drives (one per strut) wrapped around the plant, on the
// configured buses. The core of pkm-plant and of pkmd's embedded loopback default.
//
// Clock: lockstep on SYNC. Each SYNC the drives see latches the encoders at t_k (the truth
// q of the plant, quantised) and applies the current of the last RPDO; the plant then
// advances by one period with those currents. A command computed in cycle k thus acts from
// SYNC k+1, as with real synchronous drives, and a run is deterministic whatever the host's
// timing. The drives' own watchdogs run on the `now` they are stepped with: a master that
// falls silent is detected by them, whatever the plant does.
//
// Clock wall (RigClock::wall, pkm-plant --clock wall): the plant advances by the time the
// rig is stepped with, one period for every period elapsed since power-on, SYNC or not, with
// the currents the drives last applied (a drive without SYNC keeps its last current until its
// watchdog switches it off). The drives still latch and answer on SYNC. Not deterministic;
// for runs against a master on another process or machine that keeps its own time.
//
// Faults (fault_schedule.hpp): entries due by now - power_on are applied at the start of
// step(), in time order, before the drives see what arrived. Counted in RigCounters.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "pkmd/canopen/bus_config.hpp"
#include "pkmd/sim/emulated_drive.hpp"
#include "pkmd/drivers/transport.hpp"
#include "pkmd/drivers/loopback.hpp"
#include "pkmd/sim/plant.hpp"
#include "pkmd/sim/fault_schedule.hpp"

namespace pkmd::sim {

// Identifiers a drive's endpoint receives: NMT, SYNC, its RPDOs and its SDO requests.
std::vector<drivers::CanFilter> drive_receive_filters(const canopen::DriveConfig& d);

enum class RigClock : std::uint8_t {
  lockstep,  // the plant advances one period per SYNC (deterministic; the default)
  wall,      // the plant advances by the elapsed time of `now`, one period at a time
};
const char* to_string(RigClock c) noexcept;

struct RigOptions {
  double period = 5e-4;                     // control period = SYNC period [s]
  std::uint32_t sync_timeout_periods = 10;  // drives' watchdog [periods]
  std::uint16_t heartbeat_period_ms = 100;  // until the master writes 0x1017 [ms]
  bool holding_brake = true;                // clamp the platform while any drive's output is off
  RigClock clock = RigClock::lockstep;
  std::uint32_t max_catch_up_periods = 20;  // wall clock: periods integrated in one step at most
  FaultSchedule faults;                     // injected from power_on() on (see fault_schedule.hpp)
};

struct RigCounters {
  std::uint64_t syncs = 0;               // plant periods advanced
  std::uint64_t plant_faults = 0;        // advance() refusals (end stop, ...)
  std::uint64_t periods_skipped = 0;     // wall clock: periods not integrated (the rig was stepped too late)
  std::uint64_t faults_applied = 0;      // schedule entries applied
  std::uint64_t faults_unsupported = 0;  // entries that could not act (bus_off on a non-loopback bus,
                                         // a drive the rig does not have)
  std::array<std::uint64_t, kFaultKindCount> faults_by_kind{};  // applied, by FaultKind
};

// What the schedule has done to one drive so far.
struct AxisFaultState {
  sim::TxFaults tx;  // drop / delay / corrupt as scheduled (silence apart)
  bool silent = false;
  bool encoder_stuck = false;
  std::int32_t encoder_offset = 0;  // [counts] sum of the jumps
};

class PlantRig {
 public:
  // transports[j] is drive j's endpoint (not owned; outlives the rig). The plant starts at
  // the machine's home pose at rest with zero current.
  PlantRig(const Machine& nominal, const PlantConfig& plant, const canopen::BusLayout& layout,
           std::vector<drivers::Transport*> transports, const RigOptions& options = {});

  // Power the drives on (boot-up heartbeats). The fault schedule's clock starts here (again:
  // a second power_on() replays it; faults already applied stay).
  void power_on(std::int64_t now_ns) noexcept;

  // Apply the faults now due; let every drive process what arrived (SYNC, RPDOs, SDO, NMT)
  // at time now; lockstep: if a SYNC was among it, advance the plant one period; wall: advance
  // it by the periods elapsed. RT-safe: no allocation.
  void step(std::int64_t now_ns) noexcept;
  // The earliest time at which step() has work without a frame arriving: a drive's timer
  // (EmulatedDrive::next_due_ns), the next scheduled fault, and with the wall clock the next
  // period boundary (the plant integrates every period). A process may block on its sockets
  // until then (pkm-plant). INT64_MAX when nothing is due.
  std::int64_t next_due_ns() const noexcept;

  // The schedule, and how many of its entries (in order) have been applied.
  const FaultSchedule& faults() const noexcept { return options_.faults; }
  std::size_t faults_fired() const noexcept { return next_fault_; }
  const AxisFaultState& axis_faults(std::size_t j) const noexcept { return fault_state_[j]; }
  bool fault_block() const noexcept { return fault_block_; }
  // The loopback bus drive j is on (bus_off acts on it), or null for another transport.
  drivers::LoopbackBus* loopback_bus(std::size_t j) const noexcept { return buses_[j]; }
  const RigOptions& options() const noexcept { return options_; }
  std::int64_t power_on_ns() const noexcept { return power_on_ns_; }

  Plant& plant() noexcept { return plant_; }
  const Plant& plant() const noexcept { return plant_; }
  sim::EmulatedDrive& drive(std::size_t j) noexcept { return *drives_[j]; }
  std::size_t drive_count() const noexcept { return drives_.size(); }
  const RigCounters& counters() const noexcept { return counters_; }

 private:
  // The plant seen through one drive's power stage and encoder.
  struct Axis final : sim::DriveHardware {
    PlantRig* rig = nullptr;
    int index = 0;
    double amps = 0.0;  // [A] applied at the last SYNC
    bool enabled = false;
    std::int32_t position_counts() override;
    std::int32_t position_counts_at_age(std::int64_t sync_age_ns) override;
    std::int32_t counts_of(double q) const;  // q [m] -> encoder counts with the scheduled jumps
    void apply_current(double a, bool e) override {
      amps = a;
      enabled = e;
    }
  };

  void apply_due_faults(std::int64_t now_ns) noexcept;
  bool apply(const FaultEntry& e, std::int64_t now_ns) noexcept;  // false: could not act
  bool apply_to_drive(const FaultEntry& e, std::size_t j, std::int64_t now_ns) noexcept;
  void push_tx_faults(std::size_t j) noexcept;
  void advance_period() noexcept;

  RigOptions options_;
  std::int64_t period_ns_ = 500'000;
  std::int64_t power_on_ns_ = 0;
  std::int64_t advanced_to_ns_ = 0;  // wall clock: the plant's time on the `now` axis
  std::int64_t step_now_ns_ = 0;     // the `now` of the step() in progress
  std::size_t next_fault_ = 0;
  std::array<AxisFaultState, kNumStruts> fault_state_{};
  std::array<drivers::LoopbackBus*, kNumStruts> buses_{};
  bool fault_block_ = false;
  Plant plant_;
  std::array<Axis, kNumStruts> axes_{};
  std::vector<std::unique_ptr<sim::EmulatedDrive>> drives_;
  RigCounters counters_;
};

}  // namespace pkmd::sim
