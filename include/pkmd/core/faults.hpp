// SPDX-License-Identifier: Apache-2.0
#pragma once
// The machine's fault causes and their one table: for each cause its stable wire code (what
// the control socket's status reports and pkmctl and scripts match; docs/faults.md lists
// them), its text and its stop category. A controller fault's code and text are its
// ControllerStatus's (control/controller.hpp, kControllerStatuses).
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "pkmd/control/controller.hpp"

#include "pkmd/common/enum_table.hpp"

namespace pkmd::core {

// Why the machine faulted (the first cause; latched).
enum class FaultCause : std::uint8_t {
  none,
  controller,         // ControllerStatus in Telemetry::controller_status
  drive,              // a drive faulted (EMCY, fault state, heartbeat lost, start-up): see drive index
  tpdo_missing,       // too many position TPDOs missing in a row
  enable_timeout,     // drives did not reach operation enabled in time
  bus,                // a bus went bus-off, or the master failed (bus index in fault_bus)
  current_saturated,  // current saturated longer than allowed
  stroke_ahead,       // the path reaches a stroke end sooner than a controlled stop can brake
  overruns,           // the RT loop overran (or missed) too many cycles in a row
  drive_dropped       // a drive left operation enabled without reporting a fault (disabled or
                      // quick-stopped at the drive: safe torque off, a local stop): see drive index
};

// How a fault stops the machine (IEC 60204-1 stop categories).
enum class StopCategory : std::uint8_t {
  none,
  immediate,   // category 0: torque off at once (the measurements or drives are not trusted)
  controlled,  // category 1: brought to rest on the path by the controller, then torque off
};

struct StopCategoryRow {
  StopCategory stop;
  const char* name;  // wire name (status fault.stop)
};
inline constexpr std::array<StopCategoryRow, 3> kStopCategories{{
    {StopCategory::none, "none"},
    {StopCategory::immediate, "immediate"},
    {StopCategory::controlled, "controlled"},
}};

struct FaultRow {
  FaultCause cause;
  const char* code;   // stable wire code; for controller, the code of a status naming no check
  const char* text;   // for the status message and the log
  StopCategory stop;  // controlled only where the drives, their positions and the controller
                      // are still sound; immediate otherwise
};
// One row per enumerator, in enum order (checked below). Codes and texts are an interface.
inline constexpr std::array<FaultRow, 10> kFaults{{
    {FaultCause::none, "none", "none", StopCategory::none},
    {FaultCause::controller, kControllerCode, "controller", StopCategory::immediate},
    {FaultCause::drive, "drive_fault", "drive fault", StopCategory::immediate},
    {FaultCause::tpdo_missing, "tpdo_missing", "position TPDOs missing", StopCategory::immediate},
    {FaultCause::enable_timeout, "enable_timeout", "drives did not reach operation enabled in time",
     StopCategory::immediate},
    {FaultCause::bus, "bus", "bus failure", StopCategory::immediate},
    {FaultCause::current_saturated, "current_saturated", "current saturated too long", StopCategory::controlled},
    {FaultCause::stroke_ahead, "stroke_ahead", "stroke end ahead closer than the braking distance",
     StopCategory::controlled},
    {FaultCause::overruns, "rt_overruns", "RT loop overran too many cycles in a row", StopCategory::controlled},
    {FaultCause::drive_dropped, "drive_dropped", "drive left operation enabled without a fault (stopped at the drive)",
     StopCategory::immediate},
}};

namespace detail {
using pkmd::detail::same_text;  // the controller statuses' table's comparison
constexpr bool fault_tables_are_sound() {
  for (std::size_t i = 0; i < kStopCategories.size(); ++i)
    if (static_cast<std::size_t>(kStopCategories[i].stop) != i) return false;
  for (std::size_t i = 0; i < kFaults.size(); ++i) {
    const FaultRow& r = kFaults[i];
    if (static_cast<std::size_t>(r.cause) != i) return false;  // enum order, no gap
    if (std::string_view(r.code).empty() || std::string_view(r.text).empty()) return false;
    // Only "no fault" stops nothing.
    if ((r.cause == FaultCause::none) != (r.stop == StopCategory::none)) return false;
    for (std::size_t k = 0; k < i; ++k)
      if (same_text(r.code, kFaults[k].code) || same_text(r.text, kFaults[k].text)) return false;
    // A cause's code must not be mistaken for a controller status's specific one.
    for (const ControllerStatusRow& s : kControllerStatuses)
      if (!same_text(s.code, kControllerCode) && same_text(r.code, s.code)) return false;
  }
  return true;
}
}  // namespace detail
static_assert(detail::fault_tables_are_sound(),
              "kFaults: one row per FaultCause, in order, unique codes and texts, a stop category for every fault");
namespace detail {
constexpr bool is_fault_cause(FaultCause c) noexcept {
  switch (c) {
    case FaultCause::none:
    case FaultCause::controller:
    case FaultCause::drive:
    case FaultCause::tpdo_missing:
    case FaultCause::enable_timeout:
    case FaultCause::bus:
    case FaultCause::current_saturated:
    case FaultCause::stroke_ahead:
    case FaultCause::overruns:
    case FaultCause::drive_dropped: return true;
  }
  return false;
}
constexpr bool is_stop_category(StopCategory c) noexcept {
  switch (c) {
    case StopCategory::none:
    case StopCategory::immediate:
    case StopCategory::controlled: return true;
  }
  return false;
}
}  // namespace detail
static_assert(every_enumerator_has_its_row<FaultCause>(detail::is_fault_cause, kFaults.size()),
              "kFaults: a row for every FaultCause");
static_assert(every_enumerator_has_its_row<StopCategory>(detail::is_stop_category, kStopCategories.size()),
              "kStopCategories: a row for every StopCategory");

// The row of c; null for a value outside the enum.
constexpr const FaultRow* fault_row(FaultCause c) noexcept {
  const auto i = static_cast<std::size_t>(c);
  return i < kFaults.size() ? &kFaults[i] : nullptr;
}

// Texts; "unknown" for a value outside the enum.
const char* to_string(FaultCause c) noexcept;
const char* to_string(StopCategory c) noexcept;

// The category of each cause (the table's). RT-safe. A value outside the enum stops at once:
// nothing about that machine can be trusted.
StopCategory stop_category(FaultCause c, ControllerStatus cs) noexcept;

// The wire code of a latched fault: the cause's, or for a controller fault its status's.
// A value outside either enum gives "unknown_cause_<n>" / "unknown_controller_status_<n>":
// never "none", never another fault's code. Allocates (the supervisor's side only).
std::string fault_wire_code(FaultCause c, ControllerStatus cs);

// Reading codes back (clients, tests): the cause a wire code names (a controller status's
// code names the controller cause), and the status a specific controller code names. None for
// a code in neither table.
std::optional<FaultCause> fault_cause_from_code(std::string_view code) noexcept;
std::optional<ControllerStatus> controller_status_from_code(std::string_view code) noexcept;
// Why `code` is no fault code, naming the valid ones: `unknown fault code "x" (valid: ...)`.
std::string unknown_fault_code(std::string_view code);

}  // namespace pkmd::core
