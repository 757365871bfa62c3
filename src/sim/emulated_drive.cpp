#include "pkmd/sim/emulated_drive.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/canopen/emcy.hpp"
#include "pkmd/canopen/heartbeat.hpp"
#include "pkmd/canopen/objects.hpp"
#include "pkmd/canopen/sdo.hpp"
#include "pkmd/canopen/sync.hpp"

namespace pkmd::sim {

using canopen::Cia402State;
using canopen::NmtState;
using drivers::DecodeResult;
using drivers::Frame;
namespace obj = canopen::object;

namespace {
constexpr std::uint32_t kDeviceTypeServo402 = 0x00020192;  // profile 402, servo drive
}

EmulatedDrive::EmulatedDrive(const EmulatedDriveConfig& config, DriveHardware& hw, drivers::Transport& bus) noexcept
    : config_(config), hw_(hw), bus_(bus) {
  rpdo_slot_ = canopen::find_slot(config_.can.rpdo, config_.can.current_object, 0);
  tpdo_slot_ = canopen::find_slot(config_.can.tpdo, obj::kPositionActual, 0);
  status_slot_ = canopen::find_slot(config_.can.status_tpdo, obj::kStatusword, 0);
  control_slot_ = canopen::find_slot(config_.can.control_rpdo, obj::kControlword, 0);
}

std::uint16_t EmulatedDrive::statusword() const noexcept {
  std::uint16_t extra = canopen::statusword::kRemote;
  if (state_ == Cia402State::ready_to_switch_on || state_ == Cia402State::switched_on ||
      state_ == Cia402State::operation_enabled || state_ == Cia402State::quick_stop_active) {
    extra |= canopen::statusword::kVoltageEnabled;
  }
  return canopen::encode_statusword(state_, extra);
}

void EmulatedDrive::power_on(std::int64_t now_ns) noexcept {
  output_off();
  state_ = Cia402State::not_ready_to_switch_on;
  mode_ = 0;
  error_register_ = 0;
  controlword_ = previous_controlword_ = 0;
  heartbeat_ms_ = config_.heartbeat_period_ms;
  reset_communication(now_ns);
  // Transition 1 (self-test done): switch-on disabled.
  set_state(Cia402State::switch_on_disabled, now_ns);
}

void EmulatedDrive::reset_communication(std::int64_t now_ns) noexcept {
  nmt_ = NmtState::boot_up;
  emit(canopen::encode_heartbeat(node_id(), NmtState::boot_up), now_ns);
  nmt_ = NmtState::pre_operational;
  last_heartbeat_ns_ = now_ns;
  last_status_sent_ = 0xFFFF;
  rpdo_since_sync_ = false;
  syncs_without_rpdo_ = 0;
}

void EmulatedDrive::output_off() noexcept {
  active_current_ = 0.0;
  hw_.apply_current(0.0, false);
}

void EmulatedDrive::set_state(Cia402State s, std::int64_t now_ns) noexcept {
  if (s == state_) return;
  const bool was_enabled = state_ == Cia402State::operation_enabled;
  state_ = s;
  state_since_ns_ = now_ns;
  if (s == Cia402State::operation_enabled) {
    // The watchdog starts now: the master has N periods to prove it is there.
    last_sync_ns_ = now_ns;
    syncs_without_rpdo_ = 0;
    rpdo_since_sync_ = false;
  }
  if (was_enabled && s != Cia402State::quick_stop_active) output_off();
  if (s == Cia402State::quick_stop_active) {
    active_current_ = 0.0;  // the quick-stop "ramp" of a torque drive: torque to zero, stage on
    hw_.apply_current(0.0, true);
  }
  if (s == Cia402State::fault_reaction_active || s == Cia402State::fault || s == Cia402State::switch_on_disabled) {
    output_off();
  }
  send_status(now_ns);
}

void EmulatedDrive::send_emcy(std::uint16_t code, std::int64_t now_ns) noexcept {
  canopen::Emcy e;
  e.code = code;
  e.error_register = error_register_;
  last_emcy_ = code;
  ++counters_.emcy_sent;
  if (nmt_ != NmtState::stopped) emit(canopen::encode_emcy(node_id(), e), now_ns);
}

void EmulatedDrive::fault(std::uint16_t code, std::uint8_t reg, std::int64_t now_ns) noexcept {
  error_register_ = static_cast<std::uint8_t>(error_register_ | reg | canopen::error_register::kGeneric);
  output_off();
  set_state(Cia402State::fault_reaction_active, now_ns);
  send_emcy(code, now_ns);
}

void EmulatedDrive::inject_fault(std::uint16_t emcy_code, std::uint8_t error_register, std::int64_t now_ns) noexcept {
  fault(emcy_code, error_register, now_ns);
}

void EmulatedDrive::set_safe_torque_off(bool active, std::int64_t now_ns) noexcept {
  sto_ = active;
  if (active && state_ != Cia402State::fault && state_ != Cia402State::fault_reaction_active &&
      state_ != Cia402State::not_ready_to_switch_on)
    set_state(Cia402State::switch_on_disabled, now_ns);
}

void EmulatedDrive::send_status(std::int64_t now_ns) noexcept {
  if (nmt_ != NmtState::operational || !status_slot_.valid()) return;
  drivers::Frame f = drivers::make_frame(config_.can.status_tpdo.cob_id, {});
  f.len = config_.can.status_tpdo.length_bytes();
  canopen::write_slot(f, status_slot_, statusword());
  last_status_sent_ = statusword();
  last_status_ns_ = now_ns;
  emit(f, now_ns);
}

void EmulatedDrive::transmit(const drivers::Frame& f) noexcept {
  if (bus_.send(f) != drivers::IoResult::ok) ++counters_.tx_failed;
}

void EmulatedDrive::emit(const drivers::Frame& in, std::int64_t now_ns) noexcept {
  ++tx_count_;
  if (tx_faults_.drop_every != 0 && tx_count_ % tx_faults_.drop_every == 0) {
    ++counters_.tx_dropped;
    return;
  }
  drivers::Frame f = in;
  if (tx_faults_.corrupt_every != 0 && tx_count_ % tx_faults_.corrupt_every == 0) {
    f.len = f.len > 0 ? static_cast<std::uint8_t>(f.len - 1) : 1;
    ++counters_.tx_corrupted;
  }
  if (tx_faults_.delay_ns > 0) {
    if (delayed_size_ == kDelayCapacity) {  // a full delay line loses the oldest, like a stale buffer
      delayed_head_ = (delayed_head_ + 1) % kDelayCapacity;
      --delayed_size_;
      ++counters_.tx_dropped;
    }
    delayed_[(delayed_head_ + delayed_size_) % kDelayCapacity] = {now_ns + tx_faults_.delay_ns, f};
    ++delayed_size_;
    ++counters_.tx_delayed;
    return;
  }
  transmit(f);
}

void EmulatedDrive::flush_delayed(std::int64_t now_ns) noexcept {
  while (delayed_size_ > 0 && delayed_[delayed_head_].due_ns <= now_ns) {
    transmit(delayed_[delayed_head_].frame);
    delayed_head_ = (delayed_head_ + 1) % kDelayCapacity;
    --delayed_size_;
  }
}

void EmulatedDrive::step(std::int64_t now_ns) noexcept {
  last_step_ns_ = now_ns;
  drivers::Frame f;
  // Bounded: a flood cannot keep the drive from its timers.
  for (int i = 0; i < 1024 && bus_.receive(f) == drivers::IoResult::ok; ++i) on_frame(f, now_ns);

  // Automatic transitions.
  if (state_ == Cia402State::fault_reaction_active) set_state(Cia402State::fault, now_ns);
  if (state_ == Cia402State::quick_stop_active && now_ns - state_since_ns_ >= config_.quick_stop_ns) {
    set_state(Cia402State::switch_on_disabled, now_ns);
  }
  evaluate_controlword(now_ns);  // commands are levels: e.g. "switch on + enable operation" takes two steps

  // The watchdog: SYNC silence while enabled.
  if (state_ == Cia402State::operation_enabled && config_.sync_timeout_periods > 0 &&
      now_ns - last_sync_ns_ > static_cast<std::int64_t>(config_.sync_timeout_periods) * config_.sync_period_ns) {
    ++counters_.sync_timeouts;
    if (config_.sync_loss_reaction == SyncLossReaction::fault) {
      fault(canopen::emcy_code::kCommunication, canopen::error_register::kCommunication, now_ns);
    } else {
      set_state(Cia402State::switch_on_disabled, now_ns);
      send_emcy(canopen::emcy_code::kCommunication, now_ns);
    }
  }

  if (heartbeat_ms_ != 0 && nmt_ != NmtState::boot_up &&
      now_ns - last_heartbeat_ns_ >= static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000) {
    last_heartbeat_ns_ = now_ns;
    emit(canopen::encode_heartbeat(node_id(), nmt_), now_ns);
  }
  if (nmt_ == NmtState::operational &&
      (statusword() != last_status_sent_ ||
       (config_.status_event_ns > 0 && now_ns - last_status_ns_ >= config_.status_event_ns))) {
    send_status(now_ns);
  }
  flush_delayed(now_ns);
}

std::int64_t EmulatedDrive::next_due_ns() const noexcept {
  std::int64_t due = INT64_MAX;
  const auto at = [&due](std::int64_t t) { due = std::min(due, t); };
  // A transition step() would take now: the fault reaction's end, a controlword level not
  // yet acted on ("switch on + enable operation" takes two steps).
  if (state_ == Cia402State::fault_reaction_active) at(last_step_ns_);
  const canopen::Cia402Command cmd = canopen::decode_controlword(controlword_, previous_controlword_);
  if (state_ == Cia402State::fault ? cmd == canopen::Cia402Command::fault_reset
                                   : canopen::device_transition(state_, cmd) != state_) {
    at(last_step_ns_);
  }
  if (state_ == Cia402State::quick_stop_active) at(state_since_ns_ + config_.quick_stop_ns);
  if (state_ == Cia402State::operation_enabled && config_.sync_timeout_periods > 0) {
    at(last_sync_ns_ + static_cast<std::int64_t>(config_.sync_timeout_periods) * config_.sync_period_ns + 1);
  }
  if (heartbeat_ms_ != 0 && nmt_ != NmtState::boot_up) {
    at(last_heartbeat_ns_ + static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000);
  }
  if (nmt_ == NmtState::operational) {
    if (statusword() != last_status_sent_) at(last_step_ns_);
    if (config_.status_event_ns > 0) at(last_status_ns_ + config_.status_event_ns);
  }
  if (delayed_size_ > 0) at(delayed_[delayed_head_].due_ns);
  return due;
}

void EmulatedDrive::on_frame(const drivers::Frame& f, std::int64_t now_ns) noexcept {
  if (f.err()) return;  // bus errors concern the controller, not the application
  if (!f.is_standard_data()) {
    ++counters_.foreign;
    return;
  }
  const canopen::DriveConfig& c = config_.can;
  if (f.id == canopen::kNmtId) {
    on_nmt(f, now_ns);
  } else if (f.id == canopen::kSyncId) {
    canopen::SyncMessage m;
    if (canopen::decode_sync(f, m) != DecodeResult::ok) {
      ++counters_.malformed;
      return;
    }
    if (nmt_ == NmtState::operational) on_sync(now_ns, config_.latch_at_bus_time ? age_of(f) : 0);
  } else if (f.id == c.rpdo.cob_id) {
    if (nmt_ != NmtState::operational) return;
    const std::uint8_t expected = f.fd() ? drivers::fd_padded_len(c.rpdo.length_bytes()) : c.rpdo.length_bytes();
    if (f.len != expected || !rpdo_slot_.valid()) {
      ++counters_.malformed;  // CiA 301: a PDO of the wrong length is not processed
      return;
    }
    pending_raw_ = static_cast<std::int16_t>(canopen::read_slot_signed(f, rpdo_slot_));
    rpdo_since_sync_ = true;
    ++counters_.rpdos;
  } else if (f.id == c.control_rpdo.cob_id) {
    if (nmt_ != NmtState::operational) return;
    if (f.len != c.control_rpdo.length_bytes() || !control_slot_.valid()) {
      ++counters_.malformed;
      return;
    }
    on_controlword(static_cast<std::uint16_t>(canopen::read_slot(f, control_slot_)), now_ns);
  } else if (f.id == canopen::sdo_request_id(node_id())) {
    on_sdo(f, now_ns);
  } else {
    ++counters_.foreign;
  }
}

void EmulatedDrive::on_nmt(const drivers::Frame& f, std::int64_t now_ns) noexcept {
  canopen::NmtMessage m;
  if (canopen::decode_nmt(f, m) != DecodeResult::ok) {
    ++counters_.malformed;
    return;
  }
  if (!canopen::nmt_addresses(m, node_id())) return;
  switch (m.command) {
    case canopen::NmtCommand::start:
      nmt_ = NmtState::operational;
      last_status_sent_ = 0xFFFF;  // announce the statusword at once
      break;
    case canopen::NmtCommand::stop: nmt_ = NmtState::stopped; break;
    case canopen::NmtCommand::enter_pre_operational: nmt_ = NmtState::pre_operational; break;
    case canopen::NmtCommand::reset_node: power_on(now_ns); return;
    case canopen::NmtCommand::reset_communication: reset_communication(now_ns); return;
  }
  // Leaving operational while enabled: a real drive reacts as to a communication error.
  if (nmt_ != NmtState::operational && state_ == Cia402State::operation_enabled) {
    set_state(Cia402State::switch_on_disabled, now_ns);
  }
}

std::int64_t EmulatedDrive::age_of(const drivers::Frame& f) const noexcept {
  if (f.timestamp_ns <= 0) return 0;
  const std::int64_t age = drivers::frame_clock_ns() - f.timestamp_ns;
  // A clock step or a stale frame must not turn into a huge extrapolation: at most 10 periods.
  return std::clamp<std::int64_t>(age, 0, 10 * config_.sync_period_ns);
}

void EmulatedDrive::on_sync(std::int64_t now_ns, std::int64_t sync_age_ns) noexcept {
  ++counters_.syncs;
  last_sync_ns_ = now_ns;
  if (state_ == Cia402State::operation_enabled) {
    syncs_without_rpdo_ = rpdo_since_sync_ ? 0 : syncs_without_rpdo_ + 1;
    if (config_.sync_timeout_periods > 0 && syncs_without_rpdo_ >= config_.sync_timeout_periods) {
      ++counters_.rpdo_timeouts;
      if (config_.sync_loss_reaction == SyncLossReaction::fault) {
        fault(canopen::emcy_code::kRpdoTimeout, canopen::error_register::kCommunication, now_ns);
      } else {
        set_state(Cia402State::switch_on_disabled, now_ns);
        send_emcy(canopen::emcy_code::kRpdoTimeout, now_ns);
      }
    }
  }
  rpdo_since_sync_ = false;
  // Synchronous behaviour: the command received since the last SYNC acts now.
  if (state_ == Cia402State::operation_enabled && mode_ == static_cast<std::int8_t>(canopen::kModeCyclicSyncTorque)) {
    const double amps = canopen::raw_to_current(config_.can, pending_raw_);
    active_current_ = std::clamp(amps, -config_.current_limit, config_.current_limit);
    hw_.apply_current(active_current_, true);
  } else if (state_ == Cia402State::operation_enabled) {
    active_current_ = 0.0;
    hw_.apply_current(0.0, true);
  }
  if (!encoder_stuck_) latched_ = sync_age_ns > 0 ? hw_.position_counts_at_age(sync_age_ns) : hw_.position_counts();
  if (tpdo_slot_.valid()) {
    drivers::Frame f = drivers::make_frame(config_.can.tpdo.cob_id, {});
    f.len = config_.can.tpdo.length_bytes();
    canopen::write_slot(f, tpdo_slot_, static_cast<std::uint32_t>(latched_));
    emit(f, now_ns);
  }
}

void EmulatedDrive::on_controlword(std::uint16_t cw, std::int64_t now_ns) noexcept {
  ++counters_.controlwords;
  controlword_ = cw;
  evaluate_controlword(now_ns);
}

void EmulatedDrive::evaluate_controlword(std::int64_t now_ns) noexcept {
  const canopen::Cia402Command cmd = canopen::decode_controlword(controlword_, previous_controlword_);
  previous_controlword_ = controlword_;
  if (state_ == Cia402State::fault && cmd == canopen::Cia402Command::fault_reset) {
    error_register_ = 0;
    set_state(Cia402State::switch_on_disabled, now_ns);
    send_emcy(canopen::emcy_code::kNoError, now_ns);
    return;
  }
  const Cia402State next = canopen::device_transition(state_, cmd);
  // Under safe torque off the drive cannot leave switch on disabled (no power stage).
  if (sto_ && (next == Cia402State::ready_to_switch_on || next == Cia402State::switched_on ||
               next == Cia402State::operation_enabled || next == Cia402State::quick_stop_active))
    return;
  set_state(next, now_ns);
}

void EmulatedDrive::on_sdo(const drivers::Frame& f, std::int64_t now_ns) noexcept {
  if (nmt_ != NmtState::pre_operational && nmt_ != NmtState::operational) return;
  std::uint8_t node = 0;
  canopen::SdoRequest r;
  bool aborted = false;
  const DecodeResult d = canopen::decode_sdo_request(f, node, r, &aborted);
  if (aborted) return;  // the client gave up; expedited transfers leave nothing to clean up
  ++counters_.sdo_requests;
  canopen::SdoResponse resp;
  resp.index = static_cast<std::uint16_t>(drivers::get_le(f, 1, 2));
  resp.subindex = f.len > 3 ? f.data[3] : 0;
  auto abort = [&](std::uint32_t code) {
    resp.kind = canopen::SdoResponseKind::abort;
    resp.abort_code = code;
    ++counters_.sdo_aborts;
    emit(canopen::encode_sdo_response(node_id(), resp), now_ns);
  };
  if (d == DecodeResult::wrong_length) {
    ++counters_.malformed;
    return;  // not a valid SDO frame at all: no answer (the client's timeout handles it)
  }
  if (d != DecodeResult::ok) return abort(canopen::sdo_abort::kCommandSpecifier);

  // The object dictionary: (index, sub) -> size [bytes], writable, value.
  struct Entry {
    std::uint8_t size = 0;
    bool writable = false;
    std::uint32_t value = 0;
  };
  Entry e;
  bool exists = true;
  bool sub_ok = r.subindex == 0;
  const canopen::Identity& id = config_.can.identity;
  switch (r.index) {
    case obj::kDeviceType: e = {4, false, kDeviceTypeServo402}; break;
    case obj::kErrorRegister: e = {1, false, error_register_}; break;
    case obj::kHeartbeatProducer: e = {2, true, heartbeat_ms_}; break;
    case obj::kIdentity:
      sub_ok = r.subindex <= 4;
      switch (r.subindex) {
        case 0: e = {1, false, 4}; break;
        case obj::kIdentityVendor: e = {4, false, id.vendor_id}; break;
        case obj::kIdentityProduct: e = {4, false, id.product_code}; break;
        case obj::kIdentityRevision: e = {4, false, config_.revision}; break;
        default: e = {4, false, config_.serial}; break;
      }
      break;
    case obj::kControlword: e = {2, true, controlword_}; break;
    case obj::kStatusword: e = {2, false, statusword()}; break;
    case obj::kModesOfOperation:
    case obj::kModesDisplay: e = {1, r.index == obj::kModesOfOperation, static_cast<std::uint8_t>(mode_)}; break;
    case obj::kPositionActual: e = {4, false, static_cast<std::uint32_t>(latched_)}; break;
    case obj::kMotorRatedCurrent:
      e = {4, false, static_cast<std::uint32_t>(std::lround(config_.can.rated_current * 1000.0))};
      break;
    default:
      if (r.index == config_.can.current_object) {
        e = {2, true, static_cast<std::uint16_t>(pending_raw_)};
      } else {
        exists = false;
      }
  }
  if (!exists) return abort(canopen::sdo_abort::kNoObject);
  if (!sub_ok) return abort(canopen::sdo_abort::kNoSubindex);

  if (r.service == canopen::SdoService::upload) {
    resp.kind = canopen::SdoResponseKind::upload_data;
    resp.size = e.size;
    resp.value = e.value;
    emit(canopen::encode_sdo_response(node_id(), resp), now_ns);
    return;
  }
  if (!e.writable) return abort(canopen::sdo_abort::kReadOnly);
  if (r.size != e.size) {
    return abort(r.size > e.size ? canopen::sdo_abort::kTypeLengthHigh : canopen::sdo_abort::kTypeLengthLow);
  }
  switch (r.index) {
    case obj::kHeartbeatProducer:
      heartbeat_ms_ = static_cast<std::uint16_t>(r.value);
      last_heartbeat_ns_ = now_ns;
      break;
    case obj::kControlword: on_controlword(static_cast<std::uint16_t>(r.value), now_ns); break;
    case obj::kModesOfOperation: {
      const auto m = static_cast<std::int8_t>(r.value);
      if (m != 0 && m != static_cast<std::int8_t>(canopen::kModeCyclicSyncTorque)) {
        return abort(canopen::sdo_abort::kInvalidValue);
      }
      mode_ = m;
      break;
    }
    default:  // the current object
      pending_raw_ = static_cast<std::int16_t>(r.value);
      break;
  }
  resp.kind = canopen::SdoResponseKind::download_done;
  emit(canopen::encode_sdo_response(node_id(), resp), now_ns);
}

}  // namespace pkmd::sim
