// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/request_policy.hpp"

#include <type_traits>
#include <variant>

#include "pkmd/common/quoted_text.hpp"

namespace pkmd::daemon {
namespace {

using core::MachineState;
using Verdict = Decision::Verdict;

Decision act(std::string message = {}) { return {Verdict::act, ErrorCode::internal, std::move(message)}; }
Decision answer(std::string message) { return {Verdict::answer, ErrorCode::internal, std::move(message)}; }
Decision refuse(ErrorCode code, std::string message) { return {Verdict::refuse, code, std::move(message)}; }

std::string motion_words(const BookedMotion& b) {
  return "motion " + std::to_string(b.id) + " '" + shown_path(b.name) + "'";
}

std::string checked_words(const MachineSnapshot& m) {
  return m.checking ? "the motion being checked ('" + shown_path(*m.checking) + "') will not start" : std::string();
}

// The RT side enables from disabled, disabling or faulted only; the answer says what it does
// with this one.
Decision enable(const MachineSnapshot& m) {
  switch (m.state) {
    case MachineState::holding:
    case MachineState::moving: return answer("already enabled");
    case MachineState::enabling: return answer("already enabling");
    case MachineState::stopping:
      if (m.fault_latched)
        return refuse(ErrorCode::busy, "a fault's controlled stop is braking (" + m.fault_message +
                                           "); enable once it has come to rest");
      return answer("already enabled");
    case MachineState::disabled:
    case MachineState::disabling:
    case MachineState::faulted: break;
  }
  return act("enabling");
}

Decision disable(const MachineSnapshot& m) {
  const std::string checked = m.checking ? "; " + checked_words(m) : std::string();
  if (m.state == MachineState::faulted)
    return act("drives already disabled by the fault (latched until enable)" + checked);
  if (m.state == MachineState::disabled) return act("already disabled" + checked);
  if (m.state == MachineState::disabling) return act("already disabling" + checked);
  if (m.motion) return act("disabling; " + motion_words(*m.motion) + " ends here" + checked);
  return act("disabling" + checked);
}

// The RT side stops a moving machine only.
Decision stop(const MachineSnapshot& m) {
  if (m.state == MachineState::stopping) return answer("already stopping on the path");
  if (m.state != MachineState::moving && !m.motion_running) {
    if (m.checking) return act("stopped: " + checked_words(m));
    return answer("no motion to stop");
  }
  return act("stopping on the path");
}

Decision mode(const MachineSnapshot& m) {
  // The RT side changes the mode at rest only; enabling and disabling are not at rest, and the
  // refusal names them (the machine is still, it is the drives that are switching).
  if (m.state == MachineState::enabling)
    return refuse(ErrorCode::not_at_standstill,
                  "the drives are enabling: the mode changes once they are enabled (state \"enabled\")");
  if (m.state == MachineState::disabling)
    return refuse(ErrorCode::not_at_standstill, "the drives are disabling: the mode changes once they are disabled");
  const bool at_rest =
      m.state == MachineState::holding || m.state == MachineState::disabled || m.state == MachineState::faulted;
  if (!at_rest || m.motion) return refuse(ErrorCode::not_at_standstill, "the mode changes only at standstill");
  return act();
}

Decision motion(const MachineSnapshot& m) {
  if (m.state == MachineState::faulted)
    return refuse(ErrorCode::faulted, "faulted: " + m.fault_message + "; enable after the cause is gone");
  if (m.state == MachineState::moving || m.state == MachineState::stopping || m.motion)
    return refuse(ErrorCode::busy, m.motion ? motion_words(*m.motion) + " is running" : "a motion is stopping");
  if (m.state != MachineState::holding)
    return refuse(ErrorCode::not_enabled, std::string("drives not enabled (state ") + wire_state(m.state) + ")");
  return act();
}

}  // namespace

RequestKind request_kind(const Command& c) noexcept {
  return std::visit(
      [](const auto& x) {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, cmd::Status>) return RequestKind::status;
        if constexpr (std::is_same_v<T, cmd::Enable>) return RequestKind::enable;
        if constexpr (std::is_same_v<T, cmd::Disable>) return RequestKind::disable;
        if constexpr (std::is_same_v<T, cmd::Home>) return RequestKind::home;
        if constexpr (std::is_same_v<T, cmd::Stop>) return RequestKind::stop;
        if constexpr (std::is_same_v<T, cmd::Stats>) return RequestKind::stats;
        if constexpr (std::is_same_v<T, cmd::Reload>) return RequestKind::reload;
        if constexpr (std::is_same_v<T, cmd::Move>) return RequestKind::move;
        if constexpr (std::is_same_v<T, cmd::Run>) return RequestKind::run;
        if constexpr (std::is_same_v<T, cmd::Mode>) return RequestKind::mode;
        if constexpr (std::is_same_v<T, cmd::Record>) return RequestKind::record;
        if constexpr (std::is_same_v<T, cmd::Drives>) return RequestKind::drives;
        if constexpr (std::is_same_v<T, cmd::Subscribe>) return RequestKind::subscribe;
        if constexpr (std::is_same_v<T, cmd::Unsubscribe>) return RequestKind::unsubscribe;
        if constexpr (std::is_same_v<T, cmd::Geometry>) return RequestKind::geometry;
      },
      c);
}

const char* wire_state(MachineState s) noexcept {
  switch (s) {
    case MachineState::holding: return "enabled";
    case MachineState::disabling: return "disabled";
    case MachineState::disabled:
    case MachineState::enabling:
    case MachineState::moving:
    case MachineState::stopping:
    case MachineState::faulted: return core::to_string(s);
  }
  return "unknown";  // a value outside the enum
}

Decision decide(RequestKind kind, const MachineSnapshot& m) {
  switch (kind) {
    case RequestKind::status:
    case RequestKind::stats:
    case RequestKind::drives:
    case RequestKind::subscribe:
    case RequestKind::unsubscribe:
    case RequestKind::geometry:
    case RequestKind::reload:
    case RequestKind::record: return act();
    case RequestKind::enable: return enable(m);
    case RequestKind::disable: return disable(m);
    case RequestKind::stop: return stop(m);
    case RequestKind::mode: return mode(m);
    case RequestKind::home:
    case RequestKind::move:
    case RequestKind::run: return motion(m);
  }
  return refuse(ErrorCode::internal, "unhandled command");
}

}  // namespace pkmd::daemon
