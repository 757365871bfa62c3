// SPDX-License-Identifier: Apache-2.0
#include "pkmd/sim/plant_rig.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "pkmd/canopen/emcy.hpp"

namespace pkmd::sim {

const char* to_string(RigClock c) noexcept {
  switch (c) {
    case RigClock::lockstep: return "lockstep";
    case RigClock::wall: return "wall";
  }
  return "unknown";
}

std::vector<drivers::CanFilter> drive_receive_filters(const canopen::DriveConfig& d) {
  return {{0x000, 0x7FF},                                                                       // NMT
          {0x080, 0x7FF},                                                                       // SYNC
          {d.rpdo.cob_id, 0x7FF}, {d.control_rpdo.cob_id, 0x7FF}, {0x600U + d.node_id, 0x7FF},  // SDO requests
          {0x700, 0x780}};  // heartbeats: the master's, which the drive consumes
}

std::int32_t PlantRig::Axis::counts_of(double q) const {
  // Quantised, plus the scheduled encoder jumps (wrapping as a 32-bit position counter does).
  const auto counts = static_cast<std::int64_t>(std::lround(q / rig->plant_.drives().encoder_resolution)) +
                      rig->fault_state_[static_cast<std::size_t>(index)].encoder_offset;
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(counts));
}

// The truth at this instant (the plant has not advanced since SYNC).
std::int32_t PlantRig::Axis::position_counts() { return counts_of(rig->plant_.q()(index)); }

std::int32_t PlantRig::Axis::position_counts_at_age(std::int64_t sync_age_ns) {
  // Wall clock: the plant stands at advanced_to_ns_ (a period boundary); the SYNC arrived at
  // step_now - age. Within the few periods a late process spans, the strut moves at its
  // current speed (the acceleration term is below 0.1 mm for 4 ms at 10 m/s^2).
  const PlantRig& r = *rig;
  const double dt = static_cast<double>(r.step_now_ns_ - sync_age_ns - r.advanced_to_ns_) * 1e-9;
  return counts_of(r.plant_.q()(index) + r.plant_.q_dot()(index) * dt);
}

PlantRig::PlantRig(const Machine& nominal, const PlantConfig& plant, const canopen::BusLayout& layout,
                   std::vector<drivers::Transport*> transports, const RigOptions& options)
    : options_(options), plant_(nominal, plant, plant.initial_pose.value_or(nominal.home_pose)) {
  period_ns_ = static_cast<std::int64_t>(std::llround(options.period * 1e9));
  for (std::size_t j = 0; j < layout.drives.size() && j < transports.size() && j < axes_.size(); ++j) {
    axes_[j].rig = this;
    axes_[j].index = static_cast<int>(j);
    sim::EmulatedDriveConfig c;
    c.can = layout.drives[j];
    if (j < layout.commissioning.size()) c.eds = layout.commissioning[j].eds_data;
    // As from its vendor: the EDS's PDO defaults, which pkmd's start-up must remap.
    c.preconfigured = false;
    c.sync_period_ns = period_ns_;
    c.sync_timeout_periods = options.sync_timeout_periods;
    c.heartbeat_period_ms = options.heartbeat_period_ms;
    c.current_limit = nominal.drives.current_limit;
    c.serial = static_cast<std::uint32_t>(j + 1);
    auto* ep = dynamic_cast<drivers::LoopbackEndpoint*>(transports[j]);
    // A kernel bus (not a loopback endpoint) under the wall clock: the process may reach a
    // SYNC late, so the encoder is latched at the frame's receive time.
    c.latch_at_bus_time = options.clock == RigClock::wall && !ep;
    drives_.push_back(std::make_unique<sim::EmulatedDrive>(c, axes_[j], *transports[j]));
    // bus_off needs the bus object behind a loopback endpoint; other transports have none.
    if (ep) buses_[j] = &ep->bus();
  }
}

void PlantRig::power_on(std::int64_t now_ns) noexcept {
  power_on_ns_ = now_ns;
  advanced_to_ns_ = now_ns;
  next_fault_ = 0;
  for (auto& d : drives_) d->power_on(now_ns);
}

void PlantRig::push_tx_faults(std::size_t j) noexcept {
  sim::TxFaults f = fault_state_[j].tx;
  if (fault_state_[j].silent) f.drop_every = 1;
  drives_[j]->set_tx_faults(f);
}

namespace {
// The error register bit of an EMCY code's class (CiA 301, 0x1001).
std::uint8_t error_register_of(std::uint16_t code) noexcept {
  switch (code >> 12) {
    case 0x2: return canopen::error_register::kCurrent;
    case 0x3: return canopen::error_register::kVoltage;
    case 0x4: return canopen::error_register::kTemperature;
    case 0x8: return canopen::error_register::kCommunication;
    case 0xF: return canopen::error_register::kProfile;
    case 0xFF: return canopen::error_register::kManufacturer;
    default: return canopen::error_register::kGeneric;
  }
}
}  // namespace

bool PlantRig::apply_to_drive(const FaultEntry& e, std::size_t j, std::int64_t now_ns) noexcept {
  if (j >= drives_.size()) return false;
  AxisFaultState& s = fault_state_[j];
  sim::EmulatedDrive& d = *drives_[j];
  switch (e.kind) {
    case FaultKind::drive_fault: {
      const auto code = static_cast<std::uint16_t>(e.value);
      d.inject_fault(code, error_register_of(code), now_ns);
      return true;
    }
    case FaultKind::stuck_encoder:
      s.encoder_stuck = true;
      d.set_encoder_stuck(true);
      plant_.set_encoder_stuck(static_cast<int>(j), true);
      return true;
    case FaultKind::encoder_jump:
      s.encoder_offset =
          static_cast<std::int32_t>(static_cast<std::uint32_t>(s.encoder_offset) + static_cast<std::uint32_t>(e.value));
      return true;
    case FaultKind::drop_tx: s.tx.drop_every = static_cast<std::uint32_t>(e.value); break;
    case FaultKind::delay_tx: s.tx.delay_ns = e.value * 1000; break;
    case FaultKind::corrupt_tx: s.tx.corrupt_every = static_cast<std::uint32_t>(e.value); break;
    case FaultKind::silence: s.silent = true; break;
    case FaultKind::bus_off:
      if (!buses_[j]) return false;
      buses_[j]->set_bus_off(true);
      return true;
    case FaultKind::block: return true;  // not per drive
    case FaultKind::safe_torque_off: d.set_safe_torque_off(true, now_ns); return true;
    case FaultKind::clear: {
      const bool all = e.value < 0;
      auto is = [&](FaultKind k) { return all || e.value == static_cast<std::int64_t>(k); };
      if (is(FaultKind::stuck_encoder)) {
        s.encoder_stuck = false;
        d.set_encoder_stuck(false);
        plant_.set_encoder_stuck(static_cast<int>(j), false);
      }
      if (is(FaultKind::encoder_jump)) s.encoder_offset = 0;
      if (is(FaultKind::drop_tx)) s.tx.drop_every = 0;
      if (is(FaultKind::delay_tx)) s.tx.delay_ns = 0;
      if (is(FaultKind::corrupt_tx)) s.tx.corrupt_every = 0;
      if (is(FaultKind::silence)) s.silent = false;
      if (is(FaultKind::bus_off) && buses_[j] && buses_[j]->bus_off()) buses_[j]->set_bus_off(false);
      if (is(FaultKind::safe_torque_off)) d.set_safe_torque_off(false, now_ns);
      break;
    }
  }
  push_tx_faults(j);
  return true;
}

bool PlantRig::apply(const FaultEntry& e, std::int64_t now_ns) noexcept {
  const bool clears_block =
      e.kind == FaultKind::clear && (e.value < 0 || e.value == static_cast<std::int64_t>(FaultKind::block));
  if (e.kind == FaultKind::block) {
    fault_block_ = true;
    plant_.block(true);
    return true;
  }
  if (clears_block && e.drive == kAllDrives) fault_block_ = false;  // the brake logic releases it
  if (e.drive != kAllDrives) return apply_to_drive(e, static_cast<std::size_t>(e.drive), now_ns);
  bool any = false;
  // One bus switched once, whatever number of its drives the entry names.
  for (std::size_t j = 0; j < drives_.size(); ++j) {
    if (e.kind == FaultKind::bus_off) {
      bool seen = false;
      for (std::size_t i = 0; i < j; ++i) seen = seen || (buses_[i] && buses_[i] == buses_[j]);
      if (seen) continue;
    }
    any = apply_to_drive(e, j, now_ns) || any;
  }
  return any || clears_block;
}

void PlantRig::apply_due_faults(std::int64_t now_ns) noexcept {
  const FaultSchedule& fs = options_.faults;
  while (next_fault_ < fs.size()) {
    const FaultEntry& e = fs[next_fault_];
    const auto at_ns = static_cast<std::int64_t>(std::llround(e.at * 1e9));
    if (now_ns - power_on_ns_ < at_ns) break;
    ++next_fault_;
    if (apply(e, now_ns)) {
      ++counters_.faults_applied;
      ++counters_.faults_by_kind[static_cast<std::size_t>(e.kind)];
    } else {
      ++counters_.faults_unsupported;
    }
  }
}

void PlantRig::advance_period() noexcept {
  // A drive whose output is off contributes no force.
  StrutVec amps;
  bool all_enabled = true;
  for (int j = 0; j < kNumStruts; ++j) {
    amps(j) = axes_[j].enabled ? axes_[j].amps : 0.0;
    all_enabled = all_enabled && axes_[j].enabled;
  }
  // The holding brake: a hexapod's platform falls when its drives let go, so it is clamped
  // whenever not every drive holds torque (brake engaged) and released when all do. A
  // scheduled block (collision) clamps it regardless.
  plant_.block(fault_block_ || (options_.holding_brake && !all_enabled));
  plant_.set_pending_currents(amps);
  plant_.latch_and_apply();
  if (plant_.advance(options_.period) != PlantStatus::ok) ++counters_.plant_faults;
  ++counters_.syncs;
}

void PlantRig::step(std::int64_t now_ns) noexcept {
  step_now_ns_ = now_ns;
  apply_due_faults(now_ns);
  std::uint64_t syncs_before = 0, syncs_after = 0;
  for (auto& d : drives_) syncs_before += d->counters().syncs;
  for (auto& d : drives_) d->step(now_ns);
  for (auto& d : drives_) syncs_after += d->counters().syncs;
  if (options_.clock == RigClock::wall) {
    // The plant follows the clock: every whole period elapsed, SYNC or not.
    // A rig stepped far too late integrates at most max_catch_up_periods and books the rest
    // as skipped (the plant's time then lags the clock by them).
    if (period_ns_ <= 0 || now_ns <= advanced_to_ns_) return;
    const auto due = static_cast<std::uint64_t>((now_ns - advanced_to_ns_) / period_ns_);
    advanced_to_ns_ += static_cast<std::int64_t>(due) * period_ns_;
    const std::uint64_t n = due < options_.max_catch_up_periods ? due : options_.max_catch_up_periods;
    counters_.periods_skipped += due - n;
    for (std::uint64_t i = 0; i < n; ++i) advance_period();
    return;
  }
  // Lockstep: at least one drive acted on a SYNC: the encoders are latched, the new currents
  // apply from now on.
  if (syncs_after != syncs_before) advance_period();
}

std::int64_t PlantRig::next_due_ns() const noexcept {
  std::int64_t due = INT64_MAX;
  for (const auto& d : drives_) due = std::min(due, d->next_due_ns());
  const FaultSchedule& fs = options_.faults;
  if (next_fault_ < fs.size()) {
    due = std::min(due, power_on_ns_ + static_cast<std::int64_t>(std::llround(fs[next_fault_].at * 1e9)));
  }
  if (options_.clock == RigClock::wall && period_ns_ > 0) due = std::min(due, advanced_to_ns_ + period_ns_);
  return due;
}

}  // namespace pkmd::sim
