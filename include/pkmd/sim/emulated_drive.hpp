// SPDX-License-Identifier: Apache-2.0
#pragma once
// An emulated CiA 402 drive: the slave side of what the master uses, one per strut, on any
// Transport (normally its own endpoint of a loopback bus, or its own socket on vcan). The
// pkm-plant process owns six of these and implements DriveHardware with the hexapod's
// dynamics; tests use a fake.
//
// Its object dictionary is built from an EDS (object_dictionary.hpp; by default the shipped
// family A, pkmd-emulated-drive.eds), and everything a master sees goes through it, as on a
// real drive in cyclic synchronous torque mode:
//  - NMT slave: boot-up heartbeat on power_on(), pre-operational, operational on NMT start;
//    reset node (every object to its EDS default) and reset communication (0x1000-0x1FFF).
//  - SDO server, expedited and segmented (canopen::SdoServer), for every object of the EDS,
//    policed as CiA 301 says: object or sub-index missing, read-only, wrong length, value
//    out of range, and for the PDO objects the mapping procedure (a mapping changed while
//    its PDO is valid or its count is not 0, an object that does not exist or cannot be
//    mapped, a mapping longer than the frame): each with its abort code.
//  - dynamic PDOs: up to 4 RPDOs and 4 TPDOs as 0x1400-0x1A03 say: COB-ID and valid bit,
//    transmission type (1..240: every n-th SYNC; 0: on SYNC if changed; 254/255: on change,
//    with the inhibit time 0x18xx:3 and the event timer 0x18xx:5), mapping. A TPDO packs
//    what its mapping names; an RPDO of the wrong length is not processed (EMCY 0x8210).
//  - heartbeat producer (0x1017) and consumer (0x1016): a consumed node (the master) silent
//    for its consumer time -> EMCY 0x8130 and the abort connection option 0x6007 (1 fault,
//    2 disable voltage, 3 quick stop; 0 nothing). RPDO deadline (0x14xx:5 event timer,
//    armed by the first RPDO): EMCY 0x8250 and the same action.
//  - CiA 402 device state machine on the controlword (RPDO or SDO); on SYNC: apply the
//    current received since the last one (the command sent in cycle k acts at SYNC k+1),
//    latch the encoder, send the synchronous TPDOs.
//  - current command: 0x2071 [mA] where the EDS has it (family A), else 0x6071 target
//    torque in per mille of 0x6075 rated current [mA] (family B); clamped to 0x6072/0x6073
//    (per mille of rated) where present and to the hardware's peak current.
//  - a manufacturer's SYNC watchdog besides: while operation is enabled, no SYNC for N
//    periods (0x1006 where written, else the configured period), or N SYNCs without an
//    RPDO, disables the output (EMCY 0x8100 / 0x8250) and goes to fault (or
//    switch-on-disabled, configurable).
//  - EMCY on every fault, 0x0000 on fault reset.
// Fault injection (plain setters for the plant): drive fault with an EMCY code, stuck
// encoder, dropped / delayed / corrupted transmitted frames, safe torque off.
//
// Single-threaded: step() and every setter from one thread (the plant's). No allocation after
// construction.
#include <array>
#include <cstdint>
#include <memory>

#include "pkmd/canopen/bus_config.hpp"
#include "pkmd/canopen/cia402.hpp"
#include "pkmd/canopen/nmt.hpp"
#include "pkmd/canopen/pdo.hpp"
#include "pkmd/canopen/sdo_server.hpp"
#include "pkmd/drivers/transport.hpp"
#include "pkmd/sim/object_dictionary.hpp"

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
  // The device description the dictionary is built from; null: the shipped family A.
  std::shared_ptr<const canopen::Eds> eds;
  // The per-drive layout the master is built from: the node id, and, with `preconfigured`,
  // the PDO layout the drive holds at power-on (as if commissioned before and stored), so
  // that a drive can be run without a master's commissioning (unit tests). false: the EDS's
  // PDO defaults, which a master must remap (the rig, as a drive fresh from its vendor).
  canopen::DriveConfig can;
  bool preconfigured = true;
  std::uint16_t heartbeat_period_ms = 0;    // 0x1017 at power-on [ms]; 0 = the EDS default
  std::int64_t sync_period_ns = 500'000;    // expected SYNC period (0x1006) [ns]
  std::uint32_t sync_timeout_periods = 10;  // N of the watchdog [SYNC periods]
  SyncLossReaction sync_loss_reaction = SyncLossReaction::fault;
  std::int64_t status_event_ns =
      100'000'000;                         // preconfigured: the statusword TPDO's event timer [ns]; 0 = on change only
  std::int64_t quick_stop_ns = 5'000'000;  // quick-stop ramp, then switch-on-disabled [ns]
  double current_limit = 25.0;             // [A], peak; commands beyond are clamped
  std::uint32_t revision = 1;              // 0x1018:3
  std::uint32_t serial = 1;                // 0x1018:4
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
  std::uint64_t heartbeat_losses = 0;   // consumed nodes (the master) found silent
  std::uint64_t pdo_length_errors = 0;  // RPDOs of the wrong length (EMCY 0x8210)
  std::uint64_t tx_dropped = 0;         // by fault injection
  std::uint64_t tx_corrupted = 0;       // by fault injection
  std::uint64_t tx_delayed = 0;         // by fault injection
  std::uint64_t tx_failed = 0;          // transport refused (queue full, bus-off)
};

class EmulatedDrive final : private canopen::SdoObjectAccess {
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
  // Local control (the drive's own panel or tool has it): statusword Remote clear, the bus's
  // controlword and current ignored (the output keeps its state, the current goes to 0).
  void set_local_control(bool local) noexcept { local_ = local; }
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
  const ObjectDictionary& dictionary() const noexcept { return od_; }
  // The PDO the drive runs now (after its mapping procedure), for tests: RPDO/TPDO n (0..3).
  const canopen::PdoMapping& rpdo(std::size_t n) const noexcept { return rpdos_[n].mapping; }
  const canopen::PdoMapping& tpdo(std::size_t n) const noexcept { return tpdos_[n].mapping; }
  bool rpdo_valid(std::size_t n) const noexcept { return rpdos_[n].valid; }
  bool tpdo_valid(std::size_t n) const noexcept { return tpdos_[n].valid; }

 private:
  struct Delayed {
    std::int64_t due_ns = 0;
    drivers::Frame frame;
  };
  static constexpr std::size_t kDelayCapacity = 64;
  static constexpr std::size_t kMaxPdos = 4;
  static constexpr std::size_t kMaxConsumers = 4;

  // One PDO as its communication and mapping objects say.
  struct Pdo {
    bool present = false;             // the EDS has its objects
    bool valid = false;               // COB-ID bit 31 clear
    std::uint16_t comm = 0, map = 0;  // 0x14xx/0x18xx, 0x16xx/0x1Axx
    std::uint32_t cob_id = 0;
    std::uint8_t type = 255;      // transmission type
    std::int64_t inhibit_ns = 0;  // TPDO: 0x18xx:3 [100 us]
    std::int64_t event_ns = 0;    // TPDO: event timer; RPDO: deadline [ms -> ns]
    canopen::PdoMapping mapping;
    // runtime
    std::uint32_t syncs = 0;   // TPDO: SYNCs since the last sent (synchronous types)
    std::int64_t last_ns = 0;  // TPDO: last sent; RPDO: last received
    bool seen = false;         // RPDO: received since valid (arms the deadline)
    bool pending = false;      // TPDO: a change held back by the inhibit time
    drivers::Frame last{};     // TPDO: the last frame sent (change detection)
    bool sent = false;
  };
  struct Consumer {
    std::uint8_t node = 0;
    std::int64_t timeout_ns = 0;
    std::int64_t last_ns = 0;
    bool seen = false;
    bool lost = false;
  };

  // SdoObjectAccess: the SDO server's view of the dictionary.
  std::uint32_t sdo_read(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out,
                         std::size_t& len) noexcept override;
  std::uint32_t sdo_write(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data) noexcept override;
  // CiA 301's rules for a write to a PDO object; 0 or the abort code.
  std::uint32_t check_pdo_write(std::uint16_t index, std::uint8_t sub, std::uint32_t raw) const noexcept;
  std::uint32_t check_mapping(const Pdo& p, bool rx, std::uint8_t count) const noexcept;
  void after_write(std::uint16_t index, std::uint8_t sub, std::int64_t now_ns) noexcept;
  void rebuild_pdos() noexcept;
  void rebuild_consumers() noexcept;
  void refresh_live() noexcept;  // statusword, position, mode display, error register into the dictionary
  void store_preconfigured_layout() noexcept;
  Pdo* pdo_of(std::uint16_t index) noexcept;

  void emit(const drivers::Frame& f, std::int64_t now_ns) noexcept;
  void flush_delayed(std::int64_t now_ns) noexcept;
  void transmit(const drivers::Frame& f) noexcept;
  void on_sync(std::int64_t now_ns, std::int64_t sync_age_ns = 0) noexcept;
  std::int64_t age_of(const drivers::Frame& f) const noexcept;  // [ns] since f reached the bus, 0..10 periods
  void on_nmt(const drivers::Frame& f, std::int64_t now_ns) noexcept;
  void on_rpdo(Pdo& p, const drivers::Frame& f, std::int64_t now_ns) noexcept;
  void on_heartbeat(const drivers::Frame& f, std::int64_t now_ns) noexcept;
  void on_controlword(std::uint16_t cw, std::int64_t now_ns) noexcept;
  void evaluate_controlword(std::int64_t now_ns) noexcept;
  void set_state(canopen::Cia402State s, std::int64_t now_ns) noexcept;
  void output_off() noexcept;
  void fault(std::uint16_t code, std::uint8_t reg, std::int64_t now_ns) noexcept;
  void connection_lost(std::uint16_t emcy, std::int64_t now_ns) noexcept;  // 0x6007
  void send_emcy(std::uint16_t code, std::int64_t now_ns) noexcept;
  bool pack_tpdo(const Pdo& p, drivers::Frame& f) noexcept;
  void send_tpdo(Pdo& p, std::int64_t now_ns) noexcept;
  void run_event_tpdos(std::int64_t now_ns) noexcept;
  void reset_communication(std::int64_t now_ns) noexcept;
  double commanded_amps() const noexcept;  // [A] from the current object, scaled and clamped
  std::int64_t sync_period_ns() const noexcept;

  EmulatedDriveConfig config_;
  DriveHardware& hw_;
  drivers::Transport& bus_;
  ObjectDictionary od_;
  canopen::SdoServer sdo_;
  std::uint16_t current_object_ = 0;  // 0x2071 [mA] or 0x6071 [per mille]
  std::array<Pdo, kMaxPdos> rpdos_{}, tpdos_{};
  std::array<Consumer, kMaxConsumers> consumers_{};
  std::int64_t now_ns_ = 0;  // of the frame or step being handled (for SDO writes' effects)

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
  double active_current_ = 0.0;  // [A]
  std::int32_t latched_ = 0;     // [counts]
  bool encoder_stuck_ = false;
  bool sto_ = false;
  bool local_ = false;
  std::uint8_t error_register_ = 0;
  std::uint16_t last_emcy_ = 0;
  TxFaults tx_faults_{};
  std::uint64_t tx_count_ = 0;
  std::array<Delayed, kDelayCapacity> delayed_{};
  std::size_t delayed_head_ = 0;
  std::size_t delayed_size_ = 0;
  EmulatedDriveCounters counters_{};
};

}  // namespace pkmd::sim
