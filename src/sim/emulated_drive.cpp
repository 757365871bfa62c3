// SPDX-License-Identifier: Apache-2.0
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
namespace abort_code = canopen::sdo_abort;

namespace {

constexpr std::uint32_t kCobInvalid = 0x80000000U;  // COB-ID bit 31: PDO not valid
constexpr std::uint16_t kRpdoComm = 0x1400, kRpdoMap = 0x1600, kTpdoComm = 0x1800, kTpdoMap = 0x1A00;
constexpr std::uint16_t kConsumerHeartbeat = 0x1016;
constexpr std::uint16_t kCycle = 0x1006;
constexpr std::uint16_t kAbortConnection = 0x6007;
constexpr std::uint16_t kMaxTorque = 0x6072, kMaxCurrent = 0x6073, kTorqueActual = 0x6077;

const canopen::Eds& eds_of(const EmulatedDriveConfig& c) {
  return c.eds ? *c.eds : canopen::builtin_eds(canopen::BuiltinEds::emulated_a);
}

std::uint32_t mapping_word(const canopen::PdoEntry& e) {
  return static_cast<std::uint32_t>(e.index) << 16 | static_cast<std::uint32_t>(e.subindex) << 8 | e.bits;
}
canopen::PdoEntry entry_of(std::uint32_t w) {
  return {static_cast<std::uint16_t>(w >> 16), static_cast<std::uint8_t>(w >> 8), static_cast<std::uint8_t>(w)};
}
// The size of a dummy's data type (CiA 301 §7.4.7.1): 0x0002/0x0005 8, 0x0003/0x0006 16, 0x0004/0x0007 32.
std::uint8_t dummy_bits(std::uint16_t index) {
  switch (index) {
    case 0x0002:
    case 0x0005: return 8;
    case 0x0003:
    case 0x0006: return 16;
    case 0x0004:
    case 0x0007: return 32;
    default: return 0;
  }
}
bool sync_type(std::uint8_t t) { return t <= 240; }

}  // namespace

EmulatedDrive::EmulatedDrive(const EmulatedDriveConfig& config, DriveHardware& hw, drivers::Transport& bus) noexcept
    : config_(config), hw_(hw), bus_(bus), od_(eds_of(config), config.can.node_id), sdo_(config.can.node_id) {
  for (std::size_t n = 0; n < kMaxPdos; ++n) {
    const auto i = static_cast<std::uint16_t>(n);
    rpdos_[n].comm = static_cast<std::uint16_t>(kRpdoComm + i);
    rpdos_[n].map = static_cast<std::uint16_t>(kRpdoMap + i);
    rpdos_[n].present = od_.find(rpdos_[n].comm, 1) != nullptr && od_.find(rpdos_[n].map, 0) != nullptr;
    tpdos_[n].comm = static_cast<std::uint16_t>(kTpdoComm + i);
    tpdos_[n].map = static_cast<std::uint16_t>(kTpdoMap + i);
    tpdos_[n].present = od_.find(tpdos_[n].comm, 1) != nullptr && od_.find(tpdos_[n].map, 0) != nullptr;
  }
  current_object_ = od_.find(obj::kTargetCurrent, 0) != nullptr ? obj::kTargetCurrent : obj::kTargetTorque;
  // What the plant's serial numbering and the rig's power-on heartbeat make of this drive.
  if (OdEntry* e = od_.find(obj::kIdentity, obj::kIdentitySerial)) e->power_on = config_.serial;
  if (OdEntry* e = od_.find(obj::kIdentity, obj::kIdentityRevision)) e->power_on = config_.revision;
  if (OdEntry* e = od_.find(obj::kHeartbeatProducer, 0); e != nullptr && config_.heartbeat_period_ms != 0)
    e->power_on = config_.heartbeat_period_ms;
  if (config_.preconfigured) store_preconfigured_layout();
  od_.reset_to_defaults();
}

void EmulatedDrive::store_preconfigured_layout() noexcept {
  const canopen::DriveConfig& c = config_.can;
  const auto store = [&](std::uint16_t index, std::uint8_t sub, std::int64_t v) {
    if (OdEntry* e = od_.find(index, sub)) e->power_on = v;
  };
  const auto put = [&](Pdo* p, const canopen::PdoMapping& m, std::uint8_t type, std::int64_t event_ms) {
    if (p == nullptr || !p->present) return;
    store(p->comm, 1, m.used() ? m.cob_id : (kCobInvalid | m.cob_id));
    store(p->comm, 2, type);
    store(p->comm, 5, event_ms);
    store(p->map, 0, m.count);
    for (std::uint8_t i = 0; i < canopen::kMaxPdoEntries; ++i)
      store(p->map, static_cast<std::uint8_t>(i + 1), i < m.count ? mapping_word(m.entries[i]) : 0);
  };
  put(&tpdos_[0], c.tpdo, 1, 0);
  put(&tpdos_[1], c.status_tpdo, 255, config_.status_event_ns / 1'000'000);
  put(&rpdos_[0], c.rpdo, 1, 0);
  put(&rpdos_[1], c.control_rpdo, 255, 0);
  for (std::size_t n = 2; n < kMaxPdos; ++n) {
    if (rpdos_[n].present) store(rpdos_[n].comm, 1, kCobInvalid | (od_.find(rpdos_[n].comm, 1)->power_on & 0x7FF));
    if (tpdos_[n].present) store(tpdos_[n].comm, 1, kCobInvalid | (od_.find(tpdos_[n].comm, 1)->power_on & 0x7FF));
  }
}

EmulatedDrive::Pdo* EmulatedDrive::pdo_of(std::uint16_t index) noexcept {
  for (std::size_t n = 0; n < kMaxPdos; ++n) {
    if (index == rpdos_[n].comm || index == rpdos_[n].map) return rpdos_[n].present ? &rpdos_[n] : nullptr;
    if (index == tpdos_[n].comm || index == tpdos_[n].map) return tpdos_[n].present ? &tpdos_[n] : nullptr;
  }
  return nullptr;
}

void EmulatedDrive::rebuild_pdos() noexcept {
  for (auto* set : {&rpdos_, &tpdos_}) {
    for (Pdo& p : *set) {
      if (!p.present) continue;
      const std::uint32_t cob = od_.get(p.comm, 1);
      const bool was_valid = p.valid;
      p.valid = (cob & kCobInvalid) == 0;
      p.cob_id = cob & 0x7FFU;
      p.type = static_cast<std::uint8_t>(od_.get(p.comm, 2));
      p.inhibit_ns = od_.find(p.comm, 3) != nullptr ? static_cast<std::int64_t>(od_.get(p.comm, 3)) * 100'000 : 0;
      p.event_ns = od_.find(p.comm, 5) != nullptr ? static_cast<std::int64_t>(od_.get(p.comm, 5)) * 1'000'000 : 0;
      p.mapping = {};
      p.mapping.cob_id = p.cob_id;
      const auto count = static_cast<std::uint8_t>(std::min<std::uint32_t>(od_.get(p.map, 0), canopen::kMaxPdoEntries));
      for (std::uint8_t i = 1; i <= count; ++i) p.mapping.add(entry_of(od_.get(p.map, i)));
      if (!p.valid || !was_valid) {
        p.seen = false;
        p.sent = false;
        p.pending = false;
        p.syncs = 0;
      }
    }
  }
}

void EmulatedDrive::rebuild_consumers() noexcept {
  for (std::size_t i = 0; i < kMaxConsumers; ++i) {
    Consumer& c = consumers_[i];
    const std::uint32_t v = od_.get(kConsumerHeartbeat, static_cast<std::uint8_t>(i + 1));
    const auto node = static_cast<std::uint8_t>((v >> 16) & 0x7FU);
    const std::int64_t timeout = static_cast<std::int64_t>(v & 0xFFFFU) * 1'000'000;
    if (node != c.node || timeout != c.timeout_ns) c = {node, timeout, 0, false, false};
  }
}

std::uint16_t EmulatedDrive::statusword() const noexcept {
  std::uint16_t extra = local_ ? 0 : canopen::statusword::kRemote;
  // CST: the target is used while operation is enabled in the mode and the bus has control.
  if (state_ == Cia402State::operation_enabled && mode_ == static_cast<std::int8_t>(canopen::kModeCyclicSyncTorque) &&
      !local_)
    extra |= canopen::statusword::kTargetUsed;
  if (state_ == Cia402State::ready_to_switch_on || state_ == Cia402State::switched_on ||
      state_ == Cia402State::operation_enabled || state_ == Cia402State::quick_stop_active) {
    extra |= canopen::statusword::kVoltageEnabled;
  }
  return canopen::encode_statusword(state_, extra);
}

void EmulatedDrive::refresh_live() noexcept {
  od_.set(obj::kStatusword, 0, statusword());
  od_.set(obj::kModesDisplay, 0, static_cast<std::uint8_t>(mode_));
  od_.set(obj::kPositionActual, 0, static_cast<std::uint32_t>(latched_));
  od_.set(obj::kErrorRegister, 0, error_register_);
  if (od_.find(kTorqueActual, 0) != nullptr) {
    const double rated = static_cast<double>(od_.get(obj::kMotorRatedCurrent, 0)) * 1e-3;
    const double pm = rated > 0.0 ? std::clamp(active_current_ / rated * 1000.0, -32767.0, 32767.0) : 0.0;
    od_.set(kTorqueActual, 0, static_cast<std::uint16_t>(static_cast<std::int16_t>(std::lround(pm))));
  }
}

void EmulatedDrive::power_on(std::int64_t now_ns) noexcept {
  output_off();
  state_ = Cia402State::not_ready_to_switch_on;
  error_register_ = 0;
  controlword_ = previous_controlword_ = 0;
  od_.reset_to_defaults();
  mode_ = static_cast<std::int8_t>(od_.get_integer(obj::kModesOfOperation, 0));
  active_current_ = 0.0;
  reset_communication(now_ns);
  // Transition 1 (self-test done): switch-on disabled.
  set_state(Cia402State::switch_on_disabled, now_ns);
}

void EmulatedDrive::reset_communication(std::int64_t now_ns) noexcept {
  od_.reset_communication_area();
  heartbeat_ms_ = static_cast<std::uint16_t>(od_.get(obj::kHeartbeatProducer, 0));
  rebuild_pdos();
  for (Pdo& p : rpdos_) p.seen = false;
  for (Consumer& c : consumers_) c = {};
  rebuild_consumers();
  sdo_.reset();
  nmt_ = NmtState::boot_up;
  emit(canopen::encode_heartbeat(node_id(), NmtState::boot_up), now_ns);
  nmt_ = NmtState::pre_operational;
  last_heartbeat_ns_ = now_ns;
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
  run_event_tpdos(now_ns);  // the statusword changed: its event TPDO goes out now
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

void EmulatedDrive::connection_lost(std::uint16_t emcy, std::int64_t now_ns) noexcept {
  // CiA 402 0x6007: what the drive does when the master's connection is gone.
  const std::int64_t option = od_.find(kAbortConnection, 0) != nullptr ? od_.get_integer(kAbortConnection, 0) : 1;
  const bool powered = state_ == Cia402State::ready_to_switch_on || state_ == Cia402State::switched_on ||
                       state_ == Cia402State::operation_enabled || state_ == Cia402State::quick_stop_active;
  if (option == 1 && state_ != Cia402State::fault && state_ != Cia402State::fault_reaction_active) {
    return fault(emcy, canopen::error_register::kCommunication, now_ns);
  }
  error_register_ = static_cast<std::uint8_t>(error_register_ | canopen::error_register::kCommunication);
  if (option == 2 && powered) set_state(Cia402State::switch_on_disabled, now_ns);
  if (option == 3 && state_ == Cia402State::operation_enabled) set_state(Cia402State::quick_stop_active, now_ns);
  send_emcy(emcy, now_ns);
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

bool EmulatedDrive::pack_tpdo(const Pdo& p, Frame& f) noexcept {
  refresh_live();
  f = drivers::make_frame(p.cob_id, {});
  const std::uint8_t len = p.mapping.length_bytes();
  if (len > drivers::kClassicalMaxLen) return false;  // refused at the count write already
  f.len = len;
  std::uint8_t offset = 0;
  for (const canopen::PdoEntry& e : p.mapping.view()) {
    const std::uint8_t bytes = e.bits / 8;
    if (!e.is_dummy()) drivers::put_le(f, offset, bytes, od_.get(e.index, e.subindex));
    offset = static_cast<std::uint8_t>(offset + bytes);
  }
  return true;
}

void EmulatedDrive::send_tpdo(Pdo& p, std::int64_t now_ns) noexcept {
  Frame f;
  if (!pack_tpdo(p, f)) return;
  p.last = f;
  p.sent = true;
  p.pending = false;
  p.last_ns = now_ns;
  emit(f, now_ns);
}

void EmulatedDrive::run_event_tpdos(std::int64_t now_ns) noexcept {
  if (nmt_ != NmtState::operational) return;
  for (Pdo& p : tpdos_) {
    if (!p.valid || p.mapping.count == 0 || sync_type(p.type)) continue;
    Frame f;
    if (!pack_tpdo(p, f)) continue;
    const bool changed =
        !p.sent || f.len != p.last.len || !std::equal(f.data.begin(), f.data.begin() + f.len, p.last.data.begin());
    const bool timer = p.event_ns > 0 && now_ns - p.last_ns >= p.event_ns;
    if (!changed && !timer && !p.pending) continue;
    if (p.sent && p.inhibit_ns > 0 && now_ns - p.last_ns < p.inhibit_ns) {
      p.pending = p.pending || changed;  // sent when the inhibit time is over
      continue;
    }
    send_tpdo(p, now_ns);
  }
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

std::int64_t EmulatedDrive::sync_period_ns() const noexcept {
  const std::uint32_t us = od_.get(kCycle, 0);
  return us != 0 ? static_cast<std::int64_t>(us) * 1000 : config_.sync_period_ns;
}

void EmulatedDrive::step(std::int64_t now_ns) noexcept {
  last_step_ns_ = now_ns;
  now_ns_ = now_ns;
  drivers::Frame f;
  // Bounded: a flood cannot keep the drive from its timers.
  for (int i = 0; i < 1024 && bus_.receive(f) == drivers::IoResult::ok; ++i) on_frame(f, now_ns);

  // Automatic transitions.
  if (state_ == Cia402State::fault_reaction_active) set_state(Cia402State::fault, now_ns);
  if (state_ == Cia402State::quick_stop_active && now_ns - state_since_ns_ >= config_.quick_stop_ns) {
    set_state(Cia402State::switch_on_disabled, now_ns);
  }
  evaluate_controlword(now_ns);  // commands are levels: e.g. "switch on + enable operation" takes two steps

  // The manufacturer's watchdog: SYNC silence while enabled.
  if (state_ == Cia402State::operation_enabled && config_.sync_timeout_periods > 0 &&
      now_ns - last_sync_ns_ > static_cast<std::int64_t>(config_.sync_timeout_periods) * sync_period_ns()) {
    ++counters_.sync_timeouts;
    if (config_.sync_loss_reaction == SyncLossReaction::fault) {
      fault(canopen::emcy_code::kCommunication, canopen::error_register::kCommunication, now_ns);
    } else {
      set_state(Cia402State::switch_on_disabled, now_ns);
      send_emcy(canopen::emcy_code::kCommunication, now_ns);
    }
  }
  // The consumer heartbeat (CiA 301: monitoring starts with the first heartbeat received).
  if (nmt_ == NmtState::pre_operational || nmt_ == NmtState::operational) {
    for (Consumer& c : consumers_) {
      if (c.node == 0 || c.timeout_ns == 0 || !c.seen || c.lost || now_ns - c.last_ns <= c.timeout_ns) continue;
      c.lost = true;
      ++counters_.heartbeat_losses;
      connection_lost(canopen::emcy_code::kHeartbeat, now_ns);
    }
  }
  // The RPDO deadline (0x14xx:5), armed by the first RPDO after the PDO became valid.
  if (nmt_ == NmtState::operational) {
    for (Pdo& p : rpdos_) {
      if (!p.valid || !p.seen || p.event_ns <= 0 || now_ns - p.last_ns <= p.event_ns) continue;
      p.seen = false;  // re-armed by the next RPDO
      ++counters_.rpdo_timeouts;
      connection_lost(canopen::emcy_code::kRpdoTimeout, now_ns);
    }
  }

  if (heartbeat_ms_ != 0 && nmt_ != NmtState::boot_up &&
      now_ns - last_heartbeat_ns_ >= static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000) {
    last_heartbeat_ns_ = now_ns;
    emit(canopen::encode_heartbeat(node_id(), nmt_), now_ns);
  }
  if (Frame abort; sdo_.poll(now_ns, abort)) emit(abort, now_ns);  // a segmented transfer left open
  run_event_tpdos(now_ns);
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
    at(last_sync_ns_ + static_cast<std::int64_t>(config_.sync_timeout_periods) * sync_period_ns() + 1);
  }
  if (heartbeat_ms_ != 0 && nmt_ != NmtState::boot_up) {
    at(last_heartbeat_ns_ + static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000);
  }
  for (const Consumer& c : consumers_)
    if (c.node != 0 && c.timeout_ns != 0 && c.seen && !c.lost) at(c.last_ns + c.timeout_ns + 1);
  if (nmt_ == NmtState::operational) {
    for (const Pdo& p : rpdos_)
      if (p.valid && p.seen && p.event_ns > 0) at(p.last_ns + p.event_ns + 1);
    for (const Pdo& p : tpdos_) {
      if (!p.valid || sync_type(p.type)) continue;
      if (p.event_ns > 0) at(p.last_ns + p.event_ns);
      if (p.pending) at(p.last_ns + p.inhibit_ns);
    }
    // A statusword that changed since its TPDO went out (a state entered in on_frame).
    const std::uint16_t sw = statusword();
    for (const Pdo& p : tpdos_) {
      if (!p.valid || sync_type(p.type) || !p.sent) continue;
      for (std::size_t i = 0, off = 0; i < p.mapping.count; off += p.mapping.entries[i].bits / 8, ++i)
        if (p.mapping.entries[i].index == obj::kStatusword && drivers::get_le(p.last, off, 2) != sw) at(last_step_ns_);
    }
  }
  if (delayed_size_ > 0) at(delayed_[delayed_head_].due_ns);
  return due;
}

void EmulatedDrive::on_frame(const drivers::Frame& f, std::int64_t now_ns) noexcept {
  now_ns_ = now_ns;
  if (f.err()) return;  // bus errors concern the controller, not the application
  if (!f.is_standard_data()) {
    ++counters_.foreign;
    return;
  }
  if (f.id == canopen::kNmtId) return on_nmt(f, now_ns);
  if (f.id == canopen::kSyncId) {
    canopen::SyncMessage m;
    if (canopen::decode_sync(f, m) != DecodeResult::ok) {
      ++counters_.malformed;
      return;
    }
    if (nmt_ == NmtState::operational) on_sync(now_ns, config_.latch_at_bus_time ? age_of(f) : 0);
    return;
  }
  if (f.id == canopen::sdo_request_id(node_id())) {
    if (nmt_ != NmtState::pre_operational && nmt_ != NmtState::operational) return;
    ++counters_.sdo_requests;
    Frame response;
    const std::uint32_t aborts = sdo_.aborts_sent(), malformed = sdo_.malformed();
    if (sdo_.on_request(f, *this, now_ns, response)) emit(response, now_ns);
    counters_.sdo_aborts += sdo_.aborts_sent() - aborts;
    counters_.malformed += sdo_.malformed() - malformed;
    return;
  }
  if (canopen::function_of(f.id) == canopen::kHeartbeatBase) return on_heartbeat(f, now_ns);
  for (Pdo& p : rpdos_) {
    if (p.valid && f.id == p.cob_id) return on_rpdo(p, f, now_ns);
  }
  ++counters_.foreign;
}

void EmulatedDrive::on_heartbeat(const drivers::Frame& f, std::int64_t now_ns) noexcept {
  std::uint8_t node = 0;
  NmtState s = NmtState::boot_up;
  if (canopen::decode_heartbeat(f, node, s) != DecodeResult::ok) {
    ++counters_.foreign;  // another node's, or not a heartbeat: none of ours to judge
    return;
  }
  bool consumed = false;
  for (Consumer& c : consumers_) {
    if (c.node == 0 || c.node != node) continue;
    consumed = true;
    c.seen = true;
    c.last_ns = now_ns;
    c.lost = false;  // monitoring resumes (the loss stays latched in the drive's fault)
  }
  if (!consumed) ++counters_.foreign;
}

void EmulatedDrive::on_rpdo(Pdo& p, const drivers::Frame& f, std::int64_t now_ns) noexcept {
  if (nmt_ != NmtState::operational) return;
  const std::uint8_t len = p.mapping.length_bytes();
  const std::uint8_t expected = f.fd() ? drivers::fd_padded_len(len) : len;
  if (f.len != expected || p.mapping.count == 0) {
    ++counters_.malformed;  // CiA 301: a PDO of the wrong length is not processed
    ++counters_.pdo_length_errors;
    return;
  }
  p.seen = true;
  p.last_ns = now_ns;
  std::uint8_t offset = 0;
  bool current = false;
  for (const canopen::PdoEntry& e : p.mapping.view()) {
    const std::uint8_t bytes = e.bits / 8;
    if (!e.is_dummy()) {
      const std::uint32_t raw = drivers::get_le(f, offset, bytes);
      if (e.index == obj::kControlword) {
        od_.set(e.index, e.subindex, raw);
        on_controlword(static_cast<std::uint16_t>(raw), now_ns);
      } else if (e.index == obj::kModesOfOperation) {
        const auto m = static_cast<std::int8_t>(raw);
        if (m == 0 || m == static_cast<std::int8_t>(canopen::kModeCyclicSyncTorque)) {
          od_.set(e.index, e.subindex, raw);
          mode_ = m;
        }
      } else {
        od_.set(e.index, e.subindex, raw);
        current = current || e.index == current_object_;
      }
    }
    offset = static_cast<std::uint8_t>(offset + bytes);
  }
  if (current) {
    rpdo_since_sync_ = true;
    ++counters_.rpdos;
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
      for (Pdo& p : tpdos_) p.sent = false;  // announce the event TPDOs at once
      for (Pdo& p : rpdos_) p.seen = false;  // the RPDO deadline is armed by the next RPDO
      break;
    case canopen::NmtCommand::stop: nmt_ = NmtState::stopped; break;
    case canopen::NmtCommand::enter_pre_operational: nmt_ = NmtState::pre_operational; break;
    case canopen::NmtCommand::reset_node: power_on(now_ns); return;
    case canopen::NmtCommand::reset_communication:
      if (state_ == Cia402State::operation_enabled) set_state(Cia402State::switch_on_disabled, now_ns);
      reset_communication(now_ns);
      return;
  }
  // Leaving operational while enabled: a real drive reacts as to a communication error.
  if (nmt_ != NmtState::operational && state_ == Cia402State::operation_enabled) {
    set_state(Cia402State::switch_on_disabled, now_ns);
  }
  run_event_tpdos(now_ns);
}

std::int64_t EmulatedDrive::age_of(const drivers::Frame& f) const noexcept {
  if (f.timestamp_ns <= 0) return 0;
  const std::int64_t age = drivers::frame_clock_ns() - f.timestamp_ns;
  // A clock step or a stale frame must not turn into a huge extrapolation: at most 10 periods.
  return std::clamp<std::int64_t>(age, 0, 10 * config_.sync_period_ns);
}

double EmulatedDrive::commanded_amps() const noexcept {
  double amps = 0.0;
  double limit = config_.current_limit;
  const double rated = static_cast<double>(od_.get(obj::kMotorRatedCurrent, 0)) * 1e-3;  // [A]
  const auto raw = static_cast<double>(static_cast<std::int16_t>(od_.get(current_object_, 0)));
  if (current_object_ == obj::kTargetCurrent) {
    amps = raw * 1e-3;
  } else {
    amps = raw * 1e-3 * rated;
  }
  for (std::uint16_t l : {kMaxTorque, kMaxCurrent})
    if (od_.find(l, 0) != nullptr) limit = std::min(limit, static_cast<double>(od_.get(l, 0)) * 1e-3 * rated);
  return std::clamp(amps, -limit, limit);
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
  if (state_ == Cia402State::operation_enabled && mode_ == static_cast<std::int8_t>(canopen::kModeCyclicSyncTorque) &&
      !local_) {
    active_current_ = commanded_amps();
    hw_.apply_current(active_current_, true);
  } else if (state_ == Cia402State::operation_enabled) {
    active_current_ = 0.0;
    hw_.apply_current(0.0, true);
  }
  if (!encoder_stuck_) latched_ = sync_age_ns > 0 ? hw_.position_counts_at_age(sync_age_ns) : hw_.position_counts();
  for (Pdo& p : tpdos_) {
    if (!p.valid || p.mapping.count == 0 || !sync_type(p.type)) continue;
    if (p.type == 0) {  // acyclic synchronous: on SYNC, when the data changed
      Frame f;
      if (pack_tpdo(p, f) &&
          (!p.sent || f.len != p.last.len || !std::equal(f.data.begin(), f.data.begin() + f.len, p.last.data.begin())))
        send_tpdo(p, now_ns);
      continue;
    }
    if (++p.syncs >= p.type) {
      p.syncs = 0;
      send_tpdo(p, now_ns);
    }
  }
}

void EmulatedDrive::on_controlword(std::uint16_t cw, std::int64_t now_ns) noexcept {
  ++counters_.controlwords;
  if (local_) return;  // not the bus's to command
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

// --- the SDO server's view of the dictionary ---

std::uint32_t EmulatedDrive::sdo_read(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out,
                                      std::size_t& len) noexcept {
  refresh_live();
  return od_.read(index, sub, out, len);
}

std::uint32_t EmulatedDrive::check_mapping(const Pdo& p, bool rx, std::uint8_t count) const noexcept {
  std::uint32_t bits = 0;
  for (std::uint8_t i = 1; i <= count; ++i) {
    const canopen::PdoEntry e = entry_of(od_.get(p.map, i));
    bits += e.bits;
    if (dummy_bits(e.index) != 0) {
      // Dummies fill RPDOs only (CiA 301 §7.4.7.1): a TPDO has nothing to send for one.
      if (!rx || e.bits != dummy_bits(e.index) || e.subindex != 0) return abort_code::kNotMappable;
      continue;
    }
    const OdEntry* o = od_.find(e.index, e.subindex);
    if (o == nullptr) return abort_code::kNoObject;
    if (!o->mappable || o->bits() != e.bits || (rx ? !canopen::writable(o->access) : !canopen::readable(o->access)))
      return abort_code::kNotMappable;
  }
  return bits > 8U * drivers::kClassicalMaxLen ? abort_code::kPdoLength : 0;
}

std::uint32_t EmulatedDrive::check_pdo_write(std::uint16_t index, std::uint8_t sub, std::uint32_t raw) const noexcept {
  const Pdo* p = const_cast<EmulatedDrive*>(this)->pdo_of(index);
  if (p == nullptr) return 0;
  const bool rx = index < kTpdoComm;
  const bool valid = (od_.get(p->comm, 1) & kCobInvalid) == 0;
  if (index == p->comm) {
    if (sub == 1) {
      const bool enable = (raw & kCobInvalid) == 0;
      const std::uint32_t id = raw & 0x7FFU;
      // CiA 301: the identifier of a valid PDO cannot change; 29-bit frames are not supported.
      if ((raw & 0x20000000U) != 0 || (raw & 0x1FFFF800U) != 0) return abort_code::kInvalidValue;
      if (enable && valid && id != (od_.get(p->comm, 1) & 0x7FFU)) return abort_code::kInvalidValue;
      // The identifiers CiA 301 reserves (NMT, TIME, SDO, LSS, NMT error control: CANopenNode's
      // restricted set).
      // SYNC (0x080) and the EMCY range (0x081..0x0FF) besides.
      const bool restricted = id <= 0x0FF || (id >= 0x101 && id <= 0x180) || (id >= 0x581 && id <= 0x5FF) ||
                              (id >= 0x601 && id <= 0x67F) || (id >= 0x6E0 && id <= 0x6FF) || id >= 0x701;
      if (enable && restricted) return abort_code::kInvalidValue;
      if (enable && !valid) {
        const auto count = static_cast<std::uint8_t>(od_.get(p->map, 0));
        if (const std::uint32_t a = check_mapping(*p, rx, count)) return a;
      }
    }
    if (sub == 2 && !(raw <= 240 || raw == 254 || raw == 255)) return abort_code::kInvalidValue;
    if (sub == 3 && valid) return abort_code::kInvalidValue;  // the inhibit time only while not valid
    return 0;
  }
  // Mapping (CiA 301 §7.5.2.36): only while the PDO is not valid; entries only while the count is 0.
  if (valid) return abort_code::kUnsupportedAccess;
  if (sub == 0) {
    if (raw > canopen::kMaxPdoEntries) return abort_code::kPdoLength;
    return check_mapping(*p, rx, static_cast<std::uint8_t>(raw));
  }
  if (od_.get(p->map, 0) != 0) return abort_code::kUnsupportedAccess;
  if (raw == 0) return 0;  // an empty entry
  const canopen::PdoEntry e = entry_of(raw);
  if (dummy_bits(e.index) != 0) return rx && e.bits == dummy_bits(e.index) ? 0 : abort_code::kNotMappable;
  const OdEntry* o = od_.find(e.index, e.subindex);
  if (o == nullptr) return abort_code::kNoObject;
  if (!o->mappable || o->bits() != e.bits || (rx ? !canopen::writable(o->access) : !canopen::readable(o->access)))
    return abort_code::kNotMappable;
  return 0;
}

std::uint32_t EmulatedDrive::sdo_write(std::uint16_t index, std::uint8_t sub,
                                       std::span<const std::uint8_t> data) noexcept {
  std::uint32_t raw = 0;
  if (const std::uint32_t a = od_.check_write(index, sub, data, raw)) return a;
  if (const std::uint32_t a = check_pdo_write(index, sub, raw)) return a;
  if (index == obj::kModesOfOperation) {
    const auto m = static_cast<std::int8_t>(raw);
    if (m != 0 && m != static_cast<std::int8_t>(canopen::kModeCyclicSyncTorque)) return abort_code::kInvalidValue;
  }
  if (index == kAbortConnection) {
    const auto v = static_cast<std::int16_t>(raw);
    if (v < 0 || v > 3) return abort_code::kInvalidValue;  // no manufacturer-specific (negative) options
  }
  // CiA 301 §7.5.2.22: the SYNC counter overflow changes only while 0x1006 is 0.
  if (index == canopen::object::kSyncCounterOverflow && od_.get(kCycle, 0) != 0) return abort_code::kDeviceState;
  od_.store(index, sub, data);
  after_write(index, sub, now_ns_);
  return 0;
}

void EmulatedDrive::after_write(std::uint16_t index, std::uint8_t sub, std::int64_t now_ns) noexcept {
  (void)sub;
  switch (index) {
    case obj::kHeartbeatProducer:
      heartbeat_ms_ = static_cast<std::uint16_t>(od_.get(index, 0));
      last_heartbeat_ns_ = now_ns;
      return;
    case obj::kControlword: return on_controlword(static_cast<std::uint16_t>(od_.get(index, 0)), now_ns);
    case obj::kModesOfOperation: mode_ = static_cast<std::int8_t>(od_.get_integer(index, 0)); return;
    case kConsumerHeartbeat: return rebuild_consumers();
    default:
      if (pdo_of(index) != nullptr) rebuild_pdos();
      return;
  }
}

}  // namespace pkmd::sim
