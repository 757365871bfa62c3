// SPDX-License-Identifier: Apache-2.0
#pragma once
// The machine's cycle: what the RT thread runs every period, from SYNC to the current
// commands, with the machine state machine around the controller. Knows the drive bus (the
// DriveBus interface: CANopen or another field bus behind it) and the controller; knows nothing
// of threads, sockets or logs: the daemon hands it commands and takes its telemetry and events,
// both as plain values.
//
// One cycle:
//   begin(t_k)            the sync on every bus (bus.begin_cycle)
//   [the in-process plant reacts here, when there is one]
//   collect(now) ...      positions until all are in or the receive deadline passes (bus.read)
//   finish(now)           positions -> controller -> currents -> outputs (bus.write)
//
// Machine states:
//   disabled  -> (enable)   -> enabling: the drives walked up to enabled, then
//   holding   (at rest at the measured pose)  -> (motion) -> moving -> holding
//   moving    -> (stop)     -> stopping: the path is slowed to rest (time scaling), then holding
//   any       -> (disable)  -> disabling -> disabled (drives switched on, no torque)
//   any       -> (fault)    -> faulted, by the fault's stop category (stop_category()):
//                              immediate: drives disabled at once (no torque);
//                              controlled: a moving machine is first brought to rest on its
//                              path (as by stop), then disabled. Latched until enable after
//                              the cause is gone; the cause is in the telemetry from the
//                              moment it is detected.
// No allocation, exception, lock, log or system call beyond the drive bus's I/O.
#include <array>
#include <cstdint>

#include "pkmd/control/controller.hpp"
#include "pkmd/control/controller_config.hpp"
#include "pkmd/control/trajectory.hpp"
#include "pkmd/core/drive_bus.hpp"
#include "pkmd/core/faults.hpp"  // FaultCause, StopCategory, their texts and stop_category()

namespace pkmd::core {

enum class MachineState : std::uint8_t { disabled, enabling, holding, moving, stopping, disabling, faulted };
const char* to_string(MachineState s) noexcept;

// How far a motion's first desired strut lengths may lie from the ones being held [m]: a
// step of q_d by this much is a force step of kp M_q 10 um (under 10 N at the default gains).
// The supervisor plans from the held pose, so a motion starts there exactly; one planned for
// a hold that has moved since is refused.
inline constexpr double kMotionStartTolerance = 10e-6;

struct CoreOptions {
  double period = 5e-4;                     // [s]
  std::uint32_t max_missing_positions = 3;  // in a row, extrapolated; one more is a fault (config: max_missing_tpdos)
  double enable_timeout = 2.0;              // [s] from enable to operation enabled
  double stop_time = 0.25;                  // [s] controlled stop: path speed ramped to zero
  double max_saturation_time = 0.05;        // [s] continuous current saturation allowed
  double standstill_speed = 1e-3;           // [m/s] max |q_dot_d| that counts as standstill
  // Overrun supervision (see note_wake): cycles overrun or missed in a row before a fault
  // (controlled stop). 10 = 5 ms at 2 kHz, half the drives' SYNC watchdog. 0: off.
  std::uint32_t max_overruns_in_a_row = 10;
  // The stroke look-ahead: while moving, the pose a controlled stop begun now would come to
  // rest at must keep this distance from both stroke ends [m]; else the stop begins now.
  // Below the motion check's planning margin (10 mm), so a checked motion never trips it.
  double stroke_guard = 0.005;
};

// How a motion ended: every motion handed to the core ends exactly once, with one motion_done
// event saying how (the supervisor's view of motions follows these events).
enum class MotionEnd : std::uint8_t {
  completed,  // reached its end
  stopped,    // brought to rest on the path by a stop
  disabled,   // ended by a disable (torque off wherever the path was)
  faulted,    // ended by a fault (at once, or at rest after the fault's controlled stop)
  refused,    // never started: the machine was not holding, or another motion was running
};
const char* to_string(MotionEnd e) noexcept;

// Commands from the supervisor (wait-free ring); trajectories are built and checked there.
struct Command {
  enum class Kind : std::uint8_t { enable, disable, motion, stop, mode, gains } kind = Kind::enable;
  const Trajectory* trajectory = nullptr;  // motion: owned by the supervisor until retired
  std::uint32_t motion_id = 0;             // motion: echoed in telemetry
  ControlMode mode = ControlMode::decoupled;
  ControllerGains gains;  // gains: applied at standstill only
  // gains: new dynamic parameters (the same machine's bodies, identified), applied with the
  // gains; null: the model is unchanged. Owned by the supervisor; the core copies it when it
  // takes the command, so the supervisor may free it once commands_taken has passed it.
  const Model* model = nullptr;
};

// Six values as a plain array: the rings carry trivially copyable types only, which Eigen's
// matrices are not (by the standard's definition). as_vec() views one as a StrutVec.
using Six = std::array<double, kNumStruts>;
inline Eigen::Map<const Vec6> as_vec(const Six& a) { return Eigen::Map<const Vec6>(a.data()); }
inline Six to_six(const Vec6& v) {
  Six a;
  Eigen::Map<Vec6>(a.data()) = v;
  return a;
}

// One sample per cycle (wait-free ring to the supervisor). Fixed-size, trivially copyable.
struct Telemetry {
  std::uint64_t cycle = 0;
  double t = 0;  // [s] since start
  MachineState state = MachineState::disabled;
  FaultCause fault = FaultCause::none;
  ControllerStatus controller_status = ControllerStatus::ok;
  ControlMode mode = ControlMode::decoupled;
  std::int8_t fault_drive = -1;
  std::int8_t fault_bus = -1;
  std::uint16_t fault_drive_code =
      0;  // drive faults: the drive's own fault code (CANopen: its EMCY error code; 0: none)
  bool fault_drive_silent =
      false;  // drive faults: no sign of life from it (CANopen: no heartbeat; lost, or silent since reset)
  StopCategory stop = StopCategory::none;  // of the latched fault
  bool fault_stop_pending = false;         // a controlled stop of a fault is still braking
  std::uint32_t motion_id = 0;
  double motion_t = 0;         // [s] into the running motion
  double motion_duration = 0;  // [s]
  Six q_d{};                   // [m]
  Six q{};                     // [m] measured
  Six error{};                 // [m]
  Six current{};               // [A] commanded
  Six inertia{};               // [kg] diag M_q
  Six pose{};                  // measured [m, rad]
  bool pose_measured = false;  // pose is a measurement (the controller has started once)
  // The desired pose of this cycle [m, rad]; at standstill the pose being held, which a motion
  // planned now starts from (docs/tracking.md: from the measured pose instead, the desired
  // motion would step by the static error and drop the PD's share of the load in one cycle).
  Six pose_d{};
  std::uint8_t fresh_mask = 0;  // bit j: drive j's position arrived this cycle
  std::uint8_t saturated = 0;
  std::uint16_t missing_positions = 0;  // extrapolated this cycle
  std::uint32_t overruns_in_a_row = 0;  // as note_wake() counts them
  std::uint8_t bus_degraded_mask = 0;   // bit b: bus b's link warning or degraded
  BusPhase bus_phase = BusPhase::idle;  // the drive bus's start-up
  // Commands the RT loop has taken from the supervisor's queue up to this sample (stamped by
  // the loop, not the core): the supervisor judges requests against a state that includes
  // every command it has sent.
  std::uint64_t commands_taken = 0;
};

// Events worth a log line (state changes, faults): rare, from the RT thread to the logger.
struct Event {
  enum class Kind : std::uint8_t {
    state,
    fault,
    motion_done,  // a motion ended or was refused (motion_id, end): exactly one per motion
    gains_applied,
    mode_changed,
    bus_state,  // a bus's link became warning or degraded, or ok again (bus index)
  } kind;
  std::uint64_t cycle = 0;
  MachineState state = MachineState::disabled;
  FaultCause fault = FaultCause::none;
  ControllerStatus controller_status = ControllerStatus::ok;
  std::int8_t drive = -1;
  std::int8_t bus = -1;                    // bus_state, bus faults
  StopCategory stop = StopCategory::none;  // fault
  std::uint16_t drive_code = 0;  // drive faults: the drive's own fault code (CANopen: its EMCY error code; 0: none)
  bool drive_silent = false;     // drive faults: no sign of life from it (CANopen: no heartbeat)
  LinkState bus_state = LinkState::ok;  // bus_state
  // mode_changed: the mode now in effect (the supervisor's last sample may be of the cycle
  // before the change, still showing the old one)
  ControlMode mode = ControlMode::decoupled;
  std::uint32_t motion_id = 0;
  MotionEnd end = MotionEnd::completed;  // motion_done
  bool completed = false;                // motion_done: end == completed
};

class MotionCore {
 public:
  // `bus` is not owned and must outlive the core.
  MotionCore(DriveBus& bus, const Model& model, const ControllerConfig& controller, const CoreOptions& options);

  // --- RT thread ---
  void handle(const Command& c) noexcept;      // apply one command (between cycles)
  void begin(std::int64_t t_ns) noexcept;      // SYNC
  bool collect(std::int64_t now_ns) noexcept;  // true once every TPDO of this cycle is in
  void finish(std::int64_t now_ns) noexcept;   // compute and send
  // The RT loop's wake-up of this cycle (before finish): overrun = it came back after the
  // next slot, missed = slots skipped. Counted in a row (missed slots count too); more than
  // max_overruns_in_a_row is a fault. Not called with an in-process lockstep plant, whose
  // machine time does not depend on the host's latency.
  void note_wake(bool overrun, std::uint64_t missed) noexcept;
  const Telemetry& telemetry() const noexcept { return tel_; }
  // Events since the last clear_events() (at most kMaxEvents): handle() and finish() add them,
  // the RT loop forwards and clears them once per cycle. When more come, state, mode, gains
  // and bus events are dropped first (the telemetry shows their effect); motion_done and
  // fault events are not (the supervisor's view of motions and faults depends on them).
  static constexpr int kMaxEvents = 8;
  int event_count() const noexcept { return n_events_; }
  const Event& event(int i) const noexcept { return events_[static_cast<std::size_t>(i)]; }
  void clear_events() noexcept { n_events_ = 0; }  // after forwarding them
  // A motion that ended or was abandoned: the supervisor may delete it. nullptr if none.
  const Trajectory* take_retired() noexcept;

  MachineState state() const noexcept { return state_; }
  bool at_standstill() const noexcept;

 private:
  // finish()'s steps, in their order.
  struct PositionEstimate {
    std::uint16_t missing = 0;  // drives whose position was extrapolated this cycle
    std::uint8_t fresh = 0;     // bit j: drive j's position arrived this cycle
  };
  double advance_time() noexcept;                                // [s] machine time since the previous cycle
  PositionEstimate estimate_positions(double dt) noexcept;       // counts_ for this cycle
  void supervise() noexcept;                                     // bus, drive faults, dropped drives
  void advance_motion(double dt, TrajectorySample& d) noexcept;  // the state's step: desired d
  bool control(double dt, const TrajectorySample& d, std::uint8_t fresh) noexcept;  // controller step; true if stepped
  bool command(std::int64_t now_ns) noexcept;                                       // currents out; true if torque
  void publish(const TrajectorySample& d, const PositionEstimate& positions, bool controlling, bool torque) noexcept;
  // advance_motion()'s states.
  void advance_enabling(TrajectorySample& d) noexcept;
  void trip_enable_timeout() noexcept;
  bool advance_moving(double dt, TrajectorySample& d) noexcept;  // true: a stroke end ahead, now stopping
  void advance_stopping(double dt, TrajectorySample& d) noexcept;

  void set_state(MachineState s) noexcept;
  void trip(FaultCause c, int drive, ControllerStatus cs = ControllerStatus::ok, int bus = -1) noexcept;
  void disable_for_fault() noexcept;
  bool stroke_ahead(int& drive) const noexcept;
  void watch_buses() noexcept;
  int first_drive_without_position() const noexcept;  // -1: every drive sent one
  int first_drive_not_enabled() const noexcept;       // not in operation enabled; -1: none
  bool under_control() const noexcept;                // holding, moving or stopping: torque on
  // under_control(), or enabling with the controller started (the bumpless enable's
  // holding current): the controller steps and its current is sent.
  bool commanding_torque() const noexcept;
  void emit(const Event& e) noexcept;
  void retire(const Trajectory* t) noexcept;
  void hold_here() noexcept;
  // The motion came to rest on its path (completed, or by a stop): hold at `at`, end it.
  void end_motion(const Pose& at, bool completed) noexcept;
  // The one way a running motion ends: retired, its motion_done event sent. No-op without one.
  void drop_motion(MotionEnd how) noexcept;
  // A motion command that never runs: handed back, its motion_done event sent (refused).
  void refuse_motion(const Command& c) noexcept;
  bool starts_where_held(const Trajectory& t) const noexcept;

  DriveBus& bus_;
  Model model_;
  Controller controller_;
  CoreOptions options_;
  ControllerGains pending_gains_;
  bool gains_pending_ = false;
  Model pending_model_;  // with gains_pending_ when model_pending_
  bool model_pending_ = false;
  void apply_pending_gains() noexcept;  // holding only: the pending gains (and model) now

  MachineState state_ = MachineState::disabled;
  FaultCause fault_ = FaultCause::none;
  std::uint64_t cycle_ = 0;
  std::int64_t t_ns_ = 0, start_ns_ = -1, enable_since_ns_ = 0;
  std::int64_t prev_cycle_ns_ = -1;  // t_ns_ of the previous finish(): the elapsed machine time
  bool controller_ready_ = false;    // reset from this enable's measured positions
  bool controller_started_ = false;  // reset at least once: measured_pose() is a real pose

  const Trajectory* motion_ = nullptr;
  std::uint32_t motion_id_ = 0;
  double tau_ = 0;           // [s] path time of the motion
  double rate_ = 1;          // path time per time [-] (1 running, ramps to 0 when stopping)
  double stop_elapsed_ = 0;  // [s] into the controlled stop
  std::array<const Trajectory*, 4> retired_{};
  TrajectorySample hold_{};

  EncoderCounts counts_{};
  EncoderCounts last_fresh_counts_{};             // each drive's last fresh position [counts]
  std::array<double, kNumStruts> last_rate_{};    // [counts per period] between its last two fresh samples
  std::array<double, kNumStruts> since_fresh_{};  // [periods] since its last fresh sample
  double saturated_for_ = 0;                      // [s]
  std::uint32_t overruns_in_a_row_ = 0;
  bool fault_stop_ = false;                // the stopping state is a fault's controlled stop
  bool controller_stepped_ = false;        // the controller has stepped since its last reset
  std::uint8_t positions_seen_ = 0;        // bit j: drive j sent a position in time since enable
  std::array<LinkState, 8> bus_states_{};  // as last seen, per bus
  mutable TrajectorySample ahead_{};       // scratch of the stroke look-ahead and the start check

  Telemetry tel_;
  std::array<Event, kMaxEvents> events_{};
  int n_events_ = 0;
  ControllerOutput out_;
};

}  // namespace pkmd::core

static_assert(std::is_trivially_copyable_v<pkmd::core::Command>);
static_assert(std::is_trivially_copyable_v<pkmd::core::Telemetry>);
static_assert(std::is_trivially_copyable_v<pkmd::core::Event>);
