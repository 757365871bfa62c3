// SPDX-License-Identifier: Apache-2.0
#include "pkmd/sim/fault_schedule.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace pkmd::sim {
namespace {

constexpr std::array<const char*, kFaultKindCount> kNames = {
    "drive_fault", "stuck_encoder", "encoder_jump", "drop_tx",         "delay_tx", "corrupt_tx",
    "silence",     "bus_off",       "block",        "safe_torque_off", "clear"};

std::string quoted(std::string_view s) {
  std::string q;
  q.append("'").append(s).append("'");
  return q;
}

// Decimal or 0x-hex, optionally signed; the whole text.
std::optional<std::int64_t> parse_int(std::string_view t) {
  bool neg = false;
  if (!t.empty() && (t.front() == '-' || t.front() == '+')) {
    neg = t.front() == '-';
    t.remove_prefix(1);
  }
  int base = 10;
  if (t.size() > 2 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X')) {
    base = 16;
    t.remove_prefix(2);
  }
  if (t.empty()) return std::nullopt;
  std::int64_t v = 0;
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v, base);
  if (ec != std::errc{} || ptr != t.data() + t.size()) return std::nullopt;
  return neg ? -v : v;
}

std::optional<double> parse_seconds(std::string_view t) {
  if (t.empty()) return std::nullopt;
  double v = 0;
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (ec != std::errc{} || ptr != t.data() + t.size()) return std::nullopt;
  return v;
}

}  // namespace

const char* to_string(FaultKind k) noexcept {
  const auto i = static_cast<std::size_t>(k);
  return i < kNames.size() ? kNames[i] : "unknown";
}

std::optional<FaultKind> fault_kind_from_string(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kNames.size(); ++i)
    if (name == kNames[i]) return static_cast<FaultKind>(i);
  return std::nullopt;
}

std::string fault_kind_names() {
  std::string s;
  for (std::size_t i = 0; i < kNames.size(); ++i) s.append(i ? ", " : "").append(kNames[i]);
  return s;
}

bool fault_kind_takes_value(FaultKind k) noexcept {
  switch (k) {
    case FaultKind::drive_fault:
    case FaultKind::encoder_jump:
    case FaultKind::drop_tx:
    case FaultKind::delay_tx:
    case FaultKind::corrupt_tx:
    case FaultKind::clear: return true;
    case FaultKind::stuck_encoder:
    case FaultKind::silence:
    case FaultKind::bus_off:
    case FaultKind::block:
    case FaultKind::safe_torque_off: return false;
  }
  return false;  // a value outside the enum takes none
}

std::string check_fault(const FaultEntry& e) {
  const std::string kind = to_string(e.kind);
  // At most a million seconds (11.6 days): the rig keeps time in int64 nanoseconds, and a
  // time past 2^63 ns (9.2e9 s) overflowed the conversion (undefined; the plant then never
  // advanced).
  if (!std::isfinite(e.at) || e.at < 0.0 || e.at > kMaxFaultTime)
    return kind + ": time must be a number of seconds in [0, 1e6] (since power-on)";
  if (e.drive < kAllDrives || e.drive > kMaxDrive)
    return kind + ": drive " + std::to_string(e.drive) + " out of range (0..5, or omitted / -1 for every drive)";
  switch (e.kind) {
    case FaultKind::drive_fault:
      if (e.value < 1 || e.value > 0xFFFF)
        return "drive_fault: value must be the EMCY error code, 0x0001..0xFFFF (e.g. 0x2310 over-current)";
      break;
    case FaultKind::encoder_jump:
      if (e.value == 0 || e.value <= -(std::int64_t{1} << 31) || e.value >= (std::int64_t{1} << 31))
        return "encoder_jump: value must be the jump in encoder counts, non-zero, |value| < 2^31";
      break;
    case FaultKind::drop_tx:
    case FaultKind::corrupt_tx:
      if (e.value < 1 || e.value > 1'000'000)
        return kind + ": value must be n >= 1 (every n-th frame; 1 = every frame), at most 1000000";
      break;
    case FaultKind::delay_tx:
      if (e.value < 1 || e.value > 100'000) return "delay_tx: value must be the delay in microseconds, 1..100000";
      break;
    case FaultKind::block:
      if (e.drive != kAllDrives) return "block: takes no drive (the platform is one body)";
      [[fallthrough]];
    case FaultKind::stuck_encoder:
    case FaultKind::silence:
    case FaultKind::bus_off:
    case FaultKind::safe_torque_off:
      if (e.value != 0) return kind + ": takes no value";
      break;
    case FaultKind::clear:
      if (e.value != -1) {
        if (e.value < 0 || e.value >= static_cast<std::int64_t>(kFaultKindCount) ||
            e.value == static_cast<std::int64_t>(FaultKind::clear))
          return "clear: value must be a kind to undo (stuck_encoder, encoder_jump, drop_tx, delay_tx, corrupt_tx, "
                 "silence, bus_off, block, safe_torque_off) or omitted for all of them";
        if (e.value == static_cast<std::int64_t>(FaultKind::drive_fault))
          return "clear: a drive fault is latched in the drive until the master's fault reset; it cannot be cleared "
                 "by the rig";
        if (e.value == static_cast<std::int64_t>(FaultKind::block) && e.drive != kAllDrives)
          return "clear: block takes no drive (the platform is one body)";
      }
      break;
  }
  return {};
}

FaultParse parse_fault_spec(std::string_view spec) {
  FaultParse r;
  auto fail = [&](const std::string& why) {
    r.ok = false;
    r.error = "fault " + quoted(spec) + ": " + why +
              " (form KIND[:DRIVE][=VALUE]@SECONDS, e.g. drive_fault:3=0x2310@1.5 or silence:2@0.8; kinds: " +
              fault_kind_names() + ")";
    return r;
  };
  const auto at_pos = spec.rfind('@');
  if (at_pos == std::string_view::npos) return fail("no '@SECONDS'");
  const auto t = parse_seconds(spec.substr(at_pos + 1));
  if (!t) return fail("time " + quoted(spec.substr(at_pos + 1)) + " is not a number of seconds");
  std::string_view head = spec.substr(0, at_pos);
  std::string_view value_text;
  bool has_value = false;
  if (const auto eq = head.find('='); eq != std::string_view::npos) {
    value_text = head.substr(eq + 1);
    head = head.substr(0, eq);
    has_value = true;
  }
  std::string_view kind_text = head;
  std::string_view drive_text;
  bool has_drive = false;
  if (const auto colon = head.find(':'); colon != std::string_view::npos) {
    kind_text = head.substr(0, colon);
    drive_text = head.substr(colon + 1);
    has_drive = true;
  }
  const auto kind = fault_kind_from_string(kind_text);
  if (!kind) return fail("unknown kind " + quoted(kind_text));
  r.entry.kind = *kind;
  r.entry.at = *t;
  if (has_drive) {
    const auto d = parse_int(drive_text);
    if (!d || *d < kAllDrives || *d > kMaxDrive)
      return fail("drive " + quoted(drive_text) + " is not 0..5 (or -1 for every drive)");
    r.entry.drive = static_cast<int>(*d);
  }
  if (has_value) {
    if (!fault_kind_takes_value(*kind)) return fail(std::string(to_string(*kind)) + " takes no value");
    if (*kind == FaultKind::clear) {
      const auto target = fault_kind_from_string(value_text);
      if (!target) return fail("clear: " + quoted(value_text) + " is not a kind");
      r.entry.value = static_cast<std::int64_t>(*target);
    } else {
      const auto v = parse_int(value_text);
      if (!v) return fail("value " + quoted(value_text) + " is not an integer (decimal or 0x-hex)");
      r.entry.value = *v;
    }
  } else if (*kind == FaultKind::clear) {
    r.entry.value = -1;
  } else if (fault_kind_takes_value(*kind)) {
    return fail(std::string(to_string(*kind)) + " needs '=VALUE'");
  }
  if (const std::string why = check_fault(r.entry); !why.empty()) return fail(why);
  r.ok = true;
  return r;
}

std::string format_fault(const FaultEntry& e) {
  std::string s = to_string(e.kind);
  if (e.drive != kAllDrives) s.append(":").append(std::to_string(e.drive));
  if (e.kind == FaultKind::clear) {
    if (e.value >= 0) s.append("=").append(to_string(static_cast<FaultKind>(e.value)));
  } else if (e.kind == FaultKind::drive_fault) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%04llX", static_cast<unsigned long long>(e.value));
    s.append("=").append(buf);
  } else if (fault_kind_takes_value(e.kind)) {
    s.append("=").append(std::to_string(e.value));
  }
  char t[32];
  std::snprintf(t, sizeof t, "%g", e.at);
  s.append("@").append(t);
  return s;
}

bool FaultSchedule::add(const FaultEntry& e) noexcept {
  if (size_ == kCapacity) return false;
  // Insertion after every entry with at <= e.at: stable for equal times.
  std::size_t i = size_;
  while (i > 0 && entries_[i - 1].at > e.at) {
    entries_[i] = entries_[i - 1];
    --i;
  }
  entries_[i] = e;
  ++size_;
  return true;
}

}  // namespace pkmd::sim
