// SPDX-License-Identifier: Apache-2.0
#pragma once
// The CANopen master of the machine: one object for all buses and drives, driven by the
// daemon's cycle. It knows frames, identifiers, states and currents in amperes; nothing of
// kinematics or dynamics.
//
// Cycle (every control period, from the RT thread):
//   begin_cycle(t_k)     SYNC on every bus; this cycle's positions become stale
//   poll(now)            until the receive deadline: drain every bus, decode, dispatch;
//                        true once every drive's position TPDO of this cycle is in
//   position(j)          read positions (fresh or last value, with counters for the caller
//                        to extrapolate and to fault on N missing in a row)
//   set_current(j, A)    the controller's outputs
//   end_cycle(now)       state machines, SDO, heartbeat/EMCY supervision, then one RPDO per
//                        distinct cyclic RPDO per bus (shared ones packed together), and the
//                        controlword RPDOs that need sending
// Start-up runs inside the same calls after start(): NMT reset communication to every node,
// then per drive, once its boot-up is in (bounded: boot_timeout_ns), the commissioning plan
// derived from its config and EDS (commissioning.hpp), step by step by SDO, every write read
// back; then NMT start. Meanwhile and after, pkmd produces its own heartbeat on every bus
// (can.master), which the drives consume. set_target(kOperationEnabled) then walks every
// drive's CiA 402 state machine up. A drive that boots again while running (a brown-out) is
// commissioned again and started on its own, and reported (DriveStatus::boot_ups) until a
// fault reset.
//
// No allocation, no exceptions, no system calls other than the transports' send/receive
// after construction. Single-threaded: every call from one thread (the RT thread).
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "pkmd/canopen/bus_config.hpp"
#include "pkmd/canopen/cia402.hpp"
#include "pkmd/canopen/commissioning.hpp"
#include "pkmd/canopen/emcy.hpp"
#include "pkmd/canopen/heartbeat.hpp"
#include "pkmd/canopen/nmt.hpp"
#include "pkmd/canopen/pdo.hpp"
#include "pkmd/canopen/sdo.hpp"
#include "pkmd/canopen/sync.hpp"
#include "pkmd/drivers/transport.hpp"

namespace pkmd::canopen {

struct MasterOptions {
  // One SDO exchange (request to response) [ns]: 200 ms, four times what the first master
  // allowed, because real drives answer writes to mapping and limit objects in tens of ms.
  std::int64_t sdo_timeout_ns = 200'000'000;
  Cia402Timeouts cia402{};                       // per transition
  std::uint32_t controlword_repeat_cycles = 20;  // resend an unanswered controlword every N cycles
  std::uint32_t sdo_retries = 2;                 // a timed-out exchange is sent again this often
  std::int64_t boot_timeout_ns = 5'000'000'000;  // boot-up after the reset communication [ns]
  std::int64_t poll_timeout_ns = 1'000'000'000;  // 0x6061 showing the mode [ns]
};

enum class MasterPhase : std::uint8_t { idle, starting, operational, failed };
const char* to_string(MasterPhase p) noexcept;

enum class StartupPhase : std::uint8_t {
  idle,
  wait_boot,      // NMT reset communication sent: waiting for the drive's boot-up
  commissioning,  // running its plan (DriveStatus::startup_step)
  ready,          // configured; waiting for / after NMT start
  failed,
};
const char* to_string(StartupPhase s) noexcept;

// Boot-ups of one drive accepted while the master configures it (each restarts its
// configuration): one is a drive powered on late; more than 3 is a drive that keeps resetting.
inline constexpr std::uint32_t kMaxStartupRestarts = 3;
inline constexpr std::uint16_t kNoStep = 0xFFFF;
// How long an enabled drive's statusword may say it does not obey (Remote or target bit
// clear) before that is a fault: the statusword TPDO's inhibit time (10 ms by default) and a
// drive's first cycles in the mode; at least the drive's inhibit time + 5 ms.
inline constexpr std::int64_t kStatuswordGraceNs = 25'000'000;

struct DriveStatus {
  std::uint8_t node_id = 0;
  std::size_t bus = 0;
  // start-up
  StartupPhase startup = StartupPhase::idle;
  StartupError startup_error = StartupError::none;
  std::uint16_t startup_step = 0;       // index into the plan (Master::plan)
  std::uint16_t failed_step = kNoStep;  // the plan's step that failed
  std::uint32_t sdo_abort_code = 0;
  std::uint32_t value_read = 0;     // what a failed comparison read
  std::uint32_t sdo_exchanges = 0;  // SDO transfers of its start-ups
  std::uint32_t sdo_retries = 0;    // of them sent again after a timeout
  std::uint32_t vendor_id = 0;      // identity as read
  std::uint32_t product_code = 0;
  // CiA 402
  Cia402State state = Cia402State::unknown;
  Cia402Progress progress = Cia402Progress::no_status;
  std::uint16_t statusword = 0;
  // supervision
  NmtState nmt = NmtState::boot_up;  // from the last heartbeat
  HeartbeatStatus heartbeat = HeartbeatStatus::not_seen;
  std::uint32_t boot_ups = 0;          // boot-ups while operational: the drive reset itself (latched until fault reset)
  std::uint32_t recommissioned = 0;    // of them commissioned again and started
  std::uint32_t startup_restarts = 0;  // boot-ups while being configured: configured again from the start
  bool emcy_latched = false;
  std::uint16_t emcy_code = 0;  // latched (last non-zero) code
  std::uint32_t emcy_count = 0;
  std::uint32_t emcy_informational = 0;  // of them bus conditions ridden through (emcy_is_informational)
  std::uint16_t last_emcy_code = 0;      // the last EMCY received, whatever its class
  std::uint8_t error_register = 0;       // 0x1001 as the last EMCY reported it
  std::int64_t heartbeat_age_ns = -1;    // [ns] since its last heartbeat; -1: none yet
  bool nmt_dropped = false;              // a heartbeat showed another state than operational while running
  // Operation enabled, but the statusword says the drive does not obey: Remote (bit 9)
  // clear (local control: the controlword is not taken), or in CST "target value ignored"
  // (bit 12 clear: the current command is not applied), for longer than kStatuswordGraceNs.
  bool not_obeying = false;  // latched until a fault reset
  // cyclic
  std::int32_t position_counts = 0;        // [counts] last received
  std::int64_t position_timestamp_ns = 0;  // [ns] its receive timestamp (transport clock)
  bool position_fresh = false;             // received since the last begin_cycle()
  std::uint32_t tpdo_missed_in_a_row = 0;
  std::uint64_t tpdo_missed = 0;  // cycles that ended without this drive's TPDO
  std::uint64_t tpdo_late = 0;    // TPDOs that arrived after end_cycle() of their cycle
  std::uint64_t malformed = 0;    // frames on this drive's identifiers that did not decode
  std::int16_t current_raw = 0;   // last commanded, drive units
  std::uint64_t current_saturations = 0;

  // Any condition that should stop motion: drive fault, lost heartbeat, start-up failure,
  // CiA 402 timeout, EMCY latched, a reset of the drive while running. (TPDOs missing in a
  // row are the caller's to judge: it knows how many it can extrapolate over.)
  bool faulted() const noexcept { return fault_reported() || progress == Cia402Progress::timeout; }
  // The same but for the CiA 402 transition timeout: what the drive (or its silence) says,
  // as against a drive that simply did not follow (held off by safe torque off).
  bool fault_reported() const noexcept {
    return state == Cia402State::fault || state == Cia402State::fault_reaction_active ||
           heartbeat == HeartbeatStatus::timed_out || startup == StartupPhase::failed || emcy_latched ||
           boot_ups != 0 || nmt_dropped || not_obeying;
  }
};

struct BusHealth {
  drivers::TransportCounters transport;
  drivers::BusStatus status;
  std::uint64_t unknown_frames = 0;    // identifiers no drive of this bus uses
  std::uint64_t malformed_frames = 0;  // known identifiers that did not decode
  std::uint64_t error_frames = 0;
  std::uint64_t send_failures = 0;
  drivers::IoResult last_send_error = drivers::IoResult::ok;
};

// The identifiers the master receives on bus b: TPDOs, EMCY, heartbeat and SDO responses
// of that bus's drives (install them as the transport's filters).
std::vector<drivers::CanFilter> master_receive_filters(const BusLayout& layout, std::size_t bus);

class Master {
 public:
  // transports[b] carries layout.buses[b]; not owned, must outlive the master. The layout
  // must be valid (validate_layout); a size mismatch leaves the master in kFailed.
  Master(const BusLayout& layout, std::span<drivers::Transport* const> transports, MasterOptions options = {});

  void start(std::int64_t now_ns) noexcept;  // begin start-up (again)
  MasterPhase phase() const noexcept { return phase_; }

  void begin_cycle(std::int64_t now_ns) noexcept;
  bool poll(std::int64_t now_ns) noexcept;
  // Block until a frame is pending on some bus or timeout_ns passed: ppoll on the transports'
  // descriptors (RT-safe: no allocation, bounded). Returns 1 (frames pending), 0 (timeout),
  // -1 (no bus has a descriptor: the caller polls instead) or -errno.
  int wait_for_frames(std::int64_t timeout_ns) noexcept;
  void set_current(std::size_t drive, double amps) noexcept;  // [A]
  void end_cycle(std::int64_t now_ns) noexcept;

  void set_target(Cia402Target target, std::int64_t now_ns) noexcept;  // every drive
  void set_target(std::size_t drive, Cia402Target target, std::int64_t now_ns) noexcept;
  // Fault reset of one drive: CiA 402 reset edge, EMCY latch and heartbeat timeout cleared.
  void fault_reset(std::size_t drive, std::int64_t now_ns) noexcept;
  bool all_reached() const noexcept;  // every drive in its target state
  bool any_faulted() const noexcept;

  std::size_t drive_count() const noexcept { return drives_.size(); }
  std::size_t bus_count() const noexcept { return buses_.size(); }
  const DriveStatus& drive(std::size_t j) const noexcept { return drives_[j].status; }
  std::int32_t position(std::size_t j) const noexcept { return drives_[j].status.position_counts; }
  bool all_fresh() const noexcept;
  BusHealth bus_health(std::size_t b) const noexcept;
  // The CAN controller's state on bus b, from the error frames its transport has seen.
  drivers::ControllerState bus_state(std::size_t b) const noexcept;
  std::uint64_t cycles() const noexcept { return cycles_; }

  // Off the RT path: a sentence on why drive j failed start-up (or "" if it did not).
  std::string describe_startup_error(std::size_t j) const;
  // Drive j's commissioning plan, as derived at construction.
  const CommissioningPlan& plan(std::size_t j) const noexcept { return drives_[j].plan; }

 private:
  struct DriveRt {
    DriveConfig config;
    DriveStatus status;
    CommissioningPlan plan;
    bool verifying = false;        // a write acknowledged: its read-back is pending
    std::uint32_t attempts = 0;    // of the current exchange (retries after timeouts)
    std::int64_t deadline_ns = 0;  // wait_boot: boot-up due; poll: the mode due
    bool deadline_set = false;
    bool seen_operational = false;                    // a heartbeat showed it operational since commissioning
    std::int64_t nmt_start_due_ns = -1;               // after a reset's NMT start: operational by then [ns]; -1: none
    std::int64_t disobeying_since_ns = -1;            // operation enabled with Remote or target bit clear, since [ns]
    std::int64_t obey_grace_ns = kStatuswordGraceNs;  // kStatuswordGraceNs, or the inhibit time + 5 ms
    SdoClient sdo;
    Cia402Master cia402;
    HeartbeatConsumer heartbeat;
    EmcyConsumer emcy;
    PdoSlot position_slot;
    PdoSlot status_slot;
    PdoSlot current_slot;
    PdoSlot control_slot;
    double current = 0.0;  // [A] requested this cycle
    std::uint16_t sent_controlword = 0xFFFF;
    std::uint32_t controlword_age = 0;  // cycles since the controlword was last sent
  };
  struct RpdoFrame {
    std::uint32_t cob_id = 0;
    std::uint8_t len = 0;
    bool fd = false;
  };
  struct BusRt {
    drivers::Transport* transport = nullptr;
    BusConfig config;
    SyncCounter sync_counter;
    std::vector<std::size_t> drives;  // indices into drives_
    std::vector<RpdoFrame> rpdos;     // distinct cyclic RPDOs of this bus
    BusHealth health;
    std::int64_t last_heartbeat_ns = 0;  // pkmd's own heartbeat on this bus
    bool heartbeat_sent = false;
  };

  void dispatch(BusRt& bus, const Frame& f, std::int64_t now_ns) noexcept;
  void send(BusRt& bus, const Frame& f) noexcept;
  void startup_step(DriveRt& d, BusRt& bus, std::int64_t now_ns) noexcept;
  bool step_done(DriveRt& d, std::uint32_t value, std::int64_t now_ns) noexcept;  // true: next step
  bool issue(DriveRt& d, BusRt& bus, std::int64_t now_ns) noexcept;
  void startup_fail(DriveRt& d, StartupError e) noexcept;
  void begin_commissioning(DriveRt& d) noexcept;
  void on_boot_up(DriveRt& d, BusRt& bus, std::int64_t now_ns) noexcept;
  void produce_heartbeat(std::int64_t now_ns) noexcept;
  void send_rpdos(BusRt& bus) noexcept;
  void send_controlwords(BusRt& bus) noexcept;
  void refresh_status(DriveRt& d, std::int64_t now_ns) noexcept;

  MasterOptions options_;
  MasterConfig master_config_;
  std::vector<DriveRt> drives_;
  std::vector<BusRt> buses_;
  MasterPhase phase_ = MasterPhase::idle;
  bool in_cycle_ = false;  // between begin_cycle and end_cycle: TPDOs arriving now are on time
  bool sync_sent_ = false;
  std::int64_t sync_realtime_ns_ = 0;  // [ns] CLOCK_REALTIME just before this cycle's SYNC
  std::uint64_t cycles_ = 0;
};

}  // namespace pkmd::canopen
