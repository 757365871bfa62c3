// SPDX-License-Identifier: Apache-2.0
#pragma once
// CAN bus errors as the controller reports them. SocketCAN delivers them as error frames
// (CAN_ERR_FLAG, class bits in the identifier, details in 8 data bytes; linux/can/error.h);
// the loopback bus injects frames of the same encoding, so both transports share this one
// decoder and a test of bus-off on the loopback exercises the code SocketCAN runs.
// In a Frame, an error frame has flags kErr, id = the class bits (CAN_ERR_* without
// CAN_ERR_FLAG) and len 8.
#include <cstdint>

#include "pkmd/drivers/frame.hpp"

namespace pkmd::drivers {

// ISO 11898-1 fault confinement states of the local controller.
enum class ControllerState : std::uint8_t {
  error_active,   // normal
  error_warning,  // an error counter reached 96: a warning
  error_passive,  // an error counter reached 128: the node may no longer signal errors actively
  bus_off,        // transmit error counter passed 255: the node is off the bus (a fault)
};
const char* to_string(ControllerState s) noexcept;

// One decoded error frame.
struct BusErrorEvent {
  bool tx_timeout = false;
  bool lost_arbitration = false;
  std::uint8_t arbitration_bit = 0;  // bit position where arbitration was lost, 0 = unknown
  bool controller = false;           // controller status in controller_status (CAN_ERR_CRTL_*)
  std::uint8_t controller_status = 0;
  bool protocol = false;  // protocol violation (type/location in protocol_type/location)
  std::uint8_t protocol_type = 0;
  std::uint8_t protocol_location = 0;
  bool transceiver = false;
  bool no_ack = false;
  bool bus_off = false;
  bool bus_error = false;
  bool restarted = false;     // controller restarted after bus-off
  bool has_counters = false;  // tx_errors/rx_errors valid (CAN_ERR_CNT)
  std::uint8_t tx_errors = 0;
  std::uint8_t rx_errors = 0;
  bool rx_overflow = false;  // controller's receive buffer overflowed (frames lost)
  bool tx_overflow = false;
  bool state_known = false;  // the frame says which state the controller is in
  ControllerState state = ControllerState::error_active;
};

// Decode; a frame that is not an error frame gives an event with nothing set.
BusErrorEvent decode_error_frame(const Frame& f) noexcept;

// Error frames for the loopback bus's fault injection (same encoding as the kernel's).
Frame make_bus_off_frame() noexcept;
Frame make_restarted_frame() noexcept;
Frame make_controller_state_frame(ControllerState s, std::uint8_t tx_errors, std::uint8_t rx_errors) noexcept;
Frame make_lost_arbitration_frame(std::uint8_t bit) noexcept;

// What a transport knows about its bus from the error frames it has seen.
struct BusStatus {
  ControllerState state = ControllerState::error_active;
  std::uint64_t error_frames = 0;
  std::uint64_t bus_off = 0;           // times the controller went bus-off
  std::uint64_t restarts = 0;          // restarts after bus-off
  std::uint64_t error_warning = 0;     // entries into error-warning
  std::uint64_t error_passive = 0;     // entries into error-passive
  std::uint64_t lost_arbitration = 0;  // our frame lost arbitration (normal under load; counted)
  std::uint64_t protocol_errors = 0;
  std::uint64_t no_ack = 0;  // nobody acknowledged: alone on the bus, or wiring
  std::uint64_t controller_overflows = 0;
  std::uint64_t tx_timeouts = 0;
  std::uint8_t tx_errors = 0;  // last reported error counters
  std::uint8_t rx_errors = 0;
};

// Fold one event into the status (state transitions counted on entry).
void apply_error_event(BusStatus& s, const BusErrorEvent& e) noexcept;

}  // namespace pkmd::drivers
