// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/master.hpp"

#include <poll.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <ctime>

#include <cstdio>

#include "pkmd/canopen/bus_budget.hpp"
#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/canopen/objects.hpp"

namespace pkmd::canopen {

using drivers::IoResult;

const char* to_string(MasterPhase p) noexcept {
  switch (p) {
    case MasterPhase::idle: return "idle";
    case MasterPhase::starting: return "starting";
    case MasterPhase::operational: return "operational";
    case MasterPhase::failed: return "failed";
  }
  return "?";
}

const char* to_string(StartupPhase s) noexcept {
  switch (s) {
    case StartupPhase::idle: return "idle";
    case StartupPhase::wait_boot: return "waiting for boot-up";
    case StartupPhase::commissioning: return "commissioning";
    case StartupPhase::ready: return "ready";
    case StartupPhase::failed: return "failed";
  }
  return "?";
}

std::vector<drivers::CanFilter> master_receive_filters(const BusLayout& layout, std::size_t bus) {
  std::vector<drivers::CanFilter> f;
  for (const DriveConfig& d : layout.drives) {
    if (d.bus != bus) continue;
    for (std::uint32_t id : {d.tpdo.cob_id, d.status_tpdo.cob_id, emcy_id(d.node_id), heartbeat_id(d.node_id),
                             sdo_response_id(d.node_id)}) {
      f.push_back({id, kStandardIdMask});
    }
  }
  return f;
}

Master::Master(const BusLayout& layout, std::span<drivers::Transport* const> transports, MasterOptions options)
    : options_(options), master_config_(layout.master) {
  if (transports.size() != layout.buses.size()) {
    phase_ = MasterPhase::failed;
    return;
  }
  buses_.resize(layout.buses.size());
  for (std::size_t b = 0; b < layout.buses.size(); ++b) {
    buses_[b].transport = transports[b];
    buses_[b].config = layout.buses[b];
    buses_[b].sync_counter = SyncCounter(layout.buses[b].sync_counter_overflow);
  }
  drives_.resize(layout.drives.size());
  for (std::size_t j = 0; j < layout.drives.size(); ++j) {
    const DriveConfig& c = layout.drives[j];
    DriveRt& d = drives_[j];
    d.config = c;
    d.plan = build_commissioning_plan(layout, j);
    if (!d.plan.error.empty()) {
      d.status.startup = StartupPhase::failed;
      d.status.startup_error = StartupError::bad_plan;
      phase_ = MasterPhase::failed;
    }
    d.status.node_id = c.node_id;
    d.status.bus = c.bus;
    d.sdo = SdoClient(c.node_id, options.sdo_timeout_ns);
    // The statusword TPDO's inhibit time delays what the drive reports: the graces cover it.
    const std::int64_t inhibit_ns = static_cast<std::int64_t>(c.status_inhibit_100us) * 100'000;
    Cia402Timeouts t = options.cia402;
    t.status_grace_ns = std::max(t.status_grace_ns, inhibit_ns + 5'000'000);
    d.obey_grace_ns = std::max(kStatuswordGraceNs, inhibit_ns + 5'000'000);
    d.cia402 = Cia402Master(t);
    d.heartbeat = HeartbeatConsumer(static_cast<std::int64_t>(c.heartbeat_timeout_ms) * 1'000'000);
    d.position_slot = find_slot(c.tpdo, object::kPositionActual, 0);
    d.status_slot = find_slot(c.status_tpdo, object::kStatusword, 0);
    d.current_slot = find_slot(c.rpdo, c.current_object, 0);
    d.control_slot = find_slot(c.control_rpdo, object::kControlword, 0);
    if (c.bus >= buses_.size()) {
      phase_ = MasterPhase::failed;
      continue;
    }
    BusRt& bus = buses_[c.bus];
    bus.drives.push_back(j);
    bool seen = false;
    for (const RpdoFrame& r : bus.rpdos) seen = seen || r.cob_id == c.rpdo.cob_id;
    if (!seen && c.rpdo.used()) {
      const std::uint8_t len = c.rpdo.length_bytes();
      const bool fd = len > kClassicalMaxLen;
      bus.rpdos.push_back({c.rpdo.cob_id, fd ? fd_padded_len(len) : len, fd});
    }
  }
}

void Master::start(std::int64_t now_ns) noexcept {
  if (phase_ == MasterPhase::failed && buses_.empty()) return;  // unusable construction
  for (DriveRt& d : drives_) {
    if (!d.plan.error.empty()) return;  // a plan that cannot run: failed at construction
  }
  // What a previous run left queued (boot-ups, answers) is not about this start-up.
  Frame stale;
  for (BusRt& bus : buses_) {
    for (int i = 0; i < 4096 && bus.transport->receive(stale) == IoResult::ok; ++i) {}
  }
  for (DriveRt& d : drives_) {
    d.status.startup = StartupPhase::wait_boot;
    d.status.startup_error = StartupError::none;
    d.status.failed_step = kNoStep;
    d.status.startup_step = 0;
    d.status.boot_ups = 0;
    d.status.startup_restarts = 0;
    d.status.nmt_dropped = false;
    d.status.not_obeying = false;
    d.status.sdo_abort_code = 0;
    d.status.value_read = 0;
    d.disobeying_since_ns = -1;
    d.seen_operational = false;
    d.nmt_start_due_ns = -1;
    d.verifying = false;
    d.attempts = 0;
    d.current = 0.0;
    d.emcy.clear();
    d.deadline_ns = now_ns + options_.boot_timeout_ns;
    d.deadline_set = true;
    d.sdo.reset();
    d.cia402.reset();
    d.cia402.set_target(Cia402Target::switch_on_disabled, now_ns);  // enabled again only on request
    d.heartbeat.reset();
    d.sent_controlword = 0xFFFF;
  }
  phase_ = MasterPhase::starting;
  // Every node back to its communication parameters' power-on values and pre-operational:
  // whatever a previous run or a vendor tool left, start-up begins from the same state, and
  // each node's boot-up says it is there (CiA 301 §7.2.8.3.1).
  for (BusRt& bus : buses_) {
    send(bus, encode_nmt(NmtCommand::reset_communication, 0));
    bus.heartbeat_sent = false;
  }
  produce_heartbeat(now_ns);
}

void Master::produce_heartbeat(std::int64_t now_ns) noexcept {
  if (phase_ != MasterPhase::starting && phase_ != MasterPhase::operational) return;
  const std::int64_t period = static_cast<std::int64_t>(master_config_.heartbeat_period_ms) * 1'000'000;
  const NmtState state = phase_ == MasterPhase::operational ? NmtState::operational : NmtState::pre_operational;
  for (BusRt& bus : buses_) {
    if (bus.heartbeat_sent && now_ns - bus.last_heartbeat_ns < period) continue;
    send(bus, encode_heartbeat(master_config_.node_id, state));
    bus.heartbeat_sent = true;
    bus.last_heartbeat_ns = now_ns;
  }
}

void Master::send(BusRt& bus, const Frame& f) noexcept {
  const IoResult r = bus.transport->send(f);
  if (r != IoResult::ok) {
    ++bus.health.send_failures;
    bus.health.last_send_error = r;
  }
}

void Master::begin_cycle(std::int64_t now_ns) noexcept {
  ++cycles_;
  // What arrived since the last end_cycle() belongs to earlier cycles: TPDOs past their
  // receive deadline are counted late (dispatch, outside a cycle) and never used as this
  // cycle's positions, which would add a cycle of delay unseen. Heartbeats, EMCY and SDO
  // answers are taken as usual.
  in_cycle_ = false;
  (void)poll(now_ns);
  in_cycle_ = true;
  sync_sent_ = phase_ == MasterPhase::starting || phase_ == MasterPhase::operational;
  for (DriveRt& d : drives_) d.status.position_fresh = false;
  if (!sync_sent_) return;
  // The receive timestamps' clock (SO_TIMESTAMPNS, and the loopback bus's) just before SYNC:
  // a TPDO stamped earlier answered the previous SYNC, however late, even if it reaches us
  // between the drain above and this SYNC. (A backward clock step can make one cycle's TPDOs
  // look stale: they are extrapolated, not misattributed.)
  sync_realtime_ns_ = frame_clock_ns();
  for (BusRt& bus : buses_) send(bus, encode_sync(bus.sync_counter.next()));
}

bool Master::poll(std::int64_t now_ns) noexcept {
  Frame f;
  for (BusRt& bus : buses_) {
    // Bounded per call: a babbling node must not hold the RT thread past its deadline.
    for (int i = 0; i < 256 && bus.transport->receive(f) == IoResult::ok; ++i) dispatch(bus, f, now_ns);
  }
  // What just arrived (an EMCY, a fault statusword, a boot-up) is visible to this cycle's
  // decisions, not only after end_cycle(): a fault reported during a late wake-up must be
  // seen before the controller judges the gap's following error.
  for (DriveRt& d : drives_) refresh_status(d, now_ns);
  return all_fresh();
}

int Master::wait_for_frames(std::int64_t timeout_ns) noexcept {
  std::array<pollfd, 16> fds{};
  nfds_t n = 0;
  for (const BusRt& bus : buses_) {
    const int fd = bus.transport->poll_fd();
    if (fd >= 0 && n < fds.size()) fds[n++] = pollfd{fd, POLLIN, 0};
  }
  if (n == 0) return -1;
  if (timeout_ns < 0) timeout_ns = 0;
  const timespec ts{static_cast<time_t>(timeout_ns / 1'000'000'000), static_cast<long>(timeout_ns % 1'000'000'000)};
  const int r = ::ppoll(fds.data(), n, &ts, nullptr);
  if (r < 0) return errno == EINTR ? 0 : -errno;
  return r > 0 ? 1 : 0;
}

bool Master::all_fresh() const noexcept {
  for (const DriveRt& d : drives_) {
    if (!d.status.position_fresh) return false;
  }
  return true;
}

void Master::dispatch(BusRt& bus, const Frame& f, std::int64_t now_ns) noexcept {
  if (f.err()) {
    ++bus.health.error_frames;  // the transport folds it into its BusStatus
    return;
  }
  if (!f.is_standard_data()) {
    ++bus.health.unknown_frames;
    return;
  }
  for (std::size_t j : bus.drives) {
    DriveRt& d = drives_[j];
    const DriveConfig& c = d.config;
    if (f.id == c.tpdo.cob_id) {
      const std::uint8_t expected = f.fd() ? fd_padded_len(c.tpdo.length_bytes()) : c.tpdo.length_bytes();
      if (f.len != expected || !d.position_slot.valid()) break;
      if (in_cycle_ && f.timestamp_ns > 0 && f.timestamp_ns < sync_realtime_ns_) {
        ++d.status.tpdo_late;  // the previous SYNC's answer: not this cycle's position
        return;
      }
      // The strut's counts: mounting applied (modulo 2^32, as the drive's counter wraps).
      d.status.position_counts = static_cast<std::int32_t>(
          static_cast<std::uint32_t>(c.direction < 0 ? -static_cast<std::int64_t>(read_slot_signed(f, d.position_slot))
                                                     : read_slot_signed(f, d.position_slot)) +
          static_cast<std::uint32_t>(c.position_offset));
      d.status.position_timestamp_ns = f.timestamp_ns;
      d.status.position_fresh = true;
      if (!in_cycle_) ++d.status.tpdo_late;
      return;
    }
    if (f.id == c.status_tpdo.cob_id) {
      if (f.len != c.status_tpdo.length_bytes() || !d.status_slot.valid()) break;
      d.cia402.on_statusword(static_cast<std::uint16_t>(read_slot(f, d.status_slot)), now_ns);
      return;
    }
    if (f.id == emcy_id(c.node_id)) {
      std::uint8_t node = 0;
      Emcy e;
      if (decode_emcy(f, node, e) != DecodeResult::ok) break;
      d.emcy.on_emcy(e, now_ns);
      return;
    }
    if (f.id == heartbeat_id(c.node_id)) {
      std::uint8_t node = 0;
      NmtState s = NmtState::boot_up;
      if (decode_heartbeat(f, node, s) != DecodeResult::ok) break;
      d.heartbeat.on_heartbeat(s, now_ns);
      if (s == NmtState::boot_up) on_boot_up(d, bus, now_ns);
      // Running, a drive that reports pre-operational or stopped no longer takes PDOs: a
      // fault naming it (latched until a fault reset), not a silence found cycles later.
      // (Only once it was seen operational: a heartbeat sent just before the NMT start
      // reached it still says pre-operational.)
      if (s == NmtState::operational) {
        d.seen_operational = true;
        d.nmt_start_due_ns = -1;
      }
      if (phase_ == MasterPhase::operational && d.status.startup == StartupPhase::ready && d.seen_operational &&
          (s == NmtState::pre_operational || s == NmtState::stopped))
        d.status.nmt_dropped = true;
      return;
    }
    if (f.id == sdo_response_id(c.node_id)) {
      d.sdo.on_frame(f, now_ns);  // malformed or stray responses are counted by the client
      Frame out;
      // The next segment request, or the client's abort of an answer that does not fit: at
      // once, not after the server's timeout.
      if (d.sdo.take_frame(out)) send(bus, out);
      return;
    }
    continue;
  }
  // Fell out of the loop: either a known identifier that failed to decode (break) or unknown.
  bool known = false;
  for (std::size_t j : bus.drives) {
    const DriveConfig& c = drives_[j].config;
    if (f.id == c.tpdo.cob_id || f.id == c.status_tpdo.cob_id || f.id == emcy_id(c.node_id) ||
        f.id == heartbeat_id(c.node_id)) {
      known = true;
      ++drives_[j].status.malformed;
      break;
    }
  }
  if (known) {
    ++bus.health.malformed_frames;
  } else {
    ++bus.health.unknown_frames;
  }
}

void Master::set_current(std::size_t drive, double amps) noexcept {
  if (drive < drives_.size()) drives_[drive].current = amps;
}

void Master::on_boot_up(DriveRt& d, BusRt& bus, std::int64_t now_ns) noexcept {
  (void)bus;
  DriveStatus& s = d.status;
  if (s.startup == StartupPhase::failed || phase_ == MasterPhase::idle || phase_ == MasterPhase::failed) return;
  d.sdo.reset();
  d.heartbeat.reset();  // its producer time is gone: armed again when it is rewritten
  if (s.startup == StartupPhase::wait_boot) {
    begin_commissioning(d);
    return;
  }
  if (phase_ == MasterPhase::operational) {
    // A reset while running: it lost its configuration and its CiA 402 state. Reported
    // (a fault until reset), and commissioned again on its own, never left unconfigured.
    ++s.boot_ups;
    d.cia402.reset();
    // Not walked back up on its own once commissioned: it is enabled again by a fault reset
    // and an enable, like any drive that faulted (its current stays 0 until then).
    d.cia402.set_target(Cia402Target::switch_on_disabled, now_ns);
    d.sent_controlword = 0xFFFF;
    begin_commissioning(d);
    return;
  }
  // While configuring (also once this drive is ready and others are not): what it was told
  // is gone, so it is configured again from the first step; a drive that keeps resetting
  // fails start-up.
  if (++s.startup_restarts > kMaxStartupRestarts) return startup_fail(d, StartupError::rebooting);
  begin_commissioning(d);
  (void)now_ns;
}

void Master::begin_commissioning(DriveRt& d) noexcept {
  d.seen_operational = false;
  d.status.startup = StartupPhase::commissioning;
  d.status.startup_step = 0;
  d.verifying = false;
  d.attempts = 0;
  d.deadline_set = false;
}

void Master::startup_fail(DriveRt& d, StartupError e) noexcept {
  d.status.failed_step = d.status.startup == StartupPhase::commissioning ? d.status.startup_step : kNoStep;
  d.status.startup = StartupPhase::failed;
  d.status.startup_error = e;
  // At start-up the machine never ran: the whole start-up fails. Running, only this drive
  // does (a fault the core reports); SYNC, heartbeat, zero currents and disable controlwords
  // must keep reaching the others, or the stop could not disable them.
  if (phase_ != MasterPhase::operational) phase_ = MasterPhase::failed;
}

// The exchange for the current step (the write, or its read-back, or the read).
bool Master::issue(DriveRt& d, BusRt& bus, std::int64_t now_ns) noexcept {
  const CommissioningStep& st = d.plan.steps[d.status.startup_step];
  Frame out;
  const bool started = st.kind == StepKind::write && !d.verifying
                           ? d.sdo.download(st.index, st.sub, st.value, st.size, now_ns, out)
                           : d.sdo.upload(st.index, st.sub, now_ns, out);
  if (!started) return false;
  ++d.status.sdo_exchanges;
  const std::uint64_t failures = bus.health.send_failures;
  send(bus, out);
  if (bus.health.send_failures != failures) {
    startup_fail(d, StartupError::send_failed);
    return false;
  }
  return true;
}

// A finished exchange of the current step; true when the step is complete.
bool Master::step_done(DriveRt& d, std::uint32_t v, std::int64_t now_ns) noexcept {
  const CommissioningStep& st = d.plan.steps[d.status.startup_step];
  DriveStatus& s = d.status;
  if (st.index == object::kIdentity && st.sub == object::kIdentityVendor) s.vendor_id = v;
  if (st.index == object::kIdentity && st.sub == object::kIdentityProduct) s.product_code = v;
  switch (st.kind) {
    case StepKind::write:
      if (!d.verifying) {
        d.verifying = true;  // acknowledged: now read it back
        return false;
      }
      d.verifying = false;
      if ((v & st.mask) != (st.value & st.mask)) {
        s.value_read = v;
        startup_fail(d, st.mismatch);
        return false;
      }
      if (st.arms_heartbeat) d.heartbeat.arm(now_ns);  // it produces them from now on
      return true;
    case StepKind::check:
      if ((v & st.mask) != (st.value & st.mask)) {
        s.value_read = v;
        startup_fail(d, st.mismatch);
        return false;
      }
      return true;
    case StepKind::read: return true;
    case StepKind::poll:
      if ((v & st.mask) == (st.value & st.mask)) {
        d.deadline_set = false;
        return true;
      }
      if (!d.deadline_set) {
        d.deadline_ns = now_ns + options_.poll_timeout_ns;
        d.deadline_set = true;
      }
      if (now_ns >= d.deadline_ns) {
        s.value_read = v;
        startup_fail(d, st.mismatch);
      }
      return false;  // asked again
    case StepKind::read_statusword:
      // Before the first controlword: the state it is in, whether or not its TPDO comes.
      d.cia402.on_statusword(static_cast<std::uint16_t>(v), now_ns);
      return true;
  }
  return false;
}

void Master::startup_step(DriveRt& d, BusRt& bus, std::int64_t now_ns) noexcept {
  DriveStatus& s = d.status;
  if (s.startup == StartupPhase::wait_boot) {
    if (d.deadline_set && now_ns >= d.deadline_ns) startup_fail(d, StartupError::boot_timeout);
    return;
  }
  if (s.startup != StartupPhase::commissioning) return;
  Frame out;
  if (d.sdo.poll(now_ns, out)) send(bus, out);  // timeout: tell the server
  switch (d.sdo.status()) {
    case SdoStatus::pending: return;
    case SdoStatus::timeout:
      if (d.attempts < options_.sdo_retries) {  // the same exchange again
        ++d.attempts;
        ++s.sdo_retries;
        d.sdo.reset();
        break;
      }
      return startup_fail(d, StartupError::sdo_timeout);
    case SdoStatus::aborted: s.sdo_abort_code = d.sdo.abort_code(); return startup_fail(d, StartupError::sdo_abort);
    case SdoStatus::protocol: s.sdo_abort_code = d.sdo.abort_code(); return startup_fail(d, StartupError::sdo_protocol);
    case SdoStatus::done: {
      const std::uint32_t v = d.sdo.value();
      d.sdo.reset();
      d.attempts = 0;
      if (step_done(d, v, now_ns)) {
        ++s.startup_step;
        if (s.startup_step >= d.plan.steps.size()) {
          s.startup = StartupPhase::ready;
          return;
        }
      }
      if (s.startup != StartupPhase::commissioning) return;
      break;
    }
    case SdoStatus::idle: break;
  }
  if (s.startup_step >= d.plan.steps.size()) {
    s.startup = StartupPhase::ready;
    return;
  }
  (void)issue(d, bus, now_ns);
}

void Master::refresh_status(DriveRt& d, std::int64_t now_ns) noexcept {
  DriveStatus& s = d.status;
  s.heartbeat = d.heartbeat.check(now_ns);
  s.nmt = d.heartbeat.state();
  s.emcy_latched = d.emcy.latched();
  s.emcy_code = d.emcy.latched_code();
  s.emcy_count = d.emcy.count();
  s.emcy_informational = d.emcy.informational();
  s.last_emcy_code = d.emcy.last().code;
  s.error_register = d.emcy.last().error_register;
  s.heartbeat_age_ns = d.heartbeat.seen() ? now_ns - d.heartbeat.last_ns() : -1;
  s.state = d.cia402.state();
  s.statusword = d.cia402.statusword();
  if (d.nmt_start_due_ns >= 0 && now_ns > d.nmt_start_due_ns) {
    d.nmt_start_due_ns = -1;
    s.nmt_dropped = true;
  }
  const bool obeys = (s.statusword & statusword::kRemote) != 0 && (s.statusword & statusword::kTargetUsed) != 0;
  if (s.state != Cia402State::operation_enabled || obeys) {
    d.disobeying_since_ns = -1;
  } else if (d.disobeying_since_ns < 0) {
    d.disobeying_since_ns = now_ns;
  } else if (now_ns - d.disobeying_since_ns > d.obey_grace_ns) {
    s.not_obeying = true;
  }
}

void Master::end_cycle(std::int64_t now_ns) noexcept {
  in_cycle_ = false;
  // TPDO accounting first, for cycles that began operational: in the cycle that sends NMT
  // start the drives cannot have answered yet.
  if (phase_ == MasterPhase::operational && sync_sent_) {
    for (DriveRt& d : drives_) {
      if (d.status.position_fresh) {
        d.status.tpdo_missed_in_a_row = 0;
      } else {
        ++d.status.tpdo_missed_in_a_row;
        ++d.status.tpdo_missed;
      }
    }
  }
  if (phase_ == MasterPhase::starting) {
    bool all_ready = true;
    for (DriveRt& d : drives_) {
      startup_step(d, buses_[d.config.bus], now_ns);
      all_ready = all_ready && d.status.startup == StartupPhase::ready;
      if (phase_ == MasterPhase::failed) break;
    }
    if (phase_ == MasterPhase::starting && all_ready) {
      for (BusRt& bus : buses_) send(bus, encode_nmt(NmtCommand::start, 0));
      phase_ = MasterPhase::operational;
    }
  } else if (phase_ == MasterPhase::operational) {
    // A drive commissioned again after a reset of its own is started on its own.
    for (DriveRt& d : drives_) {
      if (d.status.startup != StartupPhase::commissioning) continue;
      BusRt& bus = buses_[d.config.bus];
      startup_step(d, bus, now_ns);
      if (d.status.startup == StartupPhase::ready) {
        send(bus, encode_nmt(NmtCommand::start, d.config.node_id));
        ++d.status.recommissioned;
      }
    }
  }
  produce_heartbeat(now_ns);
  for (DriveRt& d : drives_) {
    d.status.progress = d.cia402.step(now_ns);
    refresh_status(d, now_ns);
  }
  if (phase_ != MasterPhase::operational) return;
  for (BusRt& bus : buses_) {
    send_rpdos(bus);
    send_controlwords(bus);
  }
}

void Master::send_rpdos(BusRt& bus) noexcept {
  for (const RpdoFrame& r : bus.rpdos) {
    Frame f = make_frame(r.cob_id, {});
    f.len = r.len;
    // The budget prices FD frames with the switch where the bus has a data bit rate.
    if (r.fd) f.flags = switches_bit_rate(bus.config) ? frame_flags::kFd | frame_flags::kBrs : frame_flags::kFd;
    for (std::size_t j : bus.drives) {
      DriveRt& d = drives_[j];
      if (d.config.rpdo.cob_id != r.cob_id || !d.current_slot.valid()) continue;
      // Zero unless the drive is meant to be enabled and is, or is being enabled by this very
      // cycle's controlword (switched on + "enable operation"): then the current it applies at
      // the next SYNC, the one that may open the brake, is this cycle's (the core's holding
      // current on enable), never a command left over from before.
      const Cia402State s = d.cia402.state();
      const bool live = d.cia402.target() == Cia402Target::operation_enabled &&
                        (s == Cia402State::operation_enabled || s == Cia402State::switched_on);
      bool saturated = false;
      const double amps = d.config.direction < 0 ? -d.current : d.current;  // the drive's sign
      const std::int16_t raw = live ? current_to_raw(d.config, amps, &saturated) : 0;
      if (saturated) ++d.status.current_saturations;
      d.status.current_raw = raw;
      write_slot(f, d.current_slot, static_cast<std::uint16_t>(raw));
    }
    send(bus, f);
  }
}

void Master::send_controlwords(BusRt& bus) noexcept {
  for (std::size_t j : bus.drives) {
    DriveRt& d = drives_[j];
    if (!d.control_slot.valid() || d.cia402.progress() == Cia402Progress::no_status) continue;
    const std::uint16_t cw = d.cia402.controlword();
    ++d.controlword_age;
    // On change; and, while the drive has not got where it is told, again now and then in
    // case the frame was lost (event-driven PDOs are not acknowledged).
    const bool changed = cw != d.sent_controlword;
    const bool repeat = !d.cia402.reached() && options_.controlword_repeat_cycles != 0 &&
                        d.controlword_age >= options_.controlword_repeat_cycles;
    if (!changed && !repeat) continue;
    Frame f = make_frame(d.config.control_rpdo.cob_id, {});
    f.len = d.config.control_rpdo.length_bytes();
    write_slot(f, d.control_slot, cw);
    send(bus, f);
    d.sent_controlword = cw;
    d.controlword_age = 0;
  }
}

void Master::set_target(Cia402Target target, std::int64_t now_ns) noexcept {
  for (DriveRt& d : drives_) d.cia402.set_target(target, now_ns);
}

void Master::set_target(std::size_t drive, Cia402Target target, std::int64_t now_ns) noexcept {
  if (drive < drives_.size()) drives_[drive].cia402.set_target(target, now_ns);
}

void Master::fault_reset(std::size_t drive, std::int64_t now_ns) noexcept {
  if (drive >= drives_.size()) return;
  DriveRt& d = drives_[drive];
  // A drive whose commissioning failed while the others ran is commissioned again.
  if (d.status.startup == StartupPhase::failed && phase_ == MasterPhase::operational) {
    d.status.startup_error = StartupError::none;
    d.status.failed_step = kNoStep;
    d.sdo.reset();
    begin_commissioning(d);
  }
  d.cia402.request_fault_reset(now_ns);
  d.emcy.clear();
  // A reset of its own is acknowledged once it is commissioned and started again; a drive
  // that fell out of operational is started again.
  if (d.status.startup == StartupPhase::ready) d.status.boot_ups = 0;
  d.status.not_obeying = false;
  d.disobeying_since_ns = -1;
  if (d.status.nmt_dropped && phase_ == MasterPhase::operational) {
    d.status.nmt_dropped = false;
    d.seen_operational = false;
    // Its heartbeat must show operational within its consumer time, or the start was lost
    // (or refused) and the drop is reported again.
    d.nmt_start_due_ns = now_ns + static_cast<std::int64_t>(d.config.heartbeat_timeout_ms) * 1'000'000;
    send(buses_[d.config.bus], encode_nmt(NmtCommand::start, d.config.node_id));
  }
  if (d.heartbeat.timed_out()) {
    // Monitoring restarts, armed: a node still silent one consumer time from now is lost
    // again (before, it stayed "not seen" and unsupervised for good).
    d.heartbeat.reset();
    d.heartbeat.arm(now_ns);
  }
  refresh_status(d, now_ns);
}

bool Master::all_reached() const noexcept {
  for (const DriveRt& d : drives_) {
    if (!d.cia402.reached()) return false;
  }
  return !drives_.empty();
}

bool Master::any_faulted() const noexcept {
  for (const DriveRt& d : drives_) {
    if (d.status.faulted()) return true;
  }
  return false;
}

drivers::ControllerState Master::bus_state(std::size_t b) const noexcept {
  return buses_[b].transport->bus_status().state;
}

BusHealth Master::bus_health(std::size_t b) const noexcept {
  BusHealth h = buses_[b].health;
  h.transport = buses_[b].transport->counters();
  h.status = buses_[b].transport->bus_status();
  return h;
}

std::string Master::describe_startup_error(std::size_t j) const {
  const DriveRt& d = drives_[j];
  const DriveStatus& s = d.status;
  if (s.startup_error == StartupError::none) return {};
  std::string m = "drive " + std::to_string(j) + " (node " + std::to_string(s.node_id) + ", bus " +
                  buses_[s.bus].config.name + "): ";
  if (s.startup_error == StartupError::bad_plan) return m + d.plan.error;
  const CommissioningStep* st = s.failed_step < d.plan.steps.size() ? &d.plan.steps[s.failed_step] : nullptr;
  if (st != nullptr)
    m += "step " + std::to_string(s.failed_step + 1) + "/" + std::to_string(d.plan.steps.size()) + " " + describe(*st) +
         ": ";
  m += to_string(s.startup_error);
  const auto hex = [](std::uint32_t v, int digits) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
    return std::string(buf);
  };
  const int digits = st != nullptr ? 2 * st->size : 8;
  switch (s.startup_error) {
    case StartupError::sdo_abort:
    case StartupError::sdo_protocol:
      if (s.sdo_abort_code != 0)
        m.append(" ")
            .append(hex(s.sdo_abort_code, 8))
            .append(" (")
            .append(sdo_abort_name(s.sdo_abort_code))
            .append(")");
      break;
    case StartupError::vendor_mismatch:
    case StartupError::product_mismatch:
    case StartupError::device_type_mismatch:
    case StartupError::value_mismatch:
    case StartupError::readback_mismatch:
      if (st != nullptr) {
        m.append(": ")
            .append(st->kind == StepKind::write ? "wrote " : "expected ")
            .append(hex(st->value & st->mask, digits))
            .append(", read ")
            .append(hex(s.value_read & st->mask, digits));
      }
      break;
    case StartupError::mode_not_accepted:
      m.append(": the drive shows mode ")
          .append(std::to_string(static_cast<std::int8_t>(s.value_read)))
          .append(", expected 10, after ")
          .append(std::to_string(options_.poll_timeout_ns / 1'000'000))
          .append(" ms");
      break;
    case StartupError::sdo_timeout:
      m.append(" (no answer in ")
          .append(std::to_string(options_.sdo_timeout_ns / 1'000'000))
          .append(" ms, ")
          .append(std::to_string(options_.sdo_retries + 1))
          .append(" times)");
      break;
    case StartupError::boot_timeout:
      m.append(" within ").append(std::to_string(options_.boot_timeout_ns / 1'000'000)).append(" ms");
      break;
    case StartupError::none:
    case StartupError::send_failed:
    case StartupError::rebooting:
    case StartupError::bad_plan: break;  // the name says it all
  }
  return m;
}

}  // namespace pkmd::canopen
