// SPDX-License-Identifier: Apache-2.0
#pragma once
// CiA 402 drive state machine (IEC 61800-7-201 / CiA 402 part 2, §6.3): statusword 0x6041
// decoding, controlword 0x6040 commands, the device's transition table (used by the emulated
// drive), and the master's non-blocking driver that walks one drive towards a target state.
//
//            Shutdown(2)     Switch on(3)   Enable op(4)
//   SOD  ---------------> RTSO ---------> SO ---------> OE ---quick stop(11)--> QSA --(12)--> SOD
//    ^ fault reset(15)                                                      any --fault(13)--> FRA --(14)--> FAULT
//
// Every value is plain data; nothing here sends a frame. The master's Cia402Master::step()
// says which controlword to send now; the caller puts it in the controlword RPDO.
#include <cstdint>

namespace pkmd::canopen {

inline constexpr std::uint16_t kModeCyclicSyncTorque = 10;  // 0x6060 value: cyclic synchronous torque

enum class Cia402State : std::uint8_t {
  unknown,  // master side: no statusword received yet
  not_ready_to_switch_on,
  switch_on_disabled,
  ready_to_switch_on,
  switched_on,
  operation_enabled,
  quick_stop_active,
  fault_reaction_active,
  fault,
};
const char* to_string(Cia402State s) noexcept;

// Statusword bits (0x6041).
namespace statusword {
inline constexpr std::uint16_t kReadyToSwitchOn = 1U << 0;
inline constexpr std::uint16_t kSwitchedOn = 1U << 1;
inline constexpr std::uint16_t kOperationEnabled = 1U << 2;
inline constexpr std::uint16_t kFault = 1U << 3;
inline constexpr std::uint16_t kVoltageEnabled = 1U << 4;
inline constexpr std::uint16_t kQuickStop = 1U << 5;  // active LOW: 0 = quick stop in progress
inline constexpr std::uint16_t kSwitchOnDisabled = 1U << 6;
inline constexpr std::uint16_t kWarning = 1U << 7;
inline constexpr std::uint16_t kRemote = 1U << 9;  // the drive obeys the controlword from the bus
inline constexpr std::uint16_t kTargetReached = 1U << 10;
inline constexpr std::uint16_t kInternalLimit = 1U << 11;
// Cyclic synchronous modes: 1 = the target (here 0x6071 / the current object) is used,
// 0 = ignored (CiA 402-2 §8.4.x "target value ignored").
inline constexpr std::uint16_t kTargetUsed = 1U << 12;
}  // namespace statusword

// The state a statusword shows (CiA 402 Table 30 masks: 0x4F or 0x6F).
constexpr Cia402State decode_statusword(std::uint16_t sw) noexcept {
  const unsigned a = sw & 0x4FU;
  const unsigned b = sw & 0x6FU;
  if (a == 0x00) return Cia402State::not_ready_to_switch_on;
  if (a == 0x40) return Cia402State::switch_on_disabled;
  if (b == 0x21) return Cia402State::ready_to_switch_on;
  if (b == 0x23) return Cia402State::switched_on;
  if (b == 0x27) return Cia402State::operation_enabled;
  if (b == 0x07) return Cia402State::quick_stop_active;
  if (a == 0x0F) return Cia402State::fault_reaction_active;
  if (a == 0x08) return Cia402State::fault;
  return Cia402State::unknown;  // a bit pattern the profile does not define
}

// The statusword a device in state s shows (bits 0-3, 5, 6), plus `extra` (voltage, remote, ...).
constexpr std::uint16_t encode_statusword(Cia402State s, std::uint16_t extra = 0) noexcept {
  std::uint16_t core = 0;
  switch (s) {
    case Cia402State::unknown:
    case Cia402State::not_ready_to_switch_on: core = 0x00; break;
    case Cia402State::switch_on_disabled: core = 0x40; break;
    case Cia402State::ready_to_switch_on: core = 0x21; break;
    case Cia402State::switched_on: core = 0x23; break;
    case Cia402State::operation_enabled: core = 0x27; break;
    case Cia402State::quick_stop_active: core = 0x07; break;
    case Cia402State::fault_reaction_active: core = 0x0F; break;
    case Cia402State::fault: core = 0x08; break;
  }
  return static_cast<std::uint16_t>(core | (extra & ~0x6FU));
}

// Controlword values (0x6040, CiA 402 Table 28); bit 7 is fault reset (acts on its rising edge).
namespace controlword {
inline constexpr std::uint16_t kDisableVoltage = 0x0000;
inline constexpr std::uint16_t kQuickStop = 0x0002;
inline constexpr std::uint16_t kShutdown = 0x0006;
inline constexpr std::uint16_t kSwitchOn = 0x0007;
inline constexpr std::uint16_t kDisableOperation = 0x0007;
inline constexpr std::uint16_t kEnableOperation = 0x000F;
inline constexpr std::uint16_t kFaultReset = 0x0080;
}  // namespace controlword

enum class Cia402Command : std::uint8_t {
  none,  // a pattern that commands nothing in this state (held)
  shutdown,
  switch_on,         // also "disable operation" from operation enabled
  enable_operation,  // "switch on + enable operation" from ready to switch on
  disable_voltage,
  quick_stop,
  fault_reset,  // rising edge of bit 7
};
const char* to_string(Cia402Command c) noexcept;

// Device side: the command a controlword gives, knowing the previous one (for bit 7's edge).
constexpr Cia402Command decode_controlword(std::uint16_t cw, std::uint16_t previous) noexcept {
  if ((cw & 0x80U) != 0 && (previous & 0x80U) == 0) return Cia402Command::fault_reset;
  if ((cw & 0x80U) != 0) return Cia402Command::none;                  // bit 7 held high: no other command acts
  if ((cw & 0x02U) == 0) return Cia402Command::disable_voltage;       // xxxx xx0x
  if ((cw & 0x06U) == 0x02U) return Cia402Command::quick_stop;        // xxxx x01x
  if ((cw & 0x07U) == 0x06U) return Cia402Command::shutdown;          // xxxx x110
  if ((cw & 0x0FU) == 0x07U) return Cia402Command::switch_on;         // xxxx 0111
  if ((cw & 0x0FU) == 0x0FU) return Cia402Command::enable_operation;  // xxxx 1111
  return Cia402Command::none;
}

// Device side: the state after command c in state s (transitions 2-12, 15; automatic ones
// (0, 1, 13, 14, and 12 after the quick-stop ramp) are the device's own business).
// kEnableOperation from ready-to-switch-on goes to switched on (3); the next evaluation does 4.
constexpr Cia402State device_transition(Cia402State s, Cia402Command c) noexcept {
  using S = Cia402State;
  using C = Cia402Command;
  switch (s) {
    case S::switch_on_disabled: return c == C::shutdown ? S::ready_to_switch_on : s;  // 2
    case S::ready_to_switch_on:
      if (c == C::switch_on || c == C::enable_operation) return S::switched_on;         // 3
      if (c == C::disable_voltage || c == C::quick_stop) return S::switch_on_disabled;  // 7
      return s;
    case S::switched_on:
      if (c == C::enable_operation) return S::operation_enabled;                        // 4
      if (c == C::shutdown) return S::ready_to_switch_on;                               // 6
      if (c == C::disable_voltage || c == C::quick_stop) return S::switch_on_disabled;  // 10
      return s;
    case S::operation_enabled:
      if (c == C::switch_on) return S::switched_on;               // 5 (disable operation)
      if (c == C::shutdown) return S::ready_to_switch_on;         // 8
      if (c == C::disable_voltage) return S::switch_on_disabled;  // 9
      if (c == C::quick_stop) return S::quick_stop_active;        // 11
      return s;
    case S::quick_stop_active: return c == C::disable_voltage ? S::switch_on_disabled : s;  // 12
    case S::fault: return c == C::fault_reset ? S::switch_on_disabled : s;                  // 15
    case S::unknown:
    case S::not_ready_to_switch_on:
    case S::fault_reaction_active: return s;
  }
  return s;
}

// Where the master wants a drive to be.
enum class Cia402Target : std::uint8_t {
  switch_on_disabled,  // voltage off ("disable")
  ready_to_switch_on,
  switched_on,        // power stage on, no torque ("disable operation")
  operation_enabled,  // torque follows the target
  quick_stop,         // quick stop from operation enabled; reached in quick-stop-active or SOD
};
const char* to_string(Cia402Target t) noexcept;

enum class Cia402Progress : std::uint8_t {
  no_status,    // no statusword yet: nothing to decide on
  in_progress,  // commanding the next transition
  reached,      // the drive is in the target state
  timeout,      // a transition took longer than its timeout; latched until a new target/reset
  fault,        // the drive is in fault (reaction); it stays there until request_fault_reset()
};
const char* to_string(Cia402Progress p) noexcept;

struct Cia402Timeouts {
  std::int64_t transition_ns = 200'000'000;  // one transition (state change after a command) [ns]
  // A new target the last statusword already shows counts as reached once a statusword
  // newer than the target came, or after this long without one: longer than the statusword
  // TPDO's inhibit time, within which a change the drive made must have been sent [ns].
  std::int64_t status_grace_ns = 25'000'000;
};

class Cia402Master {
 public:
  explicit Cia402Master(Cia402Timeouts t = {}) noexcept : timeouts_(t) {}

  void set_target(Cia402Target target, std::int64_t now_ns) noexcept;
  // Fault reset: a 0 -> 1 edge on bit 7 once the drive is in fault; then back to the target.
  void request_fault_reset(std::int64_t now_ns) noexcept;
  // Every statusword received (TPDO or SDO).
  void on_statusword(std::uint16_t sw, std::int64_t now_ns) noexcept;
  // Forget the drive's state (e.g. after a boot-up): wait for a fresh statusword.
  void reset() noexcept;

  // Decide the controlword for now. Non-blocking, no I/O; call once per cycle.
  Cia402Progress step(std::int64_t now_ns) noexcept;

  std::uint16_t controlword() const noexcept { return controlword_; }
  Cia402State state() const noexcept { return state_; }
  Cia402Target target() const noexcept { return target_; }
  std::uint16_t statusword() const noexcept { return statusword_; }
  Cia402Progress progress() const noexcept { return progress_; }
  bool reached() const noexcept { return progress_ == Cia402Progress::reached; }
  std::uint32_t timeouts() const noexcept { return timeout_count_; }
  // The state in which the last timeout happened (diagnostics).
  Cia402State timeout_state() const noexcept { return timeout_state_; }

 private:
  bool target_reached() const noexcept;
  std::uint16_t command_for() const noexcept;

  Cia402Timeouts timeouts_;
  Cia402Target target_ = Cia402Target::switch_on_disabled;
  Cia402State state_ = Cia402State::unknown;
  std::uint16_t statusword_ = 0;
  std::uint16_t controlword_ = controlword::kDisableVoltage;
  Cia402Progress progress_ = Cia402Progress::no_status;
  std::int64_t since_ns_ = 0;  // last state change, command change or new target [ns]
  // A new target counts as reached on a statusword received since it was set, or once
  // status_grace_ns passed without one (a state that does not change sends none): the
  // statusword TPDO has an inhibit time, so the one in hand may predate the last command (a
  // disable then an enable within 10 ms read the old "operation enabled" and skipped the
  // walk up from switch on disabled).
  std::int64_t target_ns_ = 0;  // the target was last set [ns]
  std::int64_t status_ns_ = 0;  // the last statusword received [ns]
  bool timed_out_ = false;
  bool reset_requested_ = false;
  bool reset_edge_low_sent_ = false;
  std::uint32_t timeout_count_ = 0;
  Cia402State timeout_state_ = Cia402State::unknown;
};

}  // namespace pkmd::canopen
