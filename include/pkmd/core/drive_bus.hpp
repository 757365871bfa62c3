// SPDX-License-Identifier: Apache-2.0
#pragma once
// The motion core's view of the field bus that carries its drives: what one cycle reads from
// the drives and writes to them, the enable/disable requests, and the bus's start-up phase and
// link health, all in bus-neutral terms. CANopen is one implementation (canopen::
// CanopenDriveBus, over canopen::Master); another field bus, or an ideal bus for simulation,
// is another. Header-only and free of any bus's headers, so that the core links no bus.
//
// Cycle, from the RT thread (the motion core calls every function here):
//   begin_cycle(t_k)     the cycle's sync; every drive's input of this cycle becomes stale
//   read(now) ...        take what arrived: true once every drive's input of this cycle is in
//   input(j)             position, freshness, state, faults of drive j
//   set_current(j, A)    the controller's outputs
//   write(now)           the outputs out; the bus's own supervision and state machines step
// Between reads the caller may sleep on wait_for_inputs(timeout) instead of polling read().
// An implementation allocates nothing, throws nothing and takes no lock in any of these.
#include <cstddef>
#include <cstdint>

namespace pkmd::core {

// Start-up of the bus and its drives.
enum class BusPhase : std::uint8_t {
  idle,         // not started
  starting,     // the drives are being configured: no cyclic inputs yet
  operational,  // cyclic exchange running: inputs are expected every cycle
  failed,       // start-up failed, or the bus cannot run: no motion
};
constexpr const char* to_string(BusPhase p) noexcept {
  switch (p) {
    case BusPhase::idle: return "idle";
    case BusPhase::starting: return "starting";
    case BusPhase::operational: return "operational";
    case BusPhase::failed: return "failed";
  }
  return "unknown";
}

// A drive's power state as the bus reports it (CiA 402 names in brackets).
enum class DriveState : std::uint8_t {
  unknown,     // nothing reported yet
  disabled,    // no torque, not ready (not ready to switch on, switch on disabled)
  ready,       // no torque, power stage ready or on (ready to switch on, switched on)
  enabled,     // torque follows the commanded current (operation enabled)
  quick_stop,  // braking by itself, on a local stop (quick stop active)
  fault,       // fault reaction under way, or faulted (fault reaction active, fault)
};

// What the bus's own link says about its health (CAN controller states in brackets).
enum class LinkState : std::uint8_t {
  ok,        // (error-active)
  warning,   // errors counted, frames flow (error-warning)
  degraded,  // many errors, frames still flow but may be lost or repeated (error-passive)
  down,      // carries no frames (bus-off)
};

// One drive, as of the last read() (and the requests since).
struct DriveInput {
  std::int32_t position = 0;  // [counts] the last received (raw encoder counts; may wrap)
  bool fresh = false;         // position received in this cycle (since begin_cycle)
  // Cycles that ended (write) without a fresh position, in a row: this cycle's miss is not
  // in it before write() counts it.
  std::uint32_t missed_in_a_row = 0;
  DriveState state = DriveState::unknown;
  // Any condition that must stop motion: fault_reported, or a requested state transition the
  // drive did not follow in time. (Positions missing in a row are the caller's to judge.)
  bool faulted = false;
  // The drive itself, or its silence, says it faulted: fault state, contact lost, start-up
  // failed, a fault message latched, a reset of the drive while running. As against a drive
  // that merely did not follow a request (held off by safe torque off).
  bool fault_reported = false;
  bool silent = false;           // no sign of life from it: lost, or not heard since its fault reset
  std::uint16_t fault_code = 0;  // the drive's last fault code (CANopen: EMCY error code); 0: none
};

// One link (bus line) of the drive bus.
struct LinkHealth {
  LinkState state = LinkState::ok;
  std::uint64_t error_count = 0;  // errors the link has reported since it was opened
};

class DriveBus {
 public:
  virtual ~DriveBus() = default;

  // --- cycle (motion core, RT thread, in this order every period) ---
  virtual void begin_cycle(std::int64_t t_ns) noexcept = 0;  // the sync at t_k [ns]
  virtual bool read(std::int64_t now_ns) noexcept = 0;       // true once every input of this cycle is in
  virtual DriveInput input(std::size_t j) const noexcept = 0;
  virtual void set_current(std::size_t j, double amps) noexcept = 0;  // [A] for this cycle's write
  virtual void write(std::int64_t now_ns) noexcept = 0;
  // Block until some input may have arrived (read() has something to take) or timeout_ns
  // [ns] passed, bounded. Returns 1 (something arrived), 0 (timeout), -1 (the bus cannot
  // wait: the caller reads again at once) or -errno.
  virtual int wait_for_inputs(std::int64_t timeout_ns) noexcept = 0;

  // --- requests (motion core, between or inside cycles; carried out over the next writes) ---
  virtual void request_enable(std::int64_t now_ns) noexcept = 0;   // every drive to enabled
  virtual void request_disable(std::int64_t now_ns) noexcept = 0;  // every drive to disabled: torque off
  virtual void reset_fault(std::size_t j, std::int64_t now_ns) noexcept = 0;
  virtual bool all_reached() const noexcept = 0;  // every drive in the state last requested

  // --- state (motion core) ---
  virtual BusPhase phase() const noexcept = 0;
  virtual std::size_t drive_count() const noexcept = 0;
  virtual std::size_t link_count() const noexcept = 0;
  virtual LinkHealth link(std::size_t b) const noexcept = 0;

 protected:
  DriveBus() = default;
  DriveBus(const DriveBus&) = default;
  DriveBus& operator=(const DriveBus&) = default;
};

}  // namespace pkmd::core
