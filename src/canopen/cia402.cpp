// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/cia402.hpp"

namespace pkmd::canopen {

const char* to_string(Cia402State s) noexcept {
  switch (s) {
    case Cia402State::unknown: return "unknown";
    case Cia402State::not_ready_to_switch_on: return "not-ready-to-switch-on";
    case Cia402State::switch_on_disabled: return "switch-on-disabled";
    case Cia402State::ready_to_switch_on: return "ready-to-switch-on";
    case Cia402State::switched_on: return "switched-on";
    case Cia402State::operation_enabled: return "operation-enabled";
    case Cia402State::quick_stop_active: return "quick-stop-active";
    case Cia402State::fault_reaction_active: return "fault-reaction-active";
    case Cia402State::fault: return "fault";
  }
  return "?";
}

const char* to_string(Cia402Command c) noexcept {
  switch (c) {
    case Cia402Command::none: return "none";
    case Cia402Command::shutdown: return "shutdown";
    case Cia402Command::switch_on: return "switch on";
    case Cia402Command::enable_operation: return "enable operation";
    case Cia402Command::disable_voltage: return "disable voltage";
    case Cia402Command::quick_stop: return "quick stop";
    case Cia402Command::fault_reset: return "fault reset";
  }
  return "?";
}

const char* to_string(Cia402Target t) noexcept {
  switch (t) {
    case Cia402Target::switch_on_disabled: return "switch-on-disabled";
    case Cia402Target::ready_to_switch_on: return "ready-to-switch-on";
    case Cia402Target::switched_on: return "switched-on";
    case Cia402Target::operation_enabled: return "operation-enabled";
    case Cia402Target::quick_stop: return "quick-stop";
  }
  return "?";
}

const char* to_string(Cia402Progress p) noexcept {
  switch (p) {
    case Cia402Progress::no_status: return "no statusword";
    case Cia402Progress::in_progress: return "in progress";
    case Cia402Progress::reached: return "reached";
    case Cia402Progress::timeout: return "timeout";
    case Cia402Progress::fault: return "fault";
  }
  return "?";
}

void Cia402Master::set_target(Cia402Target target, std::int64_t now_ns) noexcept {
  if (target == target_ && !timed_out_) return;
  if (target != target_) target_ns_ = now_ns;
  target_ = target;
  timed_out_ = false;
  since_ns_ = now_ns;
  // reached() must not report the old target until the next step().
  if (progress_ == Cia402Progress::reached && (!target_reached() || status_ns_ < target_ns_))  // until step()
    progress_ = Cia402Progress::in_progress;
}

void Cia402Master::request_fault_reset(std::int64_t now_ns) noexcept {
  reset_requested_ = true;
  reset_edge_low_sent_ = false;
  timed_out_ = false;
  since_ns_ = now_ns;
  if (progress_ != Cia402Progress::no_status) progress_ = Cia402Progress::in_progress;
}

void Cia402Master::on_statusword(std::uint16_t sw, std::int64_t now_ns) noexcept {
  statusword_ = sw;
  status_ns_ = now_ns;
  const Cia402State s = decode_statusword(sw);
  if (s != state_) {
    state_ = s;
    since_ns_ = now_ns;
  }
}

void Cia402Master::reset() noexcept {
  state_ = Cia402State::unknown;
  statusword_ = 0;
  controlword_ = controlword::kDisableVoltage;
  progress_ = Cia402Progress::no_status;
  timed_out_ = false;
  reset_requested_ = false;
}

bool Cia402Master::target_reached() const noexcept {
  switch (target_) {
    case Cia402Target::switch_on_disabled: return state_ == Cia402State::switch_on_disabled;
    case Cia402Target::ready_to_switch_on: return state_ == Cia402State::ready_to_switch_on;
    case Cia402Target::switched_on: return state_ == Cia402State::switched_on;
    case Cia402Target::operation_enabled: return state_ == Cia402State::operation_enabled;
    case Cia402Target::quick_stop:
      return state_ == Cia402State::quick_stop_active || state_ == Cia402State::switch_on_disabled;
  }
  return false;
}

// The controlword that moves the drive one transition closer to the target from its state.
std::uint16_t Cia402Master::command_for() const noexcept {
  namespace cw = controlword;
  using S = Cia402State;
  const S s = state_;
  if (s == S::quick_stop_active) {
    // Leave quick stop only through switch-on-disabled (transition 12): option codes that
    // allow 16 (back to operation enabled) are drive-specific.
    return target_ == Cia402Target::quick_stop ? cw::kQuickStop : cw::kDisableVoltage;
  }
  switch (target_) {
    case Cia402Target::switch_on_disabled: return cw::kDisableVoltage;
    case Cia402Target::quick_stop: return s == S::operation_enabled ? cw::kQuickStop : cw::kDisableVoltage;
    case Cia402Target::ready_to_switch_on: return cw::kShutdown;
    case Cia402Target::switched_on: return s == S::switch_on_disabled ? cw::kShutdown : cw::kSwitchOn;
    case Cia402Target::operation_enabled:
      if (s == S::switch_on_disabled) return cw::kShutdown;
      if (s == S::ready_to_switch_on) return cw::kSwitchOn;
      if (s == S::switched_on || s == S::operation_enabled) return cw::kEnableOperation;
      return cw::kDisableVoltage;  // not ready to switch on: wait with the power stage off
  }
  return cw::kDisableVoltage;
}

Cia402Progress Cia402Master::step(std::int64_t now_ns) noexcept {
  if (state_ == Cia402State::unknown) {
    controlword_ = controlword::kDisableVoltage;
    progress_ = Cia402Progress::no_status;
    return progress_;
  }
  if (state_ == Cia402State::fault || state_ == Cia402State::fault_reaction_active) {
    if (!reset_requested_ || state_ == Cia402State::fault_reaction_active) {
      controlword_ = controlword::kDisableVoltage;
      progress_ = Cia402Progress::fault;
      return progress_;
    }
    // The edge: bit 7 low for one step, then high until the drive leaves fault.
    const std::uint16_t want = reset_edge_low_sent_ ? controlword::kFaultReset : controlword::kDisableVoltage;
    if (want != controlword_) since_ns_ = now_ns;
    controlword_ = want;
    reset_edge_low_sent_ = true;
    if (now_ns - since_ns_ > timeouts_.transition_ns) {
      if (!timed_out_) ++timeout_count_;
      timed_out_ = true;
      timeout_state_ = state_;
      reset_requested_ = false;  // the reset did not take: a new request is needed
      progress_ = Cia402Progress::timeout;
      return progress_;
    }
    progress_ = Cia402Progress::in_progress;
    return progress_;
  }
  reset_requested_ = false;  // out of fault: the reset (if any) is done; bit 7 drops below

  const std::uint16_t want = command_for();
  if (want != controlword_) since_ns_ = now_ns;
  controlword_ = want;
  if (target_reached() && (status_ns_ >= target_ns_ || now_ns - target_ns_ > timeouts_.status_grace_ns)) {
    timed_out_ = false;
    progress_ = Cia402Progress::reached;
    return progress_;
  }
  if (!timed_out_ && now_ns - since_ns_ > timeouts_.transition_ns) {
    timed_out_ = true;
    ++timeout_count_;
    timeout_state_ = state_;
  }
  progress_ = timed_out_ ? Cia402Progress::timeout : Cia402Progress::in_progress;
  return progress_;
}

}  // namespace pkmd::canopen
