#pragma once
// An emulated CiA 402 drive: the slave side of the subset the master uses, one per strut, on
// any Transport (normally its own endpoint of a loopback bus, or its own socket on vcan).
// The pkm-plant process owns six of these and implements DriveHardware with the hexapod's
// dynamics; tests use a fake.
//
// What it does, as a real drive in cyclic synchronous torque mode would:
//  - NMT slave: boot-up heartbeat on power_on(), pre-operational, then operational on NMT start;
//    reset node / reset communication; PDOs only when operational.
//  - SDO server (expedited) for 0x1000, 0x1001, 0x1017, 0x1018:0..4, 0x6040, 0x6041,
//    0x6060 (accepts 0 and 10), 0x6061, 0x6064, 0x6075 and its current object; aborts with
//    the CiA 301 codes otherwise.
//  - heartbeat producer with period 0x1017 (written by the master at start-up).
//  - CiA 402 device state machine on the controlword (event-driven RPDO or SDO); statusword
//    TPDO on every change and on its event timer.
//  - on SYNC: apply the current received in the last cyclic RPDO (synchronous behaviour: the
//    command sent in cycle k acts at SYNC k+1), latch the encoder, send the position TPDO.
//  - its own watchdog: while operation is enabled, no SYNC for N periods, or N SYNCs without
//    an RPDO, disables the output (zero current, enabled = false), sends EMCY (0x8100 SYNC,
//    0x8250 RPDO) and goes to fault (or switch-on-disabled, configurable).
//  - EMCY on every fault, 0x0000 on fault reset.
// Fault injection (plain setters for the plant): drive fault with an EMCY code, stuck
// encoder, dropped / delayed / corrupted transmitted frames.
//
// Single-threaded: step() and every setter from one thread (the plant's). No allocation after
// construction.
#include <array>
#include <cstdint>

#include "pkmd/canopen/bus_config.hpp"
#include "pkmd/canopen/cia402.hpp"
#include "pkmd/canopen/nmt.hpp"
#include "pkmd/canopen/pdo.hpp"
#include "pkmd/drivers/transport.hpp"

namespace pkmd::sim {

// What the drive drives. The plant implements it; position is read when SYNC latches the
// encoder, current is applied at every SYNC and whenever the output is switched off.
class DriveHardware {
 public:
  virtual ~DriveHardware() = default;
  virtual std::int32_t position_counts() = 0;  // [encoder counts]
  // The position sync_age_ns before now: a real drive latches its encoder when SYNC arrives;
  // an emulated one may get to the frame later (EmulatedDriveConfig::latch_at_bus_time).
  virtual std::int32_t position_counts_at_age(std::int64_t /*sync_age_ns*/) { return position_counts(); }
  virtual void apply_current(double amps, bool enabled) = 0;  // [A]; enabled false: output off, amps 0
};

enum class SyncLossReaction : std::uint8_t { fault, switch_on_disabled };

struct EmulatedDriveConfig {
  canopen::DriveConfig can;                 // the same per-drive layout the master is built from
  std::uint16_t heartbeat_period_ms = 0;    // 0x1017 at power-on [ms]; 0 = off until written
  std::int64_t sync_period_ns = 500'000;    // expected SYNC period (0x1006) [ns]
  std::uint32_t sync_timeout_periods = 10;  // N of the watchdog [SYNC periods]
  SyncLossReaction sync_loss_reaction = SyncLossReaction::fault;
  std::int64_t status_event_ns = 100'000'000;  // statusword TPDO event timer [ns]; 0 = on change only
  std::int64_t quick_stop_ns = 5'000'000;      // quick-stop ramp, then switch-on-disabled [ns]
  double current_limit = 25.0;                 // [A], peak; commands beyond are clamped
  std::uint32_t revision = 1;                  // 0x1018:3
  std::uint32_t serial = 1;                    // 0x1018:4
  // Latch the encoder at the SYNC frame's kernel receive time (Frame::timestamp_ns,
  // CLOCK_REALTIME) rather than when step() gets to it: for a process standing in for drives
  // on a kernel bus, whose scheduling delays it by up to milliseconds under emulation.
  bool latch_at_bus_time = false;
};

// Transmit-side fault injection. Counting is over every frame the drive sends.
struct TxFaults {
  std::uint32_t drop_every = 0;     // drop every n-th frame (1 = all: the drive falls silent); 0 = off
  std::uint32_t corrupt_every = 0;  // every n-th frame gets a wrong length (one byte short, or one
                                    // extra when empty): CAN's CRC would catch real bit errors, so
                                    // a malformed frame is what a buggy node really puts out
  std::int64_t delay_ns = 0;        // hold every frame this long before sending [ns]
};

struct EmulatedDriveCounters {
  std::uint64_t syncs = 0;         // SYNCs acted on (operational)
  std::uint64_t rpdos = 0;         // cyclic RPDOs accepted
  std::uint64_t controlwords = 0;  // controlword RPDOs / SDO writes
  std::uint64_t sdo_requests = 0;
  std::uint64_t sdo_aborts = 0;  // abort responses sent
  std::uint64_t malformed = 0;   // frames on our identifiers that did not decode
  std::uint64_t foreign = 0;     // frames not for this node (other nodes' traffic)
  std::uint64_t sync_timeouts = 0;
  std::uint64_t rpdo_timeouts = 0;
  std::uint64_t emcy_sent = 0;
  std::uint64_t tx_dropped = 0;    // by fault injection
  std::uint64_t tx_corrupted = 0;  // by fault injection
  std::uint64_t tx_delayed = 0;    // by fault injection
  std::uint64_t tx_failed = 0;     // transport refused (queue full, bus-off)
};

class EmulatedDrive {
 public:
  // hw and bus must outlive the drive.
  EmulatedDrive(const EmulatedDriveConfig& config, DriveHardware& hw, drivers::Transport& bus) noexcept;

  // Power on (or restart): NMT initialisation -> boot-up message -> pre-operational.
  void power_on(std::int64_t now_ns) noexcept;
  // Receive everything pending, run the timers, send what is due. Call often (every SYNC
  // period or faster) with a monotonic now.
  void step(std::int64_t now_ns) noexcept;
  // One received frame (step() calls this; public for tests that feed frames directly).
  void on_frame(const drivers::Frame& f, std::int64_t now_ns) noexcept;
  // The earliest time at which step() has something to do without a frame arriving: a
  // state transition still pending (then the time of the last step: at once), the end of a
  // quick stop, the watchdog's expiry, the next heartbeat, the statusword's event timer, a
  // delayed frame. INT64_MAX when nothing is pending. A process that owns the drive may
  // block until then, or until a frame arrives (pkm-plant).
  std::int64_t next_due_ns() const noexcept;

  // --- fault injection ---
  // A drive fault: fault reaction -> fault, output off, EMCY(code, error register).
  void inject_fault(std::uint16_t emcy_code, std::uint8_t error_register = 0x01, std::int64_t now_ns = 0) noexcept;
  void set_encoder_stuck(bool stuck) noexcept { encoder_stuck_ = stuck; }
  // Safe torque off (the drive's STO input, or a stop at the drive's own panel): the power
  // stage goes off and the drive stays in switch on disabled whatever the controlword asks,
  // with no fault and no EMCY, until released. What a master sees is only the statusword.
  void set_safe_torque_off(bool active, std::int64_t now_ns) noexcept;
  bool safe_torque_off() const noexcept { return sto_; }
  void set_tx_faults(const TxFaults& f) noexcept { tx_faults_ = f; }

  // --- observers ---
  canopen::Cia402State state() const noexcept { return state_; }
  canopen::NmtState nmt_state() const noexcept { return nmt_; }
  std::uint16_t statusword() const noexcept;
  std::int8_t mode() const noexcept { return mode_; }
  bool output_enabled() const noexcept { return state_ == canopen::Cia402State::operation_enabled; }
  double commanded_current() const noexcept { return active_current_; }  // [A] applied at the last SYNC
  std::int32_t latched_position() const noexcept { return latched_; }    // [counts]
  std::uint16_t heartbeat_period_ms() const noexcept { return heartbeat_ms_; }
  std::uint8_t error_register() const noexcept { return error_register_; }
  std::uint16_t last_emcy_code() const noexcept { return last_emcy_; }
  const EmulatedDriveCounters& counters() const noexcept { return counters_; }
  const EmulatedDriveConfig& config() const noexcept { return config_; }
  std::uint8_t node_id() const noexcept { return config_.can.node_id; }

 private:
  struct Delayed {
    std::int64_t due_ns = 0;
    drivers::Frame frame;
  };
  static constexpr std::size_t kDelayCapacity = 64;

  void emit(const drivers::Frame& f, std::int64_t now_ns) noexcept;
  void flush_delayed(std::int64_t now_ns) noexcept;
  void transmit(const drivers::Frame& f) noexcept;
  void on_sync(std::int64_t now_ns, std::int64_t sync_age_ns = 0) noexcept;
  std::int64_t age_of(const drivers::Frame& f) const noexcept;  // [ns] since f reached the bus, 0..10 periods
  void on_nmt(const drivers::Frame& f, std::int64_t now_ns) noexcept;
  void on_sdo(const drivers::Frame& f, std::int64_t now_ns) noexcept;
  void on_controlword(std::uint16_t cw, std::int64_t now_ns) noexcept;
  void evaluate_controlword(std::int64_t now_ns) noexcept;
  void set_state(canopen::Cia402State s, std::int64_t now_ns) noexcept;
  void output_off() noexcept;
  void fault(std::uint16_t code, std::uint8_t reg, std::int64_t now_ns) noexcept;
  void send_emcy(std::uint16_t code, std::int64_t now_ns) noexcept;
  void send_status(std::int64_t now_ns) noexcept;
  void reset_communication(std::int64_t now_ns) noexcept;

  EmulatedDriveConfig config_;
  DriveHardware& hw_;
  drivers::Transport& bus_;
  canopen::PdoSlot rpdo_slot_;
  canopen::PdoSlot tpdo_slot_;
  canopen::PdoSlot status_slot_;
  canopen::PdoSlot control_slot_;

  canopen::NmtState nmt_ = canopen::NmtState::boot_up;
  canopen::Cia402State state_ = canopen::Cia402State::not_ready_to_switch_on;
  std::int64_t state_since_ns_ = 0;
  std::int64_t last_step_ns_ = 0;
  std::uint16_t controlword_ = 0;
  std::uint16_t previous_controlword_ = 0;
  std::int8_t mode_ = 0;
  std::uint16_t heartbeat_ms_ = 0;
  std::int64_t last_heartbeat_ns_ = 0;
  std::int64_t last_sync_ns_ = 0;
  bool rpdo_since_sync_ = false;
  std::uint32_t syncs_without_rpdo_ = 0;
  std::int16_t pending_raw_ = 0;  // received, applied at the next SYNC
  double active_current_ = 0.0;   // [A]
  std::int32_t latched_ = 0;      // [counts]
  bool encoder_stuck_ = false;
  bool sto_ = false;
  std::uint8_t error_register_ = 0;
  std::uint16_t last_emcy_ = 0;
  std::uint16_t last_status_sent_ = 0xFFFF;
  std::int64_t last_status_ns_ = 0;
  TxFaults tx_faults_{};
  std::uint64_t tx_count_ = 0;
  std::array<Delayed, kDelayCapacity> delayed_{};
  std::size_t delayed_head_ = 0;
  std::size_t delayed_size_ = 0;
  EmulatedDriveCounters counters_{};
};

}  // namespace pkmd::sim
