// SPDX-License-Identifier: Apache-2.0
#include "pkmd/core/faults.hpp"

namespace pkmd::core {

const char* to_string(FaultCause c) noexcept {
  const FaultRow* r = fault_row(c);
  return r != nullptr ? r->text : "unknown";
}

const char* to_string(StopCategory c) noexcept {
  const auto i = static_cast<std::size_t>(c);
  return i < kStopCategories.size() ? kStopCategories[i].name : "unknown";
}

StopCategory stop_category(FaultCause c, ControllerStatus cs) noexcept {
  (void)cs;  // every controller fault is about the measurement or the tracking: immediate
  const FaultRow* r = fault_row(c);
  return r != nullptr ? r->stop : StopCategory::immediate;
}

std::string fault_wire_code(FaultCause c, ControllerStatus cs) {
  const FaultRow* r = fault_row(c);
  if (r == nullptr) return "unknown_cause_" + std::to_string(static_cast<unsigned>(c));
  if (c != FaultCause::controller) return r->code;
  const ControllerStatusRow* s = controller_status_row(cs);
  if (s == nullptr) return "unknown_controller_status_" + std::to_string(static_cast<long long>(cs));
  return s->code;
}

std::optional<FaultCause> fault_cause_from_code(std::string_view code) noexcept {
  for (const FaultRow& r : kFaults)
    if (code == r.code) return r.cause;
  if (controller_status_from_code(code)) return FaultCause::controller;
  return std::nullopt;
}

std::optional<ControllerStatus> controller_status_from_code(std::string_view code) noexcept {
  if (code == kControllerCode) return std::nullopt;  // shared by the statuses that name no check
  for (const ControllerStatusRow& r : kControllerStatuses)
    if (code == r.code) return r.status;
  return std::nullopt;
}

std::string unknown_fault_code(std::string_view code) {
  std::string valid;
  for (const FaultRow& r : kFaults) valid += std::string(valid.empty() ? "" : ", ") + r.code;
  for (const ControllerStatusRow& r : kControllerStatuses)
    if (std::string_view(r.code) != kControllerCode) valid += std::string(", ") + r.code;  // that one is listed
  return "unknown fault code \"" + std::string(code) + "\" (valid: " + valid + ")";
}

}  // namespace pkmd::core
