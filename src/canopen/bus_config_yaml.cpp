// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/bus_config_yaml.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/canopen/eds.hpp"
#include "pkmd/canopen/objects.hpp"
#include "pkmd/model/yaml_reader.hpp"

namespace pkmd::canopen {
namespace {

using yaml::MapReader;
using yaml::Range;

std::optional<PdoMapping> read_pdo(MapReader& drive, std::string_view key, bool fd) {
  std::optional<MapReader> r = drive.optional_map(key);
  if (!r) return std::nullopt;
  PdoMapping m;
  m.cob_id = static_cast<std::uint32_t>(r->integer("cob_id", "", Range::closed(0x001, 0x7FF)));
  std::vector<MapReader> entries = r->map_list("mapping", 1, kMaxPdoEntries);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    MapReader& e = entries[i];
    PdoEntry entry;
    if (e.has("dummy")) {
      const auto bits = e.integer("dummy", "bits", Range::closed(8, 32));
      if (bits != 8 && bits != 16 && bits != 32) e.fail("dummy", "must be 8, 16 or 32 bits");
      entry = PdoEntry::dummy(static_cast<std::uint8_t>(bits));
    } else {
      const auto index = e.integer("index", "", Range::closed(0x1000, 0xFFFF));
      const auto sub = e.integer_or("subindex", 0, "", Range::closed(0, 255));
      const auto bits = e.integer("bits", "bits", Range::closed(8, 32));
      if (bits != 8 && bits != 16 && bits != 32) e.fail("bits", "must be 8, 16 or 32");
      entry = PdoEntry::object(static_cast<std::uint16_t>(index), static_cast<std::uint8_t>(sub),
                               static_cast<std::uint8_t>(bits));
    }
    e.finish();
    m.add(entry);
  }
  const PdoError err = validate_pdo(m, fd);
  if (err != PdoError::ok) r->fail("mapping", to_string(err));
  r->finish();
  return m;
}

std::string object_name(std::uint16_t index, std::uint8_t sub) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04X:%u", index, sub);
  return b;
}

// Why the drive's EDS does not allow what the configuration asks of this object; empty when
// it does. bits: the mapped size (0: not mapped); write: the master writes it.
std::string eds_refuses(const Eds& eds, std::uint16_t index, std::uint8_t sub, unsigned bits, bool write) {
  const EdsEntry* e = eds.find(index, sub);
  const std::string what = object_name(index, sub);
  if (e == nullptr) return what + " is not in " + eds.file + " (the drive's dictionary)";
  const std::string at = " (" + eds.file + " line " + std::to_string(e->line) + ")";
  if (write && !writable(e->access))
    return what + " " + e->name + " cannot be written: AccessType=" + to_string(e->access) + at;
  if (!write && !readable(e->access)) return what + " " + e->name + " cannot be read: AccessType=wo" + at;
  if (bits > 0 && !e->pdo_mappable) return what + " " + e->name + " is not PDO-mappable" + at;
  if (bits > 0 && static_cast<unsigned>(e->type->bits) != bits)
    return what + " " + e->name + " is a " + e->type->name + " (" + std::to_string(e->type->bits) +
           " bits), mapped as " + std::to_string(bits) + " bits" + at;
  return {};
}

// The objects this drive's PDOs map and start-up writes, against its EDS; the first refusal
// and the config key it concerns, or empty strings.
std::pair<std::string, std::string> check_against_eds(const DriveConfig& c, const Eds& eds) {
  const struct {
    const PdoMapping& pdo;
    const char* key;
    bool write;  // RPDOs are written by the master into the drive
  } pdos[] = {{c.tpdo, "tpdo", false},
              {c.status_tpdo, "status_tpdo", false},
              {c.rpdo, "rpdo", true},
              {c.control_rpdo, "control_rpdo", true}};
  for (const auto& p : pdos) {
    if (!p.pdo.used()) continue;
    for (std::size_t i = 0; i < p.pdo.count; ++i) {
      const PdoEntry& e = p.pdo.entries[i];
      if (e.is_dummy()) continue;
      // (A shared current RPDO maps the bus's other drive as a dummy in this drive's copy.)
      if (std::string why = eds_refuses(eds, e.index, e.subindex, e.bits, p.write); !why.empty())
        return {p.key, std::string("the ") + p.key + " maps " + why};
    }
  }
  const struct {
    std::uint16_t index;
    std::uint8_t sub;
    bool write;
    const char* use;
  } used[] = {{c.current_object, 0, true, "the current command (current_object)"},
              {object::kModesOfOperation, 0, true, "the mode of operation"},
              {object::kHeartbeatProducer, 0, true, "the heartbeat period"},
              {object::kIdentity, object::kIdentityVendor, false, "the identity check"},
              {object::kIdentity, object::kIdentityProduct, false, "the identity check"}};
  for (const auto& u : used)
    if (std::string why = eds_refuses(eds, u.index, u.sub, 0, u.write); !why.empty())
      return {"eds", std::string("start-up uses ") + u.use + ", but " + why};
  return {};
}

// The EDS path as given, relative to the config file's directory unless absolute.
std::string resolve(const std::string& path, const std::string& config_file) {
  const std::filesystem::path p(path);
  if (p.is_absolute()) return path;
  const std::filesystem::path dir = std::filesystem::path(config_file).parent_path();
  return (dir / p).lexically_normal().string();
}

// `eds:` and `commissioning:` of one drive; the EDS checked against the drive's layout.
DriveCommissioning read_commissioning(MapReader& d, const DriveConfig& c) {
  DriveCommissioning dc;
  if (!d.has("eds")) {
    if (d.has("commissioning")) d.fail("commissioning", "needs the drive's eds: to be checked against");
    // Without one the drive is taken for family A, and checked and commissioned as one (a
    // real drive of another make then fails its identity check before anything is written).
    dc.eds_data = shared_builtin_eds(BuiltinEds::emulated_a);
    if (auto [key, why] = check_against_eds(c, *dc.eds_data); !why.empty())
      d.fail(d.has(key) ? key : "eds",
             why + " (no eds: given, so the drive is taken for the built-in family A; name its EDS)");
    return dc;
  }
  const std::string given = d.string("eds");
  std::shared_ptr<const Eds> eds;
  if (given.rfind(kBuiltinEdsPrefix, 0) == 0) {
    // One of the shipped files as compiled in: the same text, no file to find.
    const std::string name = given.substr(std::string_view(kBuiltinEdsPrefix).size());
    const BuiltinEds* which = nullptr;
    static constexpr BuiltinEds a = BuiltinEds::emulated_a, b = BuiltinEds::emulated_b;
    if (name == "pkmd-emulated-drive.eds") which = &a;
    if (name == "pkmd-emulated-drive-b.eds") which = &b;
    if (which == nullptr)
      d.fail("eds",
             "no built-in EDS '" + name +
                 "': the built-in ones are builtin:pkmd-emulated-drive.eds and builtin:pkmd-emulated-drive-b.eds");
    dc.eds = given;
    eds = shared_builtin_eds(*which);
  } else {
    dc.eds = resolve(given, d.file());
    try {
      eds = std::make_shared<const Eds>(load_eds(dc.eds));
    } catch (const EdsError& e) {
      d.fail("eds", e.what());
    }
  }
  dc.eds_data = eds;
  if (auto [key, why] = check_against_eds(c, *eds); !why.empty()) d.fail(d.has(key) ? key : "eds", why);
  if (!d.has("commissioning")) return dc;
  std::vector<MapReader> items = d.map_list("commissioning", 1, 512);
  for (MapReader& item : items) {
    ObjectWrite w;
    w.index = static_cast<std::uint16_t>(item.integer("index", "", Range::closed(0x1000, 0xFFFF)));
    w.sub = static_cast<std::uint8_t>(item.integer_or("subindex", 0, "", Range::closed(0, 255)));
    const EdsEntry* e = eds->find(w.index, w.sub);
    if (std::string why = eds_refuses(*eds, w.index, w.sub, 0, true); !why.empty()) item.fail("index", why);
    if (e->type->bits == 0 || e->type->is_real)
      item.fail("index", object_name(w.index, w.sub) + " is a " + e->type->name + ": only integer objects are written");
    // The value as the type allows it (32 bits at most here: the SDOs start-up sends).
    const int bits = std::min(e->type->bits, 32);
    const double lo = e->type->is_signed ? -std::ldexp(1.0, bits - 1) : 0.0;
    const double hi = e->type->is_signed ? std::ldexp(1.0, bits - 1) - 1 : std::ldexp(1.0, bits) - 1;
    w.value = item.integer("value", "", Range::closed(lo, hi));
    const auto limit = [&](const std::optional<EdsValue>& l) { return l ? l->for_node(c.node_id) : std::nullopt; };
    const auto low = limit(e->low_limit), high = limit(e->high_limit);
    if ((low && w.value < *low) || (high && w.value > *high))
      item.fail("value", std::to_string(w.value) + " lies outside " + object_name(w.index, w.sub) + "'s limits " +
                             (low ? std::to_string(*low) : std::string("-")) + ".." +
                             (high ? std::to_string(*high) : std::string("-")) + " (" + eds->file + " line " +
                             std::to_string(e->line) + ")");
    // The unit the value is in, where the object has one: the EDS names it in brackets
    // ("Current loop bandwidth [Hz]"), and a value meant in another unit is refused.
    if (item.has("unit")) {
      const std::string unit = item.string("unit");
      const auto open = e->name.rfind('['), close = e->name.rfind(']');
      const std::string eds_unit = open != std::string::npos && close != std::string::npos && close > open
                                       ? e->name.substr(open + 1, close - open - 1)
                                       : std::string();
      if (eds_unit.empty())
        item.fail("unit", object_name(w.index, w.sub) + " " + e->name + " has no unit in " + eds->file + " (line " +
                              std::to_string(e->line) + "): give the value alone");
      if (unit != eds_unit)
        item.fail("unit", "'" + unit + "', but " + object_name(w.index, w.sub) + " is in " + eds_unit + " (" +
                              eds->file + " line " + std::to_string(e->line) + ")");
    }
    item.finish();
    dc.writes.push_back(w);
  }
  return dc;
}

}  // namespace

BusLayout parse_buses(const YAML::Node& node, const std::string& file) {
  const int line = node.IsDefined() && !node.Mark().is_null() ? node.Mark().line + 1 : 0;
  MapReader can(node, file, "can", line);
  BusLayout layout;

  if (std::optional<MapReader> m = can.optional_map("master")) {
    layout.master.node_id =
        static_cast<std::uint8_t>(m->integer_or("node_id", layout.master.node_id, "", Range::closed(1, kMaxNodeId)));
    layout.master.heartbeat_period_ms = static_cast<std::uint16_t>(
        m->integer_or("heartbeat_period_ms", layout.master.heartbeat_period_ms, "ms", Range::closed(1, 65535)));
    m->finish();
  }
  std::vector<MapReader> buses = can.map_list("buses", 1, 16);
  for (MapReader& b : buses) {
    BusConfig c;
    c.name = b.string("name");
    if (c.name.empty()) b.fail("name", "must not be empty");
    // Required: a missing spec used to mean the in-process emulated drives, so a file meant
    // for the machine ran against a simulation without saying so.
    if (!b.has("spec"))
      b.fail("spec",
             "missing; expected the bus's transport: \"socketcan:IFNAME\" for the drives on a CAN "
             "interface, or \"loopback:NAME\" for the in-process emulated drives and plant");
    c.spec = b.string("spec");
    if (const BusSpecParse p = parse_bus_spec(c.spec); !p.ok) b.fail("spec", p.error);
    c.bitrate = b.number_or("bitrate", c.bitrate, "bit/s", Range::left_open(0.0, 1.0e6));
    c.fd = b.boolean_or("fd", c.fd);
    c.data_bitrate = b.number_or("data_bitrate", c.data_bitrate, "bit/s", Range::closed(0.0, 1.5e7));
    if (c.data_bitrate > 0.0 && !c.fd) b.fail("data_bitrate", "needs fd: true");
    if (c.data_bitrate > 0.0 && c.data_bitrate < c.bitrate) b.fail("data_bitrate", "must be >= bitrate");
    c.load_limit = b.number_or("load_limit", c.load_limit, "", Range::left_open(0.0, 1.0));
    const auto overflow = b.integer_or("sync_counter_overflow", 0, "", Range::closed(0, 240));
    if (overflow == 1) b.fail("sync_counter_overflow", "must be 0 (no counter) or in [2, 240]");
    c.sync_counter_overflow = static_cast<std::uint8_t>(overflow);
    b.finish();
    for (const BusConfig& other : layout.buses) {
      if (other.name == c.name) b.fail("name", "bus name '" + c.name + "' used twice");
    }
    layout.buses.push_back(c);
  }

  if (!can.has("drives")) {
    if (layout.buses.size() != 3) {
      can.fail("drives", "required unless there are exactly three buses (the default layout: drive j on bus j / 2)");
    }
    const BusLayout def = default_bus_layout();
    layout.drives = def.drives;
    // No EDS named: each drive is taken for the built-in family A (as a drive without eds:).
    DriveCommissioning a;
    a.eds_data = shared_builtin_eds(BuiltinEds::emulated_a);
    layout.commissioning.assign(layout.drives.size(), a);
  } else {
    std::vector<MapReader> drives = can.map_list("drives", 1, 64);
    // First pass: node ids and buses, needed for the default shared RPDO.
    struct Partial {
      std::uint8_t node;
      std::size_t bus;
    };
    std::vector<Partial> partial;
    for (MapReader& d : drives) {
      const auto node_id = static_cast<std::uint8_t>(d.integer("node_id", "", Range::closed(1, kMaxNodeId)));
      const std::string bus_name = d.string("bus");
      std::size_t bus = layout.buses.size();
      for (std::size_t b = 0; b < layout.buses.size(); ++b) {
        if (layout.buses[b].name == bus_name) bus = b;
      }
      if (bus == layout.buses.size()) d.fail("bus", "no bus named '" + bus_name + "' in can.buses");
      partial.push_back({node_id, bus});
    }
    for (std::size_t j = 0; j < drives.size(); ++j) {
      MapReader& d = drives[j];
      const Partial p = partial[j];
      std::size_t slot = 0, on_bus = 0;
      std::uint8_t first_node = p.node;
      for (std::size_t k = 0; k < partial.size(); ++k) {
        if (partial[k].bus != p.bus) continue;
        if (on_bus == 0) first_node = partial[k].node;
        if (k < j) ++slot;
        ++on_bus;
      }
      DriveConfig c = on_bus == 2 ? default_drive(p.node, p.bus, rpdo_id(1, first_node), static_cast<unsigned>(slot))
                                  : default_drive(p.node, p.bus, rpdo_id(1, p.node), 0);
      if (on_bus != 2) c.rpdo = make_pdo(rpdo_id(1, p.node), {PdoEntry::object(object::kTargetCurrent, 0, 16)});
      if (d.has("current_unit")) {
        c.current_unit = d.choice<CurrentUnit>(
            "current_unit", {{"mA", CurrentUnit::milliamp}, {"per_mille", CurrentUnit::per_mille_rated}});
      }
      const std::uint16_t default_object =
          c.current_unit == CurrentUnit::milliamp ? object::kTargetCurrent : object::kTargetTorque;
      c.current_object =
          static_cast<std::uint16_t>(d.integer_or("current_object", default_object, "", Range::closed(0x2000, 0x6FFF)));
      if (c.current_object != object::kTargetCurrent) {
        // Re-point the default RPDO's current entry at the configured object.
        for (std::size_t i = 0; i < c.rpdo.count; ++i) {
          if (c.rpdo.entries[i].index == object::kTargetCurrent) c.rpdo.entries[i].index = c.current_object;
        }
      }
      c.rated_current = d.number_or("rated_current", c.rated_current, "A", yaml::bounds::current);
      c.heartbeat_period_ms = static_cast<std::uint16_t>(
          d.integer_or("heartbeat_period_ms", c.heartbeat_period_ms, "ms", Range::closed(1, 65535)));
      c.heartbeat_timeout_ms = static_cast<std::uint16_t>(
          d.integer_or("heartbeat_timeout_ms", c.heartbeat_timeout_ms, "ms", Range::closed(1, 65535)));
      c.master_heartbeat_timeout_ms = static_cast<std::uint16_t>(
          d.integer_or("master_heartbeat_timeout_ms", c.master_heartbeat_timeout_ms, "ms", Range::closed(0, 65535)));
      c.abort_connection_option = static_cast<std::int16_t>(
          d.integer_or("abort_connection_option", c.abort_connection_option, "", Range::closed(0, 3)));
      c.rpdo_timeout_ms =
          static_cast<std::uint16_t>(d.integer_or("rpdo_timeout_ms", c.rpdo_timeout_ms, "ms", Range::closed(0, 65535)));
      c.status_inhibit_100us = static_cast<std::uint16_t>(
          d.integer_or("status_inhibit_100us", c.status_inhibit_100us, "100 us", Range::closed(0, 65535)));
      c.direction = static_cast<std::int8_t>(d.integer_or("direction", c.direction, "", Range::closed(-1, 1)));
      if (c.direction == 0) d.fail("direction", "must be 1 or -1 (the drive's counts and force against the strut's)");
      c.position_offset = static_cast<std::int32_t>(
          d.integer_or("position_offset", c.position_offset, "counts", Range::closed(-2147483648.0, 2147483647.0)));
      c.status_event_ms =
          static_cast<std::uint16_t>(d.integer_or("status_event_ms", c.status_event_ms, "ms", Range::closed(0, 65535)));
      if (std::optional<MapReader> id = d.optional_map("identity")) {
        c.identity.vendor_id = static_cast<std::uint32_t>(
            id->integer_or("vendor_id", c.identity.vendor_id, "", Range::closed(0, 4294967295.0)));
        c.identity.product_code = static_cast<std::uint32_t>(
            id->integer_or("product_code", c.identity.product_code, "", Range::closed(0, 4294967295.0)));
        c.identity.check = id->boolean_or("check", c.identity.check);
        id->finish();
      }
      const bool fd = layout.buses[p.bus].fd;
      if (auto m = read_pdo(d, "tpdo", fd)) c.tpdo = *m;
      if (auto m = read_pdo(d, "status_tpdo", fd)) c.status_tpdo = *m;
      if (auto m = read_pdo(d, "rpdo", fd)) c.rpdo = *m;
      if (auto m = read_pdo(d, "control_rpdo", fd)) c.control_rpdo = *m;
      DriveCommissioning dc = read_commissioning(d, c);
      d.finish();
      layout.drives.push_back(c);
      layout.commissioning.push_back(std::move(dc));
    }
  }
  can.finish();

  // Cross-key checks name the section they concern (MapReader::fail throws the ConfigError).
  const std::string problem = validate_layout(layout);
  if (!problem.empty()) can.fail(can.has("drives") ? "drives" : "buses", problem);
  return layout;
}

}  // namespace pkmd::canopen
