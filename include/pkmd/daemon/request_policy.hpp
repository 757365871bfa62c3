// SPDX-License-Identifier: Apache-2.0
#pragma once
// What the daemon lets a request do in which machine state: a pure function of the request's
// kind and a snapshot of the machine as the supervisor last saw it (after the RT side took
// every command sent before), so that the rules are testable without a daemon.
//
// The rules (protocol.hpp's error codes, README):
//   - status, stats, drives, reload, record, subscribe, unsubscribe, geometry: answered in every state (reload's gains
//   wait for
//     standstill by themselves).
//   - disable: always sent, whatever the state (the state is the last sample: an enable sent
//     just before may not show in it yet); the reply says what it does.
//   - stop: sent while a motion moves; a second stop answers "already stopping", none
//     running "no motion to stop"; during the check of a motion request, it is sent and the
//     motion being checked will not start (said). disable says that too.
//   - a second disable while the drives are disabling answers "already disabling".
//   - enable: from disabled, disabling or faulted (a latched fault is reset by it); already
//     enabled or enabling is answered as such; during a fault's controlled stop it is busy
//     until the machine has come to rest.
//   - mode: at standstill only (holding, disabled or faulted, no motion booked); while the drives
//     are enabling or disabling the refusal says so (not_at_standstill, "enabling").
//   - home, move, run: only enabled and at standstill: faulted, then busy (a motion booked,
//     moving or stopping), then not_enabled.
#include <cstdint>
#include <optional>
#include <string>

#include "pkmd/core/motion_core.hpp"
#include "pkmd/daemon/protocol.hpp"

namespace pkmd::daemon {

enum class RequestKind {
  status,
  enable,
  disable,
  home,
  stop,
  stats,
  reload,
  move,
  run,
  mode,
  record,
  drives,
  subscribe,
  unsubscribe,
  geometry
};

RequestKind request_kind(const Command& c) noexcept;

// What the status reply calls each machine state ("enabled" for holding; protocol.hpp).
const char* wire_state(core::MachineState s) noexcept;

// A motion the supervisor has accepted and not yet seen end.
struct BookedMotion {
  std::uint64_t id = 0;
  std::string name;
};

struct MachineSnapshot {
  core::MachineState state = core::MachineState::disabled;
  bool fault_latched = false;  // Telemetry::fault != none (also while its controlled stop brakes)
  std::string fault_message;   // the latched fault as the replies name it
  std::optional<BookedMotion> motion;
  bool motion_running = false;  // the booked motion shows in the last sample, or its command is not taken yet
  // A motion request being checked now (its name): a stop or disable answered during the check
  // keeps it from starting, and says so.
  std::optional<std::string> checking;
};

struct Decision {
  enum class Verdict {
    act,     // send what the request asks for; `message` is the reply's once sent ("" where the handler words it)
    answer,  // nothing to send: an ok reply with `message`
    refuse   // an error reply: `code`, `message`
  };
  Verdict verdict = Verdict::act;
  ErrorCode code = ErrorCode::internal;  // refuse only
  std::string message;

  bool operator==(const Decision&) const = default;
};

Decision decide(RequestKind kind, const MachineSnapshot& m);

}  // namespace pkmd::daemon
