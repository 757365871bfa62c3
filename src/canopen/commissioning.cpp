// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/commissioning.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pkmd/canopen/cia402.hpp"
#include "pkmd/canopen/eds.hpp"
#include "pkmd/canopen/objects.hpp"

namespace pkmd::canopen {

const char* to_string(StartupError e) noexcept {
  switch (e) {
    case StartupError::none: return "none";
    case StartupError::sdo_timeout: return "SDO timeout";
    case StartupError::sdo_abort: return "SDO abort";
    case StartupError::sdo_protocol: return "SDO protocol error";
    case StartupError::vendor_mismatch: return "vendor id mismatch";
    case StartupError::product_mismatch: return "product code mismatch";
    case StartupError::device_type_mismatch: return "not a CiA 402 drive";
    case StartupError::value_mismatch: return "value differs from the configuration";
    case StartupError::readback_mismatch: return "read back another value than written";
    case StartupError::mode_not_accepted: return "mode of operation not accepted";
    case StartupError::boot_timeout: return "no boot-up after reset communication";
    case StartupError::send_failed: return "send failed";
    case StartupError::rebooting: return "the drive kept resetting itself (boot-up) while being configured";
    case StartupError::bad_plan: return "cannot be commissioned as configured";
  }
  return "?";
}

const char* to_string(StepKind k) noexcept {
  switch (k) {
    case StepKind::check: return "check";
    case StepKind::read: return "read";
    case StepKind::write: return "write";
    case StepKind::poll: return "poll";
    case StepKind::read_statusword: return "read";
  }
  return "?";
}

namespace {

constexpr std::uint32_t kCobInvalid = 0x80000000U;
constexpr std::uint32_t kCobMask = 0xBFFFFFFFU;  // bit 30 (RTR) is the drive's to set
constexpr std::uint16_t kRpdoComm = 0x1400, kRpdoMap = 0x1600, kTpdoComm = 0x1800, kTpdoMap = 0x1A00;

// The objects a CiA 301/402 drive without EDS is taken to have: index, sub (0xFF: any), size.
struct Generic {
  std::uint16_t index;
  std::uint8_t sub;
  std::uint8_t size;
};
constexpr Generic kGeneric[] = {
    {0x1000, 0, 4}, {0x1006, 0, 4}, {0x1016, 1, 4}, {0x1017, 0, 2}, {0x1018, 1, 4}, {0x1018, 2, 4},
    {0x1019, 0, 1}, {0x6007, 0, 2}, {0x6041, 0, 2}, {0x6060, 0, 1}, {0x6061, 0, 1}, {0x6075, 0, 4},
};

// CiA 301's layout of a PDO communication object (sub 1 COB-ID, 2 transmission type, 3
// inhibit time, 5 event timer) or mapping object (sub 0 count, then the entries) [bytes];
// 0: no such sub-index.
std::uint8_t pdo_sub_size(std::uint16_t index, std::uint8_t sub) {
  const bool comm = index < kRpdoMap || (index >= kTpdoComm && index < kTpdoMap);
  if (comm) return sub == 1 ? 4 : sub == 2 ? 1 : (sub == 3 || sub == 5) ? 2 : 0;
  return sub == 0 ? 1 : sub <= kMaxPdoEntries ? 4 : 0;
}

struct Planner {
  const BusLayout& layout;
  std::size_t j;
  const DriveConfig& d;
  const Eds* eds;
  CommissioningPlan plan;

  std::string key(const std::string& k) const { return "can.drives[" + std::to_string(j) + "]." + k; }
  static std::string format(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return b;
  }

  bool pdo_object(std::uint16_t index) const {
    return (index >= kRpdoComm && index < kRpdoComm + 4) || (index >= kRpdoMap && index < kRpdoMap + 4) ||
           (index >= kTpdoComm && index < kTpdoComm + 4) || (index >= kTpdoMap && index < kTpdoMap + 4);
  }
  // Size [bytes] of (index, sub), 0 when the drive has no such object.
  std::uint8_t size(std::uint16_t index, std::uint8_t sub) const {
    if (eds != nullptr) {
      const EdsEntry* e = eds->find(index, sub);
      if (e == nullptr || e->type == nullptr || e->type->bits == 0 || e->type->bits > 32) return 0;
      return static_cast<std::uint8_t>(e->type->bits / 8);
    }
    for (const Generic& g : kGeneric)
      if (g.index == index && g.sub == sub) return g.size;
    if (pdo_object(index)) return (index & 0xFFU) > 1 ? 0 : pdo_sub_size(index, sub);  // PDOs 1 and 2
    if (index == d.current_object && sub == 0) return 2;
    return 0;
  }
  bool has(std::uint16_t index, std::uint8_t sub = 0) const { return size(index, sub) != 0; }
  // CiA 301's predefined connection set: TPDO1..4 0x180/0x280/0x380/0x480 + node, RPDO1..4
  // 0x200/0x300/0x400/0x500 + node.
  std::uint32_t predefined_cob(std::uint16_t comm) const {
    const std::uint32_t n = comm & 0x3U;
    const std::uint32_t base = comm >= kTpdoComm ? 0x180U + 0x100U * n : 0x200U + 0x100U * n;
    return base + d.node_id;
  }
  bool can_write(std::uint16_t index, std::uint8_t sub = 0) const {
    if (eds == nullptr) return has(index, sub);
    const EdsEntry* e = eds->find(index, sub);
    return e != nullptr && writable(e->access);
  }
  std::int64_t eds_default(std::uint16_t index, std::uint8_t sub, std::int64_t fallback) const {
    if (eds == nullptr) return fallback;
    const EdsEntry* e = eds->find(index, sub);
    if (e == nullptr || !e->default_value) return fallback;
    return e->default_value->for_node(d.node_id).value_or(fallback);
  }
  std::string describe_object(std::uint16_t index, std::uint8_t sub) const {
    char b[16];
    std::snprintf(b, sizeof b, "0x%04X:%02X", index, sub);
    return b;
  }

  // The size CiA 301/402 give an object start-up derives [bytes]; 0: not one of them.
  std::uint8_t profile_size(std::uint16_t index, std::uint8_t sub) const {
    if (pdo_object(index)) return pdo_sub_size(index, sub);
    for (const Generic& g : kGeneric)
      if (g.index == index && (g.sub == sub || index == 0x1016)) return g.size;
    switch (index) {
      case 0x6072:
      case 0x6073: return 2;
      case 0x607E:
      case 0x60C2: return 1;
      default: return 0;
    }
  }

  void step(StepKind kind, std::uint16_t index, std::uint8_t sub, std::uint32_t value, const char* what,
            std::string source, std::uint32_t mask = 0xFFFFFFFF,
            StartupError mismatch = StartupError::readback_mismatch) {
    CommissioningStep s;
    s.kind = kind;
    s.index = index;
    s.sub = sub;
    s.size = size(index, sub);
    // An object start-up derives must have its profile's type: a 16-bit COB-ID would drop bit
    // 31 (the PDO would stay valid while it is remapped), a 16-bit 0x1016 entry the node id.
    const std::uint8_t expected = profile_size(index, sub);
    if (eds != nullptr && expected != 0 && s.size != 0 && s.size != expected &&
        source.find("commissioning[") == std::string::npos) {
      const EdsEntry* e = eds->find(index, sub);
      fail(describe_object(index, sub) + " is a " + (e != nullptr ? e->type->name : "?") + " in the EDS" +
           (e != nullptr ? " (line " + std::to_string(e->line) + ")" : "") + "; CiA 301/402 define it as " +
           std::to_string(8 * expected) + " bits");
    }
    if (s.size == 0) s.size = expected != 0 ? expected : 4;
    s.value = s.size >= 4 ? value : value & ((1U << (8U * s.size)) - 1U);
    s.mask = s.size >= 4 ? mask : mask & ((1U << (8U * s.size)) - 1U);
    s.mismatch = kind == StepKind::write ? StartupError::readback_mismatch : mismatch;
    s.what = what;
    s.source = std::move(source);
    if (eds != nullptr) judge_against_eds(s, value);
    plan.steps.push_back(std::move(s));
  }

  static std::string hex(std::uint32_t v, int bytes) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%0*X", 2 * std::clamp(bytes, 1, 4), v);
    return b;
  }
  bool on_loopback() const {
    return d.bus < layout.buses.size() &&
           parse_bus_spec(layout.buses[d.bus].spec).spec.kind == drivers::BusKind::loopback;
  }

  // Every value start-up sends or expects, against the drive's EDS, at load: a write the
  // drive would abort (0x06090031, value too high: pkmd exited 69 at step 35 of 45) or a check
  // it would fail (its identity) is the config's error, named by its key and the EDS line.
  void judge_against_eds(const CommissioningStep& s, std::uint32_t unmasked) {
    const EdsEntry* e = eds->find(s.index, s.sub);
    if (e == nullptr || e->type == nullptr || e->type->bits == 0 || e->type->bits > 32 || e->type->is_real) return;
    const std::string object = describe_object(s.index, s.sub) + " " + e->name;
    const std::string where = " (" + eds->file + " line " + std::to_string(e->line) + ")";
    // A config key ("can.drives[0].rated_current"), not "CiA 402" or "EDS default".
    const std::string key = s.source.find('.') != std::string::npos ? s.source : "";
    // The config error names the key (error_key); the value is said in the object's unit.
    if (s.kind == StepKind::write) {
      const std::uint32_t max = s.size >= 4 ? 0xFFFFFFFFU : (1U << (8U * s.size)) - 1U;
      if (unmasked > max)
        return fail(std::to_string(unmasked) + " does not fit " + object + ", a " + e->type->name + where, key);
      // As the drive reads it: signed types sign-extended from their size.
      std::int64_t v = s.value;
      if (e->type->is_signed && s.size < 4 && (s.value >> (8U * s.size - 1U)) != 0)
        v -= static_cast<std::int64_t>(1) << (8U * s.size);
      else if (e->type->is_signed && s.size >= 4)
        v = static_cast<std::int32_t>(s.value);
      const auto limit = [&](const std::optional<EdsValue>& l) { return l ? l->for_node(d.node_id) : std::nullopt; };
      const auto low = limit(e->low_limit), high = limit(e->high_limit);
      if ((low && v < *low) || (high && v > *high))
        fail("start-up would write " + object + " = " + std::to_string(v) + ", " +
                 (low && v < *low ? "below its LowLimit " + std::to_string(*low)
                                  : "above its HighLimit " + std::to_string(*high)) +
                 where + ": the drive would refuse it (SDO abort 0x0609003" + (low && v < *low ? "2" : "1") + ")",
             key);
      return;
    }
    if (s.kind != StepKind::check || !e->default_value) return;
    const auto dv = e->default_value->for_node(d.node_id);
    if (!dv) return;
    const std::uint32_t def =
        static_cast<std::uint32_t>(*dv) & (s.size >= 4 ? 0xFFFFFFFFU : (1U << (8U * s.size)) - 1U);
    if ((def & s.mask) == (s.value & s.mask)) return;
    const std::string both = "start-up checks " + object + " == " + hex(s.value & s.mask, s.size) +
                             ", but the EDS's DefaultValue is " + hex(def & s.mask, s.size) + where;
    // The emulated drives are their EDS: the check would fail at every start. A real drive
    // may hold another value than its EDS's default (one EDS for a family of products, a
    // motor parameter set with the vendor's tool): checked against the drive at start-up.
    if (on_loopback())
      return fail(both + ": the loopback bus's emulated drive answers the EDS's value, so start-up would fail; set " +
                      (key.empty() ? std::string("the config") : s.source) + " to " + hex(def & s.mask, s.size) +
                      " or name the drive's EDS",
                  key);
    plan.notes.push_back("warning: " + (key.empty() ? std::string() : key + ": ") + both +
                         "; a real drive may differ from its EDS's default (one EDS for several products, a value "
                         "set with the vendor's tool): start-up checks the drive itself and refuses a mismatch");
  }
  void write(std::uint16_t index, std::uint8_t sub, std::uint32_t value, const char* what, std::string source,
             std::uint32_t mask = 0xFFFFFFFF) {
    step(StepKind::write, index, sub, value, what, std::move(source), mask);
  }
  void fail(std::string why, std::string key = {}) {
    if (!plan.error.empty()) return;
    plan.error = std::move(why);
    plan.error_key = std::move(key);
  }
  void require(std::uint16_t index, std::uint8_t sub, const std::string& use) {
    if (!can_write(index, sub))
      fail(describe_object(index, sub) + " " + use + ": the drive's EDS has no writable " +
           describe_object(index, sub));
  }

  void identity() {
    step(StepKind::check, object::kDeviceType, 0, 402, "device type (profile in the low word)", "CiA 402", 0xFFFF,
         StartupError::device_type_mismatch);
    const bool check = d.identity.check;
    step(check ? StepKind::check : StepKind::read, object::kIdentity, object::kIdentityVendor, d.identity.vendor_id,
         "vendor id", key("identity.vendor_id"), 0xFFFFFFFF, StartupError::vendor_mismatch);
    step(check ? StepKind::check : StepKind::read, object::kIdentity, object::kIdentityProduct, d.identity.product_code,
         "product code", key("identity.product_code"), 0xFFFFFFFF, StartupError::product_mismatch);
  }

  // One PDO by the CiA 301 mapping procedure.
  void pdo(std::uint16_t comm, std::uint16_t map, const PdoMapping& m, std::uint8_t type, const std::string& role,
           bool rx) {
    if (!has(comm, 1) || !has(map, 0)) {
      if (m.used())
        plan.notes.push_back(role + ": the EDS has no " + describe_object(comm, 1) + " / " + describe_object(map, 0) +
                             ": the drive's own PDO layout must be the configured one (not written, not checked)");
      return;
    }
    const std::string src = key(role);
    // After the reset communication the drive holds its power-on COB-ID (the EDS default, or
    // CiA 301's predefined connection set): it is made not valid with that identifier, since a
    // strict stack refuses a new one on a valid PDO; bit 30 (RTR) stays as the drive has it.
    const auto power_on = static_cast<std::uint32_t>(eds_default(comm, 1, predefined_cob(comm)));
    const std::uint32_t rtr = power_on & 0x40000000U;
    if (!can_write(comm, 1)) {
      fail(describe_object(comm, 1) + " (" + role +
           " COB-ID) cannot be written (EDS AccessType): a fixed PDO; "
           "map it in the config as the drive has it and remove the EDS's communication object, or choose another "
           "drive");
      return;
    }
    if (!m.used()) {
      write(comm, 1, kCobInvalid | rtr | (power_on & 0x7FF), "COB-ID (not valid: unused)", src, kCobMask);
      return;
    }
    for (std::uint8_t sub : {std::uint8_t{2}, std::uint8_t{0}}) {
      const std::uint16_t at = sub == 0 ? map : comm;
      if (!can_write(at, sub)) {
        fail(describe_object(at, sub) + " (" + role + ") cannot be written (EDS AccessType)");
        return;
      }
    }
    write(comm, 1, kCobInvalid | rtr | (power_on & 0x7FF), "COB-ID (not valid while mapping)", src, kCobMask);
    write(comm, 2, type, type == 255 ? "transmission type (event-driven)" : "transmission type (synchronous)", src);
    if (!rx && type == 255) {
      if (can_write(comm, 3)) {
        write(comm, 3, d.status_inhibit_100us, "inhibit time [100 us]", key("status_inhibit_100us"));
      } else {
        plan.notes.push_back(role + ": no writable inhibit time " + describe_object(comm, 3) +
                             ": the drive sends its statusword on every change (priced at one frame a cycle)");
      }
      if (can_write(comm, 5)) {
        write(comm, 5, d.status_event_ms, "event timer [ms]", key("status_event_ms"));
      } else {
        plan.notes.push_back(role + ": no writable event timer " + describe_object(comm, 5) +
                             ": the statusword is sent on changes only");
      }
    }
    if (rx && type == 1) {
      if (can_write(comm, 5)) {
        write(comm, 5, d.rpdo_timeout_ms, "deadline (event timer) [ms]", key("rpdo_timeout_ms"));
      } else if (d.rpdo_timeout_ms != 0) {
        plan.notes.push_back(role + ": no writable " + describe_object(comm, 5) +
                             ": the drive has no RPDO deadline (rpdo_timeout_ms not applied); it relies on "
                             "the consumer heartbeat and its own watchdog");
      }
    }
    write(map, 0, 0, "mapping count 0 (mapping may change)", src);
    for (std::uint8_t i = 0; i < m.count; ++i) {
      const PdoEntry& e = m.entries[i];
      if (!has(map, static_cast<std::uint8_t>(i + 1))) {
        fail(role + " maps " + std::to_string(m.count) + " objects; the drive's " + describe_object(map, 0) +
             " takes fewer");
        return;
      }
      write(map, static_cast<std::uint8_t>(i + 1),
            static_cast<std::uint32_t>(e.index) << 16 | static_cast<std::uint32_t>(e.subindex) << 8 | e.bits,
            e.is_dummy() ? "mapped dummy" : "mapped object", src);
    }
    write(map, 0, m.count, "mapping count", src);
    write(comm, 1, rtr | m.cob_id, "COB-ID (valid)", src, kCobMask);
  }

  void pdos() {
    pdo(kTpdoComm, kTpdoMap, d.tpdo, 1, "tpdo", false);
    pdo(kTpdoComm + 1, kTpdoMap + 1, d.status_tpdo, 255, "status_tpdo", false);
    pdo(kRpdoComm, kRpdoMap, d.rpdo, 1, "rpdo", true);
    pdo(kRpdoComm + 1, kRpdoMap + 1, d.control_rpdo, 255, "control_rpdo", true);
    for (std::uint16_t n = 2; n < 4; ++n) {  // whatever else the drive would send or take
      for (std::uint16_t comm :
           {static_cast<std::uint16_t>(kTpdoComm + n), static_cast<std::uint16_t>(kRpdoComm + n)}) {
        if (!has(comm, 1)) continue;
        const auto power_on = static_cast<std::uint32_t>(eds_default(comm, 1, 0));
        if (!can_write(comm, 1)) {
          fail(describe_object(comm, 1) + " (a PDO pkmd does not use) cannot be written: it could not be switched off");
          return;
        }
        write(comm, 1, kCobInvalid | (power_on & 0x4000'07FFU), "COB-ID (not valid: unused by pkmd)", "EDS default",
              kCobMask);
      }
    }
  }

  void mode() {
    write(object::kModesOfOperation, 0, kModeCyclicSyncTorque, "modes of operation (cyclic synchronous torque)",
          "CiA 402");
    step(StepKind::poll, object::kModesDisplay, 0, kModeCyclicSyncTorque, "modes of operation display", "CiA 402", 0xFF,
         StartupError::mode_not_accepted);
  }

  void scaling() {
    const bool limits = can_write(0x6073) || can_write(0x6072);
    const bool per_mille = d.current_unit == CurrentUnit::per_mille_rated;
    const auto rated_ma = static_cast<std::uint32_t>(std::lround(d.rated_current * 1000.0));
    if (per_mille || limits) {
      if (!has(object::kMotorRatedCurrent)) {
        fail(std::string(per_mille ? "the current is in per mille of the rated current"
                                   : "the drive's current limits 0x6072/0x6073 are in per mille of the rated current") +
             ", but the EDS has no 0x6075");
        return;
      }
      if (per_mille && can_write(object::kMotorRatedCurrent)) {
        // The unit of the command: the config's rated current is what pkmd scales with.
        write(object::kMotorRatedCurrent, 0, rated_ma, "motor rated current [mA]", key("rated_current"));
      } else {
        // A motor parameter pkmd does not own (in mA mode it only scales the limits): the
        // drive's value must be the config's, never overwritten with a default.
        step(StepKind::check, object::kMotorRatedCurrent, 0, rated_ma, "motor rated current [mA]", key("rated_current"),
             0xFFFFFFFF, StartupError::value_mismatch);
      }
    }
    if (!limits) {
      if (per_mille)
        plan.notes.push_back("no writable 0x6072/0x6073: the drive's own current limit must cover the peak current");
      return;
    }
    const double pm = std::ceil(d.peak_current / d.rated_current * 1000.0);
    for (const auto& [index, what] : {std::pair<std::uint16_t, const char*>{0x6073, "max current [per mille of rated]"},
                                      {0x6072, "max torque [per mille of rated]"}}) {
      if (!can_write(index)) continue;
      const EdsEntry* e = eds != nullptr ? eds->find(index, 0) : nullptr;
      const auto high = e != nullptr && e->high_limit ? e->high_limit->for_node(d.node_id) : std::nullopt;
      if (pm > 65535.0 || (high && pm > static_cast<double>(*high))) {
        fail("the peak current " + format(d.peak_current) + " A is " + std::to_string(static_cast<long>(pm)) +
                 " per mille of the rated " + format(d.rated_current) + " A, above what " + describe_object(index, 0) +
                 " takes (" + (high ? std::to_string(*high) : std::string("65535")) + ")",
             "machine.drives.current_limit");
        return;
      }
      write(index, 0, static_cast<std::uint32_t>(pm), what, "machine.drives.current_limit");
    }
  }

  // Position: pkmd applies direction and offset (DriveConfig); a drive that would invert by
  // itself (0x607E polarity: bit 7 position, bit 6 velocity) is told not to.
  void polarity() {
    if (can_write(0x607E)) write(0x607E, 0, 0, "polarity (pkmd applies the direction)", key("direction"));
  }

  void supervision() {
    if (d.master_heartbeat_timeout_ms != 0) {
      if (!can_write(0x1016, 1)) {
        fail(
            "the drive cannot watch pkmd's heartbeat: its EDS has no writable 0x1016:01 (set "
            "master_heartbeat_timeout_ms: 0 to run without)");
      } else {
        write(0x1016, 1, static_cast<std::uint32_t>(layout.master.node_id) << 16 | d.master_heartbeat_timeout_ms,
              "consumer heartbeat: pkmd's node << 16 | time [ms]", key("master_heartbeat_timeout_ms"));
      }
    } else if (can_write(0x1016, 1)) {
      write(0x1016, 1, 0, "consumer heartbeat (off)", key("master_heartbeat_timeout_ms"));
    }
    if (can_write(0x6007)) {
      write(0x6007, 0, static_cast<std::uint16_t>(d.abort_connection_option), "abort connection option",
            key("abort_connection_option"));
    } else {
      plan.notes.push_back("no 0x6007 in the EDS: the drive's reaction to a lost master is its own");
    }
    // 0x1019 first: CiA 301 lets it change only while 0x1006 is 0 (its value after the reset
    // communication), and strict stacks abort the write once 0x1006 is set.
    const std::uint8_t overflow = layout.buses[d.bus].sync_counter_overflow;
    if (overflow != 0) {
      if (!can_write(object::kSyncCounterOverflow))
        fail("the bus sends a SYNC counter, but the drive's EDS has no writable 0x1019");
      else
        write(object::kSyncCounterOverflow, 0, overflow, "SYNC counter overflow", "can.buses.sync_counter_overflow");
    } else if (can_write(object::kSyncCounterOverflow)) {
      write(object::kSyncCounterOverflow, 0, 0, "SYNC counter overflow (no counter)",
            "can.buses.sync_counter_overflow");
    }
    const auto us = static_cast<std::uint32_t>(layout.cycle_period_ns / 1000);
    if (can_write(0x1006)) write(0x1006, 0, us, "communication cycle period [us]", "controller.rate");
    if (can_write(0x60C2, 1) && can_write(0x60C2, 2)) {
      // value x 10^index s, value an UNSIGNED8: the finest exact one (500 us: 50 x 10^-5).
      bool written = false;
      std::int64_t unit_ns = 1000;  // 10^-6 s
      for (int exponent = -6; exponent <= -3 && !written; ++exponent, unit_ns *= 10) {
        if (layout.cycle_period_ns % unit_ns != 0 || layout.cycle_period_ns / unit_ns > 255) continue;
        write(0x60C2, 1, static_cast<std::uint32_t>(layout.cycle_period_ns / unit_ns),
              "interpolation time period value", "controller.rate");
        write(0x60C2, 2, static_cast<std::uint8_t>(static_cast<std::int8_t>(exponent)),
              "interpolation time index (10^n s)", "controller.rate");
        written = true;
      }
      if (!written)
        plan.notes.push_back("the cycle (" + std::to_string(layout.cycle_period_ns) +
                             " ns) is no UNSIGNED8 x 10^-6..-3 s: 0x60C2 left as the drive has it");
    }
  }

  void heartbeat() {
    write(object::kHeartbeatProducer, 0, d.heartbeat_period_ms, "producer heartbeat time [ms]",
          key("heartbeat_period_ms"));
    plan.steps.back().arms_heartbeat = true;
  }

  void config_writes() {
    if (j >= layout.commissioning.size()) return;
    const auto& writes = layout.commissioning[j].writes;
    for (std::size_t k = 0; k < writes.size(); ++k) {
      const ObjectWrite& w = writes[k];
      for (const CommissioningStep& s : plan.steps) {
        if (s.index == w.index && s.sub == w.sub && s.kind == StepKind::write) {
          fail(key("commissioning[" + std::to_string(k) + "]") + " writes " + describe_object(w.index, w.sub) +
               ", which start-up derives from " + s.source + "; set that instead");
          return;
        }
      }
      const std::string at = key("commissioning[" + std::to_string(k) + "]");
      if (w.index >= 0x1400 && w.index <= 0x1BFF) {
        fail(at + " writes the PDO object " + describe_object(w.index, w.sub) +
             "; PDOs are set from tpdo/status_tpdo/rpdo/control_rpdo");
        return;
      }
      // What the cycle and the state machine own, and what start-up cannot undo.
      const struct {
        std::uint16_t index;
        const char* why;
      } owned[] = {{object::kControlword, "the controlword is the CiA 402 state machine's"},
                   {object::kModesOfOperation, "the mode is derived (10, cyclic synchronous torque)"},
                   {object::kTargetCurrent, "a target current is the controller's to command"},
                   {object::kTargetTorque, "a target torque is the controller's to command"},
                   {d.current_object, "the current object is the controller's to command"},
                   {0x1016, "the consumer heartbeat is derived (master_heartbeat_timeout_ms, can.master.node_id)"},
                   {0x1010, "storing parameters would make this start-up's values the drive's power-on ones"},
                   {0x1011, "restoring defaults would undo what start-up wrote"}};
      for (const auto& o : owned) {
        if (w.index == o.index) {
          fail(at + " writes " + describe_object(w.index, w.sub) + ": " + o.why);
          return;
        }
      }
      write(w.index, w.sub, static_cast<std::uint32_t>(w.value), "configured value",
            key("commissioning[" + std::to_string(k) + "]"));
    }
  }
};

}  // namespace

CommissioningPlan build_commissioning_plan(const BusLayout& layout, std::size_t j) {
  const Eds* eds = j < layout.commissioning.size() ? layout.commissioning[j].eds_data.get() : nullptr;
  Planner p{layout, j, layout.drives[j], eds, {}};
  p.identity();
  p.pdos();
  p.mode();
  p.scaling();
  p.polarity();
  p.supervision();
  p.heartbeat();
  p.config_writes();
  p.step(StepKind::read_statusword, object::kStatusword, 0, 0, "statusword", "CiA 402");
  return std::move(p.plan);
}

std::string describe(const CommissioningStep& s) {
  char b[96];
  const int digits = 2 * s.size;
  switch (s.kind) {
    case StepKind::write:
      std::snprintf(b, sizeof b, "write 0x%04X:%02X = 0x%0*X", s.index, s.sub, digits, s.value);
      break;
    case StepKind::check:
    case StepKind::poll:
      if (s.mask == (s.size >= 4 ? 0xFFFFFFFFU : (1U << (8U * s.size)) - 1U)) {
        std::snprintf(b, sizeof b, "%-5s 0x%04X:%02X == 0x%0*X", to_string(s.kind), s.index, s.sub, digits, s.value);
      } else {
        std::snprintf(b, sizeof b, "%-5s 0x%04X:%02X & 0x%0*X == 0x%0*X", to_string(s.kind), s.index, s.sub, digits,
                      s.mask, digits, s.value);
      }
      break;
    case StepKind::read:
    case StepKind::read_statusword: std::snprintf(b, sizeof b, "read  0x%04X:%02X", s.index, s.sub); break;
  }
  return std::string(b) + "  " + s.what + "  [" + s.source + "]";
}

}  // namespace pkmd::canopen
