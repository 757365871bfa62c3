// SPDX-License-Identifier: Apache-2.0
#include "pkmd/core/motion_core.hpp"

#include <cmath>
#include <numbers>

namespace pkmd::core {

const char* to_string(MachineState s) noexcept {
  switch (s) {
    case MachineState::disabled: return "disabled";
    case MachineState::enabling: return "enabling";
    case MachineState::holding: return "holding";
    case MachineState::moving: return "moving";
    case MachineState::stopping: return "stopping";
    case MachineState::disabling: return "disabling";
    case MachineState::faulted: return "faulted";
  }
  return "unknown";
}

const char* to_string(MotionEnd e) noexcept {
  switch (e) {
    case MotionEnd::completed: return "completed";
    case MotionEnd::stopped: return "stopped";
    case MotionEnd::disabled: return "disabled";
    case MotionEnd::faulted: return "faulted";
    case MotionEnd::refused: return "refused";
  }
  return "unknown";
}

MotionCore::MotionCore(DriveBus& bus, const Model& model, const ControllerConfig& cc, const CoreOptions& options)
    : bus_(bus), model_(model), controller_(model, cc.mode, cc.gains, cc.limits, options.period), options_(options) {
  set_at_rest(model_, model_.machine.home_pose, hold_);
}

namespace {
// Events the supervisor's view depends on (motions, faults); the rest only name a change that
// the telemetry shows anyway.
bool must_keep(Event::Kind k) noexcept {
  switch (k) {
    case Event::Kind::motion_done:
    case Event::Kind::fault: return true;
    case Event::Kind::state:
    case Event::Kind::gains_applied:
    case Event::Kind::mode_changed:
    case Event::Kind::bus_state: return false;
  }
  return true;
}
}  // namespace

void MotionCore::emit(const Event& e) noexcept {
  if (n_events_ < kMaxEvents) {
    events_[static_cast<std::size_t>(n_events_++)] = e;
    return;
  }
  if (!must_keep(e.kind)) return;
  // Full: drop the latest event that may go, keep the order of the rest, append this one.
  for (int i = kMaxEvents - 1; i >= 0; --i) {
    if (must_keep(events_[static_cast<std::size_t>(i)].kind)) continue;
    for (int k = i; k + 1 < kMaxEvents; ++k)
      events_[static_cast<std::size_t>(k)] = events_[static_cast<std::size_t>(k + 1)];
    events_[static_cast<std::size_t>(kMaxEvents - 1)] = e;
    return;
  }
}

void MotionCore::set_state(MachineState s) noexcept {
  if (s == state_) return;
  state_ = s;
  Event e{Event::Kind::state};
  e.cycle = cycle_;
  e.state = s;
  emit(e);
}

void MotionCore::retire(const Trajectory* t) noexcept {
  if (!t) return;
  for (auto& slot : retired_) {
    if (!slot) {
      slot = t;
      return;
    }
  }
  // All slots full: the supervisor is not draining. Keep the last one rather than lose
  // track of it; the supervisor frees everything at shutdown anyway.
  retired_.back() = t;
}

const Trajectory* MotionCore::take_retired() noexcept {
  for (auto& slot : retired_) {
    if (slot) {
      const Trajectory* t = slot;
      slot = nullptr;
      return t;
    }
  }
  return nullptr;
}

int MotionCore::first_drive_without_position() const noexcept {
  for (std::size_t j = 0; j < bus_.drive_count() && j < kNumStruts; ++j)
    if (!(positions_seen_ & (1u << j))) return static_cast<int>(j);
  return -1;
}

int MotionCore::first_drive_not_enabled() const noexcept {
  for (std::size_t j = 0; j < bus_.drive_count(); ++j)
    if (bus_.input(j).state != DriveState::enabled) return static_cast<int>(j);
  return -1;
}

bool MotionCore::under_control() const noexcept {
  return state_ == MachineState::holding || state_ == MachineState::moving || state_ == MachineState::stopping;
}

bool MotionCore::commanding_torque() const noexcept {
  return under_control() || (state_ == MachineState::enabling && controller_ready_);
}

bool MotionCore::at_standstill() const noexcept {
  return state_ == MachineState::holding || state_ == MachineState::disabled || state_ == MachineState::faulted;
}

void MotionCore::drop_motion(MotionEnd how) noexcept {
  if (!motion_) return;
  retire(motion_);
  motion_ = nullptr;
  Event e{Event::Kind::motion_done};
  e.cycle = cycle_;
  e.state = state_;
  e.motion_id = motion_id_;
  e.end = how;
  e.completed = how == MotionEnd::completed;
  emit(e);
}

// A motion must start where the desired motion stands: the supervisor plans it from the pose
// being held, but the hold may have moved since (a disable and enable in between holds the
// pose measured then). A motion starting elsewhere would step q_d by the difference in one
// cycle: refused if that is more than kMotionStartTolerance on any strut.
bool MotionCore::starts_where_held(const Trajectory& t) const noexcept {
  t.sample(0.0, ahead_);
  return (ahead_.q - hold_.q).cwiseAbs().maxCoeff() <= kMotionStartTolerance;  // false for NaN too
}

void MotionCore::refuse_motion(const Command& c) noexcept {
  retire(c.trajectory);
  Event e{Event::Kind::motion_done};
  e.cycle = cycle_;
  e.state = state_;
  e.motion_id = c.motion_id;
  e.end = MotionEnd::refused;
  emit(e);
}

void MotionCore::end_motion(const Pose& at, bool completed) noexcept {
  set_at_rest(model_, at, hold_);
  // A fault's controlled stop ended it even where the path happened to reach its end.
  drop_motion(fault_stop_ ? MotionEnd::faulted : completed ? MotionEnd::completed : MotionEnd::stopped);
  if (!fault_stop_) set_state(MachineState::holding);  // a fault's stop goes on to faulted
}

void MotionCore::hold_here() noexcept { set_at_rest(model_, controller_.measured_pose(), hold_); }

void MotionCore::trip(FaultCause c, int drive, ControllerStatus cs, int bus) noexcept {
  if (state_ == MachineState::faulted) return;
  const StopCategory cat = stop_category(c, cs);
  // A controlled stop already under way for a fault: only an immediate cause overrides it.
  if (fault_stop_ && cat == StopCategory::controlled) return;
  fault_ = c;
  tel_.fault_drive = static_cast<std::int8_t>(drive);
  tel_.fault_bus = static_cast<std::int8_t>(bus);
  tel_.controller_status = cs;
  tel_.stop = cat;
  const bool drive_cause = c == FaultCause::drive && drive >= 0 && static_cast<std::size_t>(drive) < bus_.drive_count();
  tel_.fault_drive_code = drive_cause ? bus_.input(static_cast<std::size_t>(drive)).fault_code : 0;
  // Timed out, or not heard again since the enable's fault reset restarted its monitoring.
  tel_.fault_drive_silent = drive_cause && bus_.input(static_cast<std::size_t>(drive)).silent;
  Event e{Event::Kind::fault};
  e.cycle = cycle_;
  e.fault = c;
  e.controller_status = cs;
  e.drive = static_cast<std::int8_t>(drive);
  e.bus = static_cast<std::int8_t>(bus);
  e.stop = cat;
  e.drive_code = tel_.fault_drive_code;
  e.drive_silent = tel_.fault_drive_silent;
  emit(e);
  if (cat == StopCategory::controlled && (state_ == MachineState::moving || state_ == MachineState::stopping)) {
    // Category 1: brake on the path first (the stop's time scaling), disable at rest.
    if (state_ == MachineState::moving) stop_elapsed_ = 0;
    fault_stop_ = true;
    set_state(MachineState::stopping);
    return;
  }
  disable_for_fault();
}

void MotionCore::disable_for_fault() noexcept {
  fault_stop_ = false;
  bus_.request_disable(t_ns_);  // torque off at once
  drop_motion(MotionEnd::faulted);
  set_state(MachineState::faulted);
}

void MotionCore::note_wake(bool overrun, std::uint64_t missed) noexcept {
  if (!overrun && missed == 0) {
    overruns_in_a_row_ = 0;
  } else {
    const std::uint64_t n = overruns_in_a_row_ + 1 + missed;
    overruns_in_a_row_ = n > 0xFFFFFFFFu ? 0xFFFFFFFFu : static_cast<std::uint32_t>(n);
  }
  tel_.overruns_in_a_row = overruns_in_a_row_;
  const bool active = under_control();
  if (active && options_.max_overruns_in_a_row > 0 && overruns_in_a_row_ > options_.max_overruns_in_a_row)
    trip(FaultCause::overruns, -1);
}

// Where would a controlled stop begun now come to rest? The stop's rate ramps from 1 to 0
// as (1 + cos(pi s / t_stop)) / 2, whose integral is t_stop / 2: the path ends exactly
// t_stop / 2 of path time ahead (plus this cycle). One trajectory sample (an IK) per cycle.
bool MotionCore::stroke_ahead(int& drive) const noexcept {
  if (!motion_ || options_.stroke_guard < 0) return false;
  motion_->sample(tau_ + options_.period + 0.5 * options_.stop_time, ahead_);
  const double lo = model_.machine.stroke_min + options_.stroke_guard;
  const double hi = model_.machine.stroke_max - options_.stroke_guard;
  for (int j = 0; j < kNumStruts; ++j) {
    const double q = ahead_.q(j);
    if (!(q >= lo && q <= hi)) {  // also catches NaN from an unreachable pose
      drive = j;
      return true;
    }
  }
  return false;
}

// Bus-off is a fault (immediate: the bus carries no more frames); error-warning and
// error-passive are events and telemetry only: frames still flow, and a stop for every
// burst of errors would make a noisy bus unusable. Missing frames are judged on their own.
void MotionCore::watch_buses() noexcept {
  auto degraded = [](LinkState st) { return st == LinkState::warning || st == LinkState::degraded; };
  std::uint8_t mask = 0;
  for (std::size_t b = 0; b < bus_.link_count() && b < bus_states_.size(); ++b) {
    const LinkState st = bus_.link(b).state;
    // An event on entering, changing within and leaving the degraded states (bus-off is the fault below).
    if (st != bus_states_[b] && (degraded(st) || degraded(bus_states_[b]))) {
      Event e{Event::Kind::bus_state};
      e.cycle = cycle_;
      e.bus = static_cast<std::int8_t>(b);
      e.bus_state = st;
      emit(e);
    }
    bus_states_[b] = st;
    if (degraded(st)) mask = static_cast<std::uint8_t>(mask | (1u << b));
    if (st == LinkState::down && under_control()) trip(FaultCause::bus, -1, ControllerStatus::ok, static_cast<int>(b));
  }
  tel_.bus_degraded_mask = mask;
}

void MotionCore::handle(const Command& c) noexcept {
  switch (c.kind) {
    case Command::Kind::enable:
      // Also while disabling: the drives are walked back up, as an enable right after a
      // disable asks (ignoring it would leave the machine disabled after "enabling").
      if (state_ == MachineState::disabled || state_ == MachineState::faulted || state_ == MachineState::disabling) {
        for (std::size_t j = 0; j < bus_.drive_count(); ++j)
          if (bus_.input(j).faulted) bus_.reset_fault(j, t_ns_);
        fault_ = FaultCause::none;
        tel_.fault_drive = -1;
        tel_.fault_bus = -1;
        tel_.fault_drive_code = 0;
        tel_.fault_drive_silent = false;
        tel_.stop = StopCategory::none;
        tel_.controller_status = ControllerStatus::ok;
        saturated_for_ = 0;
        overruns_in_a_row_ = 0;
        fault_stop_ = false;
        positions_seen_ = 0;  // fresh ones from now on
        controller_ready_ = false;
        bus_.request_enable(t_ns_);
        enable_since_ns_ = t_ns_;
        set_state(MachineState::enabling);
      }
      break;
    case Command::Kind::disable:
      bus_.request_disable(t_ns_);
      if (fault_stop_) {
        disable_for_fault();  // the fault stays latched: disabling ends its braking early
      } else {
        drop_motion(MotionEnd::disabled);
        if (state_ != MachineState::faulted) set_state(MachineState::disabling);
      }
      break;
    case Command::Kind::motion:
      // Gains and parameters sent before a motion run it: "reload, then run" must not run the
      // motion on the old ones (they would wait for the next standstill).
      if (state_ == MachineState::holding && controller_stepped_) apply_pending_gains();
      if (state_ == MachineState::holding && c.trajectory && !motion_ && starts_where_held(*c.trajectory)) {
        motion_ = c.trajectory;
        motion_id_ = c.motion_id;
        tau_ = 0;
        rate_ = 1;
        set_state(MachineState::moving);
      } else {
        refuse_motion(c);
      }
      break;
    case Command::Kind::stop:
      if (state_ == MachineState::moving) {
        stop_elapsed_ = 0;
        set_state(MachineState::stopping);
      }
      break;
    case Command::Kind::mode:
      if (at_standstill()) {
        controller_.set_mode(c.mode);
        Event e{Event::Kind::mode_changed};
        e.cycle = cycle_;
        e.mode = c.mode;
        emit(e);
      }
      break;
    case Command::Kind::gains:
      pending_gains_ = c.gains;
      gains_pending_ = true;
      if (c.model != nullptr) {
        pending_model_ = *c.model;
        model_pending_ = true;
      }
      break;
  }
}

void MotionCore::begin(std::int64_t t_ns) noexcept {
  if (start_ns_ < 0) start_ns_ = t_ns;
  t_ns_ = t_ns;
  bus_.begin_cycle(t_ns);
}

bool MotionCore::collect(std::int64_t now_ns) noexcept { return bus_.read(now_ns); }

// One cycle's computation, as named steps in their order (each below).
void MotionCore::finish(std::int64_t now_ns) noexcept {
  ++cycle_;
  const double dt = advance_time();
  const PositionEstimate positions = estimate_positions(dt);
  supervise();
  TrajectorySample d = hold_;
  advance_motion(dt, d);
  const bool controlling = control(dt, d, positions.fresh);
  const bool torque = command(now_ns);
  publish(d, positions, controlling, torque);
}

// Machine time since the previous cycle: one period in lockstep; more after skipped slots
// on real buses (machine time is the cycle grid's clock). The motion's time follows it: the
// drives kept applying the last current through the skipped slots and the machine moved on,
// so a trajectory that advanced by one period only would now lie behind the machine.
double MotionCore::advance_time() noexcept {
  const double T = options_.period;
  double dt = T;
  if (prev_cycle_ns_ >= 0 && t_ns_ > prev_cycle_ns_)
    dt = T * std::max(1.0, std::round(static_cast<double>(t_ns_ - prev_cycle_ns_) / (T * 1e9)));
  prev_cycle_ns_ = t_ns_;
  return dt;
}

// Positions: fresh ones, or extrapolated at the last measured rate over the machine time
// elapsed when a TPDO is missing (after skipped slots that is more than one period: one
// period's step would leave the estimate behind by the rest, and the next fresh sample would
// show up as a jump in position and speed). Rate and extrapolation start from the drive's
// last fresh sample: a rate taken against an extrapolated count would carry the estimate's
// error into the next run of misses, scaled up by its length, run after run.
MotionCore::PositionEstimate MotionCore::estimate_positions(double dt) noexcept {
  const double T = options_.period;
  const double elapsed = dt / T;  // [periods]
  std::uint16_t missing = 0;
  std::uint8_t fresh = 0;
  for (std::size_t j = 0; j < kNumStruts && j < bus_.drive_count(); ++j) {
    const DriveInput d = bus_.input(j);
    // Bounded: a drive silent for ever must not grow it without end (the controller's cap).
    since_fresh_[j] = std::min(since_fresh_[j] + elapsed, 1e6);
    if (d.fresh) {
      counts_[j] = d.position;
      fresh = static_cast<std::uint8_t>(fresh | (1u << j));
      const bool had_sample = (positions_seen_ & (1u << j)) != 0;
      positions_seen_ = static_cast<std::uint8_t>(positions_seen_ | (1u << j));
      // The wrapped difference: a 32-bit position counter may roll over. A drive's first
      // sample has no previous one: its rate is unknown, taken as 0 (against the 0 the
      // counts start from, one late TPDO would extrapolate to twice the absolute position).
      const auto step = static_cast<std::int32_t>(static_cast<std::uint32_t>(counts_[j]) -
                                                  static_cast<std::uint32_t>(last_fresh_counts_[j]));
      last_rate_[j] = had_sample ? static_cast<double>(step) / since_fresh_[j] : 0.0;
      last_fresh_counts_[j] = counts_[j];
      since_fresh_[j] = 0.0;
    } else {
      // Before a drive's first sample ever, its last fresh count and rate are 0: held at 0.
      counts_[j] = static_cast<std::int32_t>(static_cast<std::uint32_t>(last_fresh_counts_[j]) +
                                             static_cast<std::uint32_t>(std::llround(last_rate_[j] * since_fresh_[j])));
      ++missing;
      // This cycle's miss is not yet in the bus's counter (write counts it).
      if (controller_ready_ && d.missed_in_a_row + 1 > options_.max_missing_positions)
        trip(FaultCause::tpdo_missing, static_cast<int>(j));
    }
  }
  return {missing, fresh};
}

// The bus and the drives, under control only. While enabling, drives are being fault-reset
// and walked up: a fault they still report is judged at the enable timeout, not on the first
// cycle after the reset was sent.
void MotionCore::supervise() noexcept {
  const bool active = under_control();
  watch_buses();
  if (!active) return;
  if (bus_.phase() == BusPhase::failed) trip(FaultCause::bus, -1);
  for (std::size_t j = 0; j < bus_.drive_count(); ++j)
    if (bus_.input(j).faulted) {
      trip(FaultCause::drive, static_cast<int>(j));
      break;
    }
  // Once every drive was enabled, one that reports another state without a fault was
  // stopped at the drive (safe torque off, a local disable or quick stop). The bus would
  // walk it straight back up, under torque: that is a restart nobody asked for.
  if (const int j = first_drive_not_enabled(); j >= 0) trip(FaultCause::drive_dropped, j);
}

// The machine state's step: the desired sample `d` of this cycle (hold_ unless a motion or
// the enable's start of the controller says otherwise), and the state's transitions.
void MotionCore::advance_motion(double dt, TrajectorySample& d) noexcept {
  switch (state_) {
    case MachineState::enabling: advance_enabling(d); break;
    case MachineState::moving:
      if (!advance_moving(dt, d)) break;
      [[fallthrough]];  // a stroke end ahead: the fault's controlled stop brakes from this cycle
    case MachineState::stopping: advance_stopping(dt, d); break;
    case MachineState::disabling:
      if (bus_.all_reached()) set_state(MachineState::disabled);
      break;
    case MachineState::disabled:
    case MachineState::holding:
    case MachineState::faulted: break;
  }
}

// The controller starts from measured positions only: FK from counts never received would
// start it from nonsense. Until every drive has sent one in time, keep waiting. Bumpless
// enable: from then on the controller holds the measured pose and its current (gravity, in
// the model modes) is commanded while the drives are still being walked up. A drive applies
// it once enabled; the brake opens when the last one is, so the first SYNC after that already
// carries the holding current and a vertical machine does not drop for as long as the first
// non-zero command takes (one cycle, or a late wake-up).
void MotionCore::advance_enabling(TrajectorySample& d) noexcept {
  if (!controller_ready_ && first_drive_without_position() < 0) {
    const Pose guess = controller_started_ ? controller_.measured_pose() : model_.machine.home_pose;
    controller_stepped_ = false;
    if (controller_.reset(counts_, guess) != ControllerStatus::ok) {
      trip(FaultCause::controller, -1, ControllerStatus::fk_failed);
      return;
    }
    controller_ready_ = controller_started_ = true;
    hold_here();
  }
  if (controller_ready_) d = hold_;
  if (controller_ready_ && bus_.all_reached()) {
    set_state(MachineState::holding);
  } else if (static_cast<double>(t_ns_ - enable_since_ns_) * 1e-9 > options_.enable_timeout) {
    trip_enable_timeout();
  }
}

// A drive whose only complaint is the bus's state transition timeout did not fault: it did
// not follow (safe torque off, no power stage). That is the enable timeout, named below, not
// a "drive fault" without an EMCY.
void MotionCore::trip_enable_timeout() noexcept {
  int faulted = -1;
  for (std::size_t j = 0; j < bus_.drive_count() && faulted < 0; ++j)
    if (bus_.input(j).fault_reported) faulted = static_cast<int>(j);
  const int unseen = first_drive_without_position();
  if (faulted >= 0)
    trip(FaultCause::drive, faulted);
  else if (bus_.all_reached() && unseen >= 0)
    trip(FaultCause::tpdo_missing, unseen);  // enabled, but its positions never arrived in time
  else
    // Names the drive that did not get there (one held off by its safe-torque-off input
    // stays in switch on disabled without a fault): what to look at on the machine.
    trip(FaultCause::enable_timeout, first_drive_not_enabled());
}

// Along the path at full rate. True when a stroke end lies ahead: the fault's controlled stop
// has begun (state stopping) and brakes in this cycle already.
bool MotionCore::advance_moving(double dt, TrajectorySample& d) noexcept {
  int j = -1;
  if (stroke_ahead(j)) {
    trip(FaultCause::stroke_ahead, j);  // -> stopping (controlled)
    return true;
  }
  tau_ += dt;
  motion_->sample(tau_, d);
  if (tau_ >= motion_->duration()) end_motion(d.pose, true);
  return false;
}

// Time scaling tau(t) with rate r = (1 + cos(pi s / t_stop)) / 2: r and dr/dt are continuous
// at both ends, so the desired motion stays on the path, jerk-bounded.
void MotionCore::advance_stopping(double dt, TrajectorySample& d) noexcept {
  stop_elapsed_ += dt;
  const double x = std::min(stop_elapsed_ / options_.stop_time, 1.0);
  rate_ = 0.5 * (1 + std::cos(std::numbers::pi * x));
  const double rate_dot = -0.5 * std::numbers::pi / options_.stop_time * std::sin(std::numbers::pi * x);
  tau_ += rate_ * dt;
  motion_->sample(tau_, d);
  d.accel = rate_ * rate_ * d.accel + rate_dot * d.twist;
  d.q_ddot = rate_ * rate_ * d.q_ddot + rate_dot * d.q_dot;
  d.twist *= rate_;
  d.q_dot *= rate_;
  if (x >= 1.0 || tau_ >= motion_->duration()) {
    end_motion(d.pose, tau_ >= motion_->duration());
    if (fault_stop_) disable_for_fault();  // category 1: at rest, now torque off
  }
}

void MotionCore::apply_pending_gains() noexcept {
  if (!gains_pending_) return;
  controller_.set_gains(pending_gains_);
  if (model_pending_) {
    model_ = pending_model_;
    controller_.set_model(model_);
    model_pending_ = false;
  }
  gains_pending_ = false;
  Event e{Event::Kind::gains_applied};
  e.cycle = cycle_;
  emit(e);
}

// Pending gains (at standstill), the controller's step towards `d`, the saturation
// supervision. True when the controller stepped in this cycle.
bool MotionCore::control(double dt, const TrajectorySample& d, std::uint8_t fresh) noexcept {
  const bool controlling = commanding_torque();
  if (controlling && state_ == MachineState::holding) apply_pending_gains();
  if (!controlling) return false;
  // The interval since its last step: the cycle's (it steps in every cycle from its reset
  // on), one period for the first step after a reset.
  const double elapsed = dt / options_.period;  // [periods]
  const ControllerStatus s = controller_.step(counts_, d, out_, controller_stepped_ ? elapsed : 1.0, fresh);
  controller_stepped_ = true;
  if (s != ControllerStatus::ok) {
    trip(FaultCause::controller, out_.fault_drive, s);
  } else {
    saturated_for_ = out_.saturated ? saturated_for_ + dt : 0.0;
    if (saturated_for_ > options_.max_saturation_time) trip(FaultCause::current_saturated, -1);
  }
  return true;
}

// The currents to the drives (zero without torque, e.g. after a fault in this cycle) and the
// bus's write. True when torque was commanded.
bool MotionCore::command(std::int64_t now_ns) noexcept {
  const bool torque = commanding_torque();
  for (std::size_t j = 0; j < bus_.drive_count(); ++j)
    bus_.set_current(j, torque ? out_.current(static_cast<Eigen::Index>(j)) : 0.0);
  bus_.write(now_ns);
  return torque;
}

// This cycle's telemetry sample.
void MotionCore::publish(const TrajectorySample& d, const PositionEstimate& positions, bool controlling,
                         bool torque) noexcept {
  tel_.cycle = cycle_;
  tel_.t = static_cast<double>(t_ns_ - start_ns_) * 1e-9;
  tel_.state = state_;
  tel_.fault = fault_;
  tel_.fault_stop_pending = fault_stop_;
  tel_.mode = controller_.mode();
  tel_.motion_id = motion_ ? motion_id_ : 0;
  tel_.motion_t = motion_ ? tau_ : 0;
  tel_.motion_duration = motion_ ? motion_->duration() : 0;
  tel_.q_d = to_six(d.q);
  tel_.pose_d = to_six(d.pose);
  tel_.q = to_six(out_.q);
  tel_.error = controlling ? to_six(out_.error) : Six{};
  tel_.current = torque ? to_six(out_.current) : Six{};
  tel_.inertia = to_six(out_.effective_inertia);
  tel_.pose = to_six(controller_.measured_pose());
  tel_.pose_measured = controller_started_;
  tel_.fresh_mask = positions.fresh;
  tel_.saturated = torque ? out_.saturated : 0;
  tel_.missing_positions = positions.missing;
  tel_.bus_phase = bus_.phase();
}

}  // namespace pkmd::core
