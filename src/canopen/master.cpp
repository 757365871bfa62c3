#include "pkmd/canopen/master.hpp"

#include <poll.h>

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

const char* to_string(StartupStep s) noexcept {
  switch (s) {
    case StartupStep::idle: return "idle";
    case StartupStep::read_vendor: return "read vendor id 0x1018:1";
    case StartupStep::read_product: return "read product code 0x1018:2";
    case StartupStep::write_heartbeat: return "write heartbeat time 0x1017";
    case StartupStep::write_mode: return "write mode of operation 0x6060 = 10";
    case StartupStep::read_mode: return "read mode display 0x6061";
    case StartupStep::ready: return "ready";
    case StartupStep::failed: return "failed";
  }
  return "?";
}

const char* to_string(StartupError e) noexcept {
  switch (e) {
    case StartupError::none: return "none";
    case StartupError::sdo_timeout: return "SDO timeout";
    case StartupError::sdo_abort: return "SDO abort";
    case StartupError::sdo_protocol: return "SDO protocol error";
    case StartupError::vendor_mismatch: return "vendor id mismatch";
    case StartupError::product_mismatch: return "product code mismatch";
    case StartupError::mode_not_accepted: return "mode of operation not accepted";
    case StartupError::send_failed: return "send failed";
    case StartupError::rebooting: return "the drive kept resetting itself (boot-up) while being configured";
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
    : options_(options) {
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
    d.status.node_id = c.node_id;
    d.status.bus = c.bus;
    d.sdo = SdoClient(c.node_id, options.sdo_timeout_ns);
    d.cia402 = Cia402Master(options.cia402);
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
    d.status.startup = StartupStep::read_vendor;
    d.status.startup_error = StartupError::none;
    d.status.failed_step = StartupStep::idle;
    d.status.boot_ups = 0;
    d.status.startup_restarts = 0;
    d.sdo.reset();
    d.cia402.reset();
    d.heartbeat.reset();
    d.sent_controlword = 0xFFFF;
  }
  phase_ = MasterPhase::starting;
  // Every node to pre-operational: PDOs stop, SDO works, whatever state a previous run left.
  for (BusRt& bus : buses_) send(bus, encode_nmt(NmtCommand::enter_pre_operational, 0));
  (void)now_ns;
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
      d.status.position_counts = read_slot_signed(f, d.position_slot);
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
      // A boot-up once running means the drive reset itself and lost its configuration.
      if (s == NmtState::boot_up && phase_ == MasterPhase::operational) ++d.status.boot_ups;
      // While configuring (also once this drive is ready and others are not) it means the
      // same: what it was told is gone (its mode is back to the power-on one), so it is
      // configured again from the first step; a drive that keeps resetting fails start-up.
      if (s == NmtState::boot_up && phase_ == MasterPhase::starting && d.status.startup != StartupStep::failed) {
        d.sdo.reset();
        d.heartbeat.reset();  // its producer time is gone too: armed again when it is rewritten
        if (++d.status.startup_restarts > kMaxStartupRestarts) {
          startup_fail(d, StartupError::rebooting);
        } else {
          d.status.startup = StartupStep::read_vendor;
        }
      }
      return;
    }
    if (f.id == sdo_response_id(c.node_id)) {
      d.sdo.on_frame(f);  // malformed or stray responses are counted by the client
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

void Master::startup_fail(DriveRt& d, StartupError e) noexcept {
  d.status.failed_step = d.status.startup;
  d.status.startup = StartupStep::failed;
  d.status.startup_error = e;
  phase_ = MasterPhase::failed;
}

void Master::startup_step(DriveRt& d, BusRt& bus, std::int64_t now_ns) noexcept {
  Frame out;
  if (d.sdo.poll(now_ns, out)) send(bus, out);  // timeout: tell the server
  DriveStatus& s = d.status;
  switch (d.sdo.status()) {
    case SdoStatus::pending: return;
    case SdoStatus::timeout: return startup_fail(d, StartupError::sdo_timeout);
    case SdoStatus::aborted: s.sdo_abort_code = d.sdo.abort_code(); return startup_fail(d, StartupError::sdo_abort);
    case SdoStatus::protocol: return startup_fail(d, StartupError::sdo_protocol);
    case SdoStatus::done: {
      const std::uint32_t v = d.sdo.value();
      d.sdo.reset();
      switch (s.startup) {
        case StartupStep::read_vendor:
          s.vendor_id = v;
          if (d.config.identity.check && v != d.config.identity.vendor_id) {
            s.value_read = v;
            return startup_fail(d, StartupError::vendor_mismatch);
          }
          s.startup = StartupStep::read_product;
          break;
        case StartupStep::read_product:
          s.product_code = v;
          if (d.config.identity.check && v != d.config.identity.product_code) {
            s.value_read = v;
            return startup_fail(d, StartupError::product_mismatch);
          }
          s.startup = StartupStep::write_heartbeat;
          break;
        case StartupStep::write_heartbeat:
          d.heartbeat.arm(now_ns);  // it produces them from now on (validate_layout: period > 0)
          s.startup = StartupStep::write_mode;
          break;
        case StartupStep::write_mode: s.startup = StartupStep::read_mode; break;
        case StartupStep::read_mode:
          if (static_cast<std::int8_t>(v) != static_cast<std::int8_t>(kModeCyclicSyncTorque)) {
            s.value_read = v;
            return startup_fail(d, StartupError::mode_not_accepted);
          }
          s.startup = StartupStep::ready;
          return;
        case StartupStep::idle:
        case StartupStep::ready:
        case StartupStep::failed: return;  // no transfer of the start-up is pending in these
      }
      break;
    }
    case SdoStatus::idle: break;
  }
  bool started = false;
  switch (s.startup) {
    case StartupStep::read_vendor:
      started = d.sdo.upload(object::kIdentity, object::kIdentityVendor, now_ns, out);
      break;
    case StartupStep::read_product:
      started = d.sdo.upload(object::kIdentity, object::kIdentityProduct, now_ns, out);
      break;
    case StartupStep::write_heartbeat:
      started = d.sdo.download(object::kHeartbeatProducer, 0, d.config.heartbeat_period_ms, 2, now_ns, out);
      break;
    case StartupStep::write_mode:
      started = d.sdo.download(object::kModesOfOperation, 0, kModeCyclicSyncTorque, 1, now_ns, out);
      break;
    case StartupStep::read_mode: started = d.sdo.upload(object::kModesDisplay, 0, now_ns, out); break;
    case StartupStep::idle:
    case StartupStep::ready:
    case StartupStep::failed: return;  // nothing to transfer
  }
  if (!started) return;
  const std::uint64_t failures = bus.health.send_failures;
  send(bus, out);
  if (bus.health.send_failures != failures) startup_fail(d, StartupError::send_failed);
}

void Master::refresh_status(DriveRt& d, std::int64_t now_ns) noexcept {
  DriveStatus& s = d.status;
  s.heartbeat = d.heartbeat.check(now_ns);
  s.nmt = d.heartbeat.state();
  s.emcy_latched = d.emcy.latched();
  s.emcy_code = d.emcy.latched_code();
  s.emcy_count = d.emcy.count();
  s.state = d.cia402.state();
  s.statusword = d.cia402.statusword();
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
      all_ready = all_ready && d.status.startup == StartupStep::ready;
      if (phase_ == MasterPhase::failed) break;
    }
    if (phase_ == MasterPhase::starting && all_ready) {
      for (BusRt& bus : buses_) send(bus, encode_nmt(NmtCommand::start, 0));
      phase_ = MasterPhase::operational;
    }
  }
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
      const std::int16_t raw = live ? current_to_raw(d.config, d.current, &saturated) : 0;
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
  d.cia402.request_fault_reset(now_ns);
  d.emcy.clear();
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
  const DriveStatus& s = drives_[j].status;
  if (s.startup_error == StartupError::none) return {};
  std::string m = "drive " + std::to_string(j) + " (node " + std::to_string(s.node_id) + ", bus " +
                  buses_[s.bus].config.name + "): " + to_string(s.failed_step) + ": " + to_string(s.startup_error);
  auto hex = [](std::uint32_t v) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%08X", v);
    return std::string(buf);
  };
  switch (s.startup_error) {
    case StartupError::sdo_abort:
      m.append(" ").append(hex(s.sdo_abort_code)).append(" (").append(sdo_abort_name(s.sdo_abort_code)).append(")");
      break;
    case StartupError::vendor_mismatch:
      m.append(": read ")
          .append(hex(s.value_read))
          .append(", configured ")
          .append(hex(drives_[j].config.identity.vendor_id));
      break;
    case StartupError::product_mismatch:
      m.append(": read ")
          .append(hex(s.value_read))
          .append(", configured ")
          .append(hex(drives_[j].config.identity.product_code));
      break;
    case StartupError::mode_not_accepted:
      m.append(": drive reports mode ")
          .append(std::to_string(static_cast<std::int8_t>(s.value_read)))
          .append(", expected 10");
      break;
    case StartupError::none:
    case StartupError::sdo_timeout:
    case StartupError::sdo_protocol:
    case StartupError::send_failed:
    case StartupError::rebooting: break;  // the name says it all
  }
  return m;
}

}  // namespace pkmd::canopen
