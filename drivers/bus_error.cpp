// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/bus_error.hpp"

#include <linux/can.h>
#include <linux/can/error.h>

namespace pkmd::drivers {
namespace {

Frame error_frame(std::uint32_t error_class) {
  Frame f;
  f.flags = drivers::frame_flags::kErr;
  f.id = error_class & CAN_ERR_MASK;
  f.len = CAN_ERR_DLC;
  return f;
}

}  // namespace

const char* to_string(ControllerState s) noexcept {
  switch (s) {
    case ControllerState::error_active: return "error-active";
    case ControllerState::error_warning: return "error-warning";
    case ControllerState::error_passive: return "error-passive";
    case ControllerState::bus_off: return "bus-off";
  }
  return "?";
}

BusErrorEvent decode_error_frame(const Frame& f) noexcept {
  BusErrorEvent e;
  if (!f.err()) return e;
  const std::uint32_t c = f.id;
  // Bytes beyond len read as zero (Frame::data is zero-initialised and the transports clear it).
  const auto& d = f.data;
  e.tx_timeout = (c & CAN_ERR_TX_TIMEOUT) != 0;
  e.lost_arbitration = (c & CAN_ERR_LOSTARB) != 0;
  if (e.lost_arbitration) e.arbitration_bit = d[0];
  e.controller = (c & CAN_ERR_CRTL) != 0;
  if (e.controller) {
    e.controller_status = d[1];
    e.rx_overflow = (d[1] & CAN_ERR_CRTL_RX_OVERFLOW) != 0;
    e.tx_overflow = (d[1] & CAN_ERR_CRTL_TX_OVERFLOW) != 0;
    // The most severe state named wins: a frame may carry the rx and the tx state.
    if ((d[1] & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0) {
      e.state_known = true;
      e.state = ControllerState::error_passive;
    } else if ((d[1] & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0) {
      e.state_known = true;
      e.state = ControllerState::error_warning;
    } else if ((d[1] & CAN_ERR_CRTL_ACTIVE) != 0) {
      e.state_known = true;
      e.state = ControllerState::error_active;
    }
  }
  e.protocol = (c & CAN_ERR_PROT) != 0;
  if (e.protocol) {
    e.protocol_type = d[2];
    e.protocol_location = d[3];
  }
  e.transceiver = (c & CAN_ERR_TRX) != 0;
  e.no_ack = (c & CAN_ERR_ACK) != 0;
  e.bus_error = (c & CAN_ERR_BUSERROR) != 0;
  e.restarted = (c & CAN_ERR_RESTARTED) != 0;
  if (e.restarted) {
    e.state_known = true;
    e.state = ControllerState::error_active;
  }
  e.bus_off = (c & CAN_ERR_BUSOFF) != 0;
  if (e.bus_off) {  // checked last: bus-off dominates anything else in the same frame
    e.state_known = true;
    e.state = ControllerState::bus_off;
  }
  e.has_counters = (c & CAN_ERR_CNT) != 0;
  if (e.has_counters) {
    e.tx_errors = d[6];
    e.rx_errors = d[7];
  }
  return e;
}

Frame make_bus_off_frame() noexcept { return error_frame(CAN_ERR_BUSOFF); }

Frame make_restarted_frame() noexcept { return error_frame(CAN_ERR_RESTARTED); }

Frame make_controller_state_frame(ControllerState s, std::uint8_t tx_errors, std::uint8_t rx_errors) noexcept {
  if (s == ControllerState::bus_off) return make_bus_off_frame();
  Frame f = error_frame(CAN_ERR_CRTL | CAN_ERR_CNT);
  switch (s) {
    case ControllerState::error_active: f.data[1] = CAN_ERR_CRTL_ACTIVE; break;
    case ControllerState::error_warning: f.data[1] = CAN_ERR_CRTL_TX_WARNING | CAN_ERR_CRTL_RX_WARNING; break;
    case ControllerState::error_passive: f.data[1] = CAN_ERR_CRTL_TX_PASSIVE | CAN_ERR_CRTL_RX_PASSIVE; break;
    case ControllerState::bus_off: break;
  }
  f.data[6] = tx_errors;
  f.data[7] = rx_errors;
  return f;
}

Frame make_lost_arbitration_frame(std::uint8_t bit) noexcept {
  Frame f = error_frame(CAN_ERR_LOSTARB);
  f.data[0] = bit;
  return f;
}

void apply_error_event(BusStatus& s, const BusErrorEvent& e) noexcept {
  ++s.error_frames;
  if (e.state_known && e.state != s.state) {
    switch (e.state) {
      case ControllerState::bus_off: ++s.bus_off; break;
      case ControllerState::error_passive: ++s.error_passive; break;
      case ControllerState::error_warning: ++s.error_warning; break;
      case ControllerState::error_active: break;
    }
    s.state = e.state;
  }
  if (e.restarted) ++s.restarts;
  if (e.lost_arbitration) ++s.lost_arbitration;
  if (e.protocol || e.bus_error) ++s.protocol_errors;
  if (e.no_ack) ++s.no_ack;
  if (e.rx_overflow || e.tx_overflow) ++s.controller_overflows;
  if (e.tx_timeout) ++s.tx_timeouts;
  if (e.has_counters) {
    s.tx_errors = e.tx_errors;
    s.rx_errors = e.rx_errors;
  }
}

}  // namespace pkmd::drivers
