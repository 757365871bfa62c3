// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/bus_config.hpp"

#include <array>
#include <cctype>
#include <cmath>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/canopen/objects.hpp"

namespace pkmd::canopen {
namespace {

std::string drive_name(const BusLayout& l, std::size_t j) {
  std::string s = "drive " + std::to_string(j) + " (node " + std::to_string(l.drives[j].node_id);
  if (l.drives[j].bus < l.buses.size()) s += " on " + l.buses[l.drives[j].bus].name;
  return s + ")";
}

std::string hex(std::uint32_t v) {
  static constexpr char kDigits[] = "0123456789ABCDEF";
  std::string s;
  do {
    s.insert(s.begin(), kDigits[v & 0xFU]);
    v >>= 4U;
  } while (v != 0);
  return "0x" + s;
}

// An identifier the predefined connection set reserves for a non-PDO service of some node.
bool reserved_id(std::uint32_t id) {
  if (id == kNmtId || id == kSyncId) return true;
  const std::uint32_t fn = function_of(id);
  return fn == kEmcyBase || fn == kSdoResponseBase || fn == kSdoRequestBase || fn == kHeartbeatBase;
}

// Which payload bytes a mapping writes (its non-dummy entries).
std::array<bool, kFdMaxLen> used_bytes(const PdoMapping& m) {
  std::array<bool, kFdMaxLen> used{};
  std::uint32_t bit = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    if (!m.entries[i].is_dummy()) {
      for (std::uint32_t b = bit / 8U; b < (bit + m.entries[i].bits) / 8U && b < kFdMaxLen; ++b) used[b] = true;
    }
    bit += m.entries[i].bits;
  }
  return used;
}

struct IdUse {
  std::uint32_t id;
  std::size_t drive;
  const char* what;
  const PdoMapping* mapping;
};

}  // namespace

const char* to_string(CurrentUnit u) noexcept {
  return u == CurrentUnit::milliamp ? "mA" : "per mille of rated current";
}

std::int16_t current_to_raw(const DriveConfig& d, double amps, bool* saturated) noexcept {
  const double scale = d.current_unit == CurrentUnit::milliamp ? 1000.0 : 1000.0 / d.rated_current;
  double raw = std::round(amps * scale);
  bool sat = false;
  if (!(raw >= -32768.0)) {  // also catches NaN: no torque rather than an arbitrary one
    raw = std::isnan(raw) ? 0.0 : -32768.0;
    sat = true;
  } else if (raw > 32767.0) {
    raw = 32767.0;
    sat = true;
  }
  if (saturated != nullptr) *saturated = sat;
  return static_cast<std::int16_t>(raw);
}

double raw_to_current(const DriveConfig& d, std::int16_t raw) noexcept {
  const double scale = d.current_unit == CurrentUnit::milliamp ? 1.0e-3 : d.rated_current * 1.0e-3;
  return static_cast<double>(raw) * scale;
}

std::size_t BusLayout::drives_on(std::size_t bus) const noexcept {
  std::size_t n = 0;
  for (const DriveConfig& d : drives) n += d.bus == bus ? 1 : 0;
  return n;
}

DriveConfig default_drive(std::uint8_t node_id, std::size_t bus, std::uint32_t shared_rpdo_cob_id, unsigned slot) {
  DriveConfig d;
  d.node_id = node_id;
  d.bus = bus;
  d.tpdo = make_pdo(tpdo_id(1, node_id), {PdoEntry::object(object::kPositionActual, 0, 32)});
  d.status_tpdo = make_pdo(tpdo_id(2, node_id), {PdoEntry::object(object::kStatusword, 0, 16)});
  d.control_rpdo = make_pdo(rpdo_id(2, node_id), {PdoEntry::object(object::kControlword, 0, 16)});
  const PdoEntry current = PdoEntry::object(object::kTargetCurrent, 0, 16);
  d.rpdo = slot == 0 ? make_pdo(shared_rpdo_cob_id, {current, PdoEntry::dummy(16)})
                     : make_pdo(shared_rpdo_cob_id, {PdoEntry::dummy(16), current});
  d.current_unit = CurrentUnit::milliamp;
  d.current_object = object::kTargetCurrent;
  return d;
}

BusLayout default_bus_layout() {
  BusLayout l;
  for (std::size_t b = 0; b < 3; ++b) {
    BusConfig bus;
    bus.name = "can" + std::to_string(b);
    bus.spec = "loopback:" + bus.name;
    l.buses.push_back(bus);
  }
  for (std::size_t j = 0; j < 6; ++j) {
    const std::size_t bus = j / 2;
    const auto node = static_cast<std::uint8_t>(j + 1);
    const auto first_node = static_cast<std::uint8_t>(2 * bus + 1);
    l.drives.push_back(default_drive(node, bus, rpdo_id(1, first_node), static_cast<unsigned>(j % 2)));
  }
  return l;
}

std::string validate_layout(const BusLayout& l) {
  if (l.buses.empty()) return "no bus configured";
  for (std::size_t b = 0; b < l.buses.size(); ++b) {
    const BusConfig& bus = l.buses[b];
    const std::string where = "bus " + std::to_string(b) + " '" + bus.name + "': ";
    if (bus.name.empty()) return "bus " + std::to_string(b) + ": empty name";
    for (std::size_t k = 0; k < b; ++k) {
      if (l.buses[k].name == bus.name) return where + "name used twice";
      if (l.buses[k].spec == bus.spec)
        return where + "transport '" + bus.spec + "' used by bus '" + l.buses[k].name + "' too";
    }
    if (bus.spec.empty()) return where + "empty transport spec";
    if (const BusSpecParse p = parse_bus_spec(bus.spec); !p.ok) return where + p.error;
    if (!std::isfinite(bus.bitrate) || bus.bitrate <= 0.0 || bus.bitrate > 1.0e6) {
      return where + "bitrate must be in (0, 1000000] bit/s (CAN's nominal rate tops out at 1 Mbit/s)";
    }
    if (!std::isfinite(bus.data_bitrate) || bus.data_bitrate < 0.0) return where + "data_bitrate must be >= 0 bit/s";
    if (bus.data_bitrate > 0.0) {
      if (!bus.fd) return where + "data_bitrate is set but fd is false";
      if (bus.data_bitrate < bus.bitrate || bus.data_bitrate > 1.5e7) {
        return where + "data_bitrate must be in [bitrate, 15000000] bit/s";
      }
    }
    if (!std::isfinite(bus.load_limit) || bus.load_limit <= 0.0 || bus.load_limit > 1.0) {
      return where + "load_limit must be in (0, 1]";
    }
    if (bus.sync_counter_overflow == 1 || bus.sync_counter_overflow > 240) {
      return where + "sync_counter_overflow must be 0 (no counter) or in [2, 240]";
    }
  }
  if (l.drives.empty()) return "no drive configured";

  std::vector<IdUse> uses;
  for (std::size_t j = 0; j < l.drives.size(); ++j) {
    const DriveConfig& d = l.drives[j];
    const std::string where = drive_name(l, j) + ": ";
    if (d.bus >= l.buses.size()) return where + "bus index " + std::to_string(d.bus) + " out of range";
    if (!valid_node_id(d.node_id)) return where + "node id must be in [1, 127]";
    for (std::size_t k = 0; k < j; ++k) {
      if (l.drives[k].bus == d.bus && l.drives[k].node_id == d.node_id) {
        return where + "node id used by " + drive_name(l, k) + " too";
      }
    }
    const bool fd = l.buses[d.bus].fd;
    struct Required {
      const PdoMapping* m;
      const char* what;
      std::uint16_t object;
      std::uint8_t bits;
    };
    const std::array<Required, 4> req{{
        {&d.tpdo, "tpdo", object::kPositionActual, 32},
        {&d.status_tpdo, "status_tpdo", object::kStatusword, 16},
        {&d.rpdo, "rpdo", d.current_object, 16},
        {&d.control_rpdo, "control_rpdo", object::kControlword, 16},
    }};
    for (const Required& r : req) {
      const PdoError e = validate_pdo(*r.m, fd);
      if (e != PdoError::ok) return where + r.what + ": " + to_string(e);
      const PdoSlot s = find_slot(*r.m, r.object, 0);
      if (!s.valid() || s.bytes * 8U != r.bits) {
        return where + r.what + " must map object " + hex(r.object) + ":0 with " + std::to_string(r.bits) + " bits";
      }
      if (reserved_id(r.m->cob_id)) {
        return where + r.what + " COB-ID " + hex(r.m->cob_id) + " is reserved for NMT/SYNC/EMCY/SDO/heartbeat";
      }
      uses.push_back({r.m->cob_id, j, r.what, r.m});
    }
    if (d.current_unit == CurrentUnit::milliamp && d.current_object == object::kTargetTorque) {
      return where + "0x6071 is target torque in per mille; mA needs a manufacturer object";
    }
    if (d.current_unit == CurrentUnit::per_mille_rated && !(d.rated_current > 0.0 && std::isfinite(d.rated_current))) {
      return where + "rated_current must be > 0 A for per-mille currents";
    }
    if (d.heartbeat_period_ms == 0) return where + "heartbeat_period_ms must be > 0";
    if (d.heartbeat_timeout_ms <= d.heartbeat_period_ms) {
      return where + "heartbeat_timeout_ms must exceed heartbeat_period_ms";
    }
    if (d.node_id == l.master.node_id) {
      return where + "node id " + std::to_string(d.node_id) + " is the master's (can.master.node_id)";
    }
    // pkmd's heartbeat is sent from the cycle, behind the cycle's frames: a consumer time
    // that leaves it less than half a period of slack trips the drives on ordinary jitter.
    if (d.master_heartbeat_timeout_ms != 0 && 2 * d.master_heartbeat_timeout_ms < 3 * l.master.heartbeat_period_ms) {
      return where + "master_heartbeat_timeout_ms (" + std::to_string(d.master_heartbeat_timeout_ms) +
             ") must be at least 1.5 x can.master.heartbeat_period_ms (" +
             std::to_string(l.master.heartbeat_period_ms) + ")";
    }
    // The RPDO comes every cycle: a deadline of fewer than 3 cycles trips on one late frame.
    if (d.rpdo_timeout_ms != 0 && static_cast<std::int64_t>(d.rpdo_timeout_ms) * 1'000'000 < 3 * l.cycle_period_ns) {
      return where + "rpdo_timeout_ms (" + std::to_string(d.rpdo_timeout_ms) + ") must be 0 (off) or at least 3 cycles";
    }
    // The statusword's inhibit time delays what the master sees of a state change: more than
    // 100 ms would stretch every enable past the CiA 402 transition timeout.
    if (d.status_inhibit_100us > 1000) return where + "status_inhibit_100us must be at most 1000 (100 ms)";
    if (d.abort_connection_option < 0 || d.abort_connection_option > 3) {
      return where + "abort_connection_option must be 0 (none), 1 (fault), 2 (disable voltage) or 3 (quick stop)";
    }
    if (!(d.peak_current > 0.0) || !std::isfinite(d.peak_current)) return where + "peak_current must be > 0 A";
    if (d.direction != 1 && d.direction != -1) return where + "direction must be 1 or -1";
  }
  if (l.master.node_id < 1 || l.master.node_id > 127) return "can.master.node_id must be 1..127";
  if (l.master.heartbeat_period_ms == 0) return "can.master.heartbeat_period_ms must be > 0";
  if (l.cycle_period_ns <= 0) return "the cycle period must be > 0";
  for (std::size_t a = 0; a < uses.size(); ++a) {
    for (std::size_t b = 0; b < a; ++b) {
      const IdUse& u = uses[a];
      const IdUse& v = uses[b];
      if (u.id != v.id || l.drives[u.drive].bus != l.drives[v.drive].bus) continue;
      const std::string clash = drive_name(l, u.drive) + " " + u.what + " and " + drive_name(l, v.drive) + " " +
                                v.what + " share COB-ID " + hex(u.id);
      const bool both_rpdo = std::string_view(u.what) == "rpdo" && std::string_view(v.what) == "rpdo";
      if (!both_rpdo || u.drive == v.drive) return clash;
      if (u.mapping->length_bytes() != v.mapping->length_bytes()) return clash + " with different lengths";
      const auto bu = used_bytes(*u.mapping);
      const auto bv = used_bytes(*v.mapping);
      for (std::size_t i = 0; i < kFdMaxLen; ++i) {
        if (bu[i] && bv[i]) return clash + " and both write byte " + std::to_string(i) + " (map a dummy there)";
      }
    }
  }
  return {};
}

}  // namespace pkmd::canopen
