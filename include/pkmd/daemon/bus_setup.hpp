// SPDX-License-Identifier: Apache-2.0
#pragma once
// The configured field bus, built: the one place of the daemon that knows which bus carries
// the drives (CANopen over SocketCAN or loopback) and, for loopback buses, the in-process
// plant. Everything else in the daemon sees the core's core::DriveBus, a BusOwner that keeps
// the bus running and a BusNames table for its messages; another field bus changes
// bus_setup.cpp only.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pkmd/core/drive_bus.hpp"
#include "pkmd/daemon/drive_diagnostics.hpp"
#include "pkmd/system/system_config.hpp"

namespace pkmd::drivers {
class Transport;
}

namespace pkmd::daemon {

// Drives and links by the names the person at the cabinet looks for, and the bus's own
// words for the daemon's log lines. Built off the RT path.
struct BusNames {
  std::vector<std::string> drives;  // drive j (0-based): its address on its link ("node 1 on can0")
  std::vector<std::string> links;   // link b (0-based): its configured name ("can0")
  std::string up;                   // every drive up and cyclic ("drives up over CANopen (NMT operational)")
  std::string startup;              // the drives' start-up, that failed ("CANopen start-up of the drives")
  // A link's new state, after "bus can0: ", by core::LinkState (ok first: back to health).
  std::array<std::string, 4> link_states;
  const std::string& link_state(core::LinkState s) const noexcept {
    const auto i = static_cast<std::size_t>(s);
    return link_states[i < link_states.size() ? i : static_cast<std::size_t>(core::LinkState::degraded)];
  }
};
BusNames describe_buses(const SystemConfig& cfg);

// Whether the configured bus carries the cyclic traffic at the control rate: "" if so, else
// the error for the log (the start-up refuses to run).
std::string check_bus_budget(const SystemConfig& cfg);

// One line per socketcan bus: its interface as the kernel describes it over rtnetlink
// ("can0: up, can, 1000000 bit/s (sample point 87.5 %), error-active, ...", drivers'
// can_netlink.hpp), prefixed "bus NAME: " where the config names the bus otherwise, or why it
// could not be read. Empty for loopback buses. Off the RT path: one netlink query per bus
// (for `pkmd --check` and the stats). open_bus refuses an interface whose bit rate is not
// the configured one, or that is down or bus-off.
std::vector<std::string> describe_can_interfaces(const SystemConfig& cfg);

// What keeps the drive bus running behind the core's DriveBus: its transports, the bus's own
// master and, for loopback buses, the in-process plant. Outlives the DriveBus built on it.
class BusOwner {
 public:
  virtual ~BusOwner() = default;
  // Off the RT path, once before the first cycle: power the plant on (if any) and begin
  // the drives' start-up at t0_ns [ns, machine time].
  virtual void start(std::int64_t t0_ns) noexcept = 0;
  // RT thread: the in-process plant acts at now_ns [ns, machine time] (lockstep offsets of
  // the cycle); nothing without a plant. RT-safe.
  virtual void step_plant(std::int64_t now_ns) noexcept = 0;
  // RT thread, every kDiagnosticsEveryCycles cycles (rt_cycle, after the cycle's outputs):
  // publish each drive's status as of `cycle` at now_ns [ns, machine time] for
  // drive_diagnostics(). RT-safe: a seqlock copy, no allocation, no lock.
  virtual void publish_diagnostics(std::uint64_t cycle, std::int64_t now_ns) noexcept = 0;
  // Any thread but the RT one, while it runs: the statuses last published (never torn;
  // publications 0 before the first).
  virtual DriveDiagnosticsSnapshot drive_diagnostics() const noexcept = 0;
  // Off the RT path, once the RT thread has ended: a sentence on why drive j (0-based)
  // failed start-up, or "" if it did not.
  virtual std::string startup_error(std::size_t j) const = 0;
  // Off the RT path: the plant's line for the shutdown log, or "" without a plant.
  virtual std::string plant_report() const = 0;
  // Off the RT path: every transport opened, the bus side's then the plant's drives' (tests).
  virtual std::vector<const drivers::Transport*> transports() const = 0;

 protected:
  BusOwner() = default;
  BusOwner(const BusOwner&) = default;
  BusOwner& operator=(const BusOwner&) = default;
};

// When machine time is the cycle count (lockstep with the in-process plant): when each side
// acts after the cycle's sync at t_k [ns after t_k].
struct LockstepTimeline {
  std::int64_t drives_answer_ns = 0;  // the plant's drives answer the sync
  std::int64_t collect_ns = 0;        // the core collects the inputs
  std::int64_t finish_ns = 0;         // the controller is done, the outputs out
  std::int64_t drives_apply_ns = 0;   // the plant's drives take the outputs
};

struct OpenedBus {
  std::unique_ptr<BusOwner> owner;
  std::unique_ptr<core::DriveBus> drive_bus;  // built on *owner
  // Machine time = cycle index x period (the in-process plant): overruns are then no fault.
  bool lockstep = false;
  LockstepTimeline timeline;  // with lockstep
  std::string info;           // a line for the log, or ""
  std::string error;          // why the bus could not be opened ("" on success: owner and drive_bus set)
};

// Opens the configured buses' transports and, when every bus is a loopback bus, the
// in-process plant (emulated drives around the plant, lockstep); builds the bus's master and
// the core's drive bus over it. A socketcan bus's interface is read over rtnetlink first and
// refused (error: "bus 'NAME' (SPEC): " and why) at another bit rate than the config's, not
// in FD mode when the bus is, down, or bus-off; info then lists the interfaces as
// describe_can_interfaces does.
OpenedBus open_bus(const SystemConfig& cfg);

}  // namespace pkmd::daemon
