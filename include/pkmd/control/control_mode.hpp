// SPDX-License-Identifier: Apache-2.0
#pragma once
// The controller's modes and their one table of names: the config file (controller.mode),
// the control socket (mode requests, status), the CLIs (pkmctl mode, pkm-sim --mode) and the
// logs all spell a mode as its row here. Header-only and constexpr: the protocol library,
// which links nothing but nlohmann-json, takes the names from here as well.
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pkmd/common/enum_table.hpp"

namespace pkmd {

enum class ControlMode {
  pid,          // single-joint PID per drive, no model
  feedforward,  // computed force J_q^-T Q(desired) + PD scaled by a constant nominal inertia
  decoupled     // computed force + M_q (measured pose) times the PD's acceleration correction
};

struct ControlModeRow {
  ControlMode mode;
  const char* name;         // the spelling on every interface (config, socket, CLI); stable
  const char* description;  // one line, for help texts
};

// One row per enumerator, in enum order (checked below).
inline constexpr std::array<ControlModeRow, 3> kControlModes{{
    {ControlMode::pid, "pid", "PID per drive, no model"},
    {ControlMode::feedforward, "feedforward", "computed force on the desired motion + PD at a nominal inertia"},
    {ControlMode::decoupled, "decoupled", "computed force + PD decoupled by the measured pose's M_q"},
}};

namespace detail {
constexpr bool control_mode_table_is_sound() {
  for (std::size_t i = 0; i < kControlModes.size(); ++i) {
    if (static_cast<std::size_t>(kControlModes[i].mode) != i) return false;  // enum order, no gap
    const std::string_view n = kControlModes[i].name;
    if (n.empty() || std::string_view(kControlModes[i].description).empty()) return false;
    for (std::size_t k = 0; k < i; ++k)
      if (n == kControlModes[k].name) return false;  // unique names
  }
  return true;
}
}  // namespace detail
static_assert(detail::control_mode_table_is_sound(), "kControlModes: one row per ControlMode, in order, unique names");
namespace detail {
constexpr bool is_control_mode(ControlMode m) noexcept {
  switch (m) {
    case ControlMode::pid:
    case ControlMode::feedforward:
    case ControlMode::decoupled: return true;
  }
  return false;
}
}  // namespace detail
static_assert(every_enumerator_has_its_row<ControlMode>(detail::is_control_mode, kControlModes.size()),
              "kControlModes: a row for every ControlMode");

// The mode's name; "unknown" for a value outside the enum (never another mode's name).
constexpr const char* to_string(ControlMode m) noexcept {
  const auto i = static_cast<std::size_t>(m);
  return i < kControlModes.size() ? kControlModes[i].name : "unknown";
}

// The mode named exactly s (case-sensitive), or none: never a default mode.
constexpr std::optional<ControlMode> parse_control_mode(std::string_view s) noexcept {
  for (const ControlModeRow& r : kControlModes)
    if (s == r.name) return r.mode;
  return std::nullopt;
}

// The names in table order, e.g. for CLI11's IsMember.
inline std::vector<std::string> control_mode_names() {
  std::vector<std::string> v;
  for (const ControlModeRow& r : kControlModes) v.emplace_back(r.name);
  return v;
}

// "pid, feedforward, decoupled" (with separator ", "): the valid names, for a message that
// refuses one, or "pid | feedforward | decoupled" for a help text.
inline std::string control_mode_list(std::string_view separator = ", ") {
  std::string s;
  for (const ControlModeRow& r : kControlModes) {
    if (!s.empty()) s += separator;
    s += r.name;
  }
  return s;
}

// Why `s` is no mode, naming the valid ones: `unknown control mode "PID" (valid: pid, ...)`.
// `s` is quoted as given; callers bound its length where it comes from outside.
inline std::string unknown_control_mode(std::string_view s) {
  return "unknown control mode \"" + std::string(s) + "\" (valid: " + control_mode_list() + ")";
}

}  // namespace pkmd
