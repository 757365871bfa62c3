// SPDX-License-Identifier: Apache-2.0
#pragma once
// A CAN frame transport: one endpoint on one bus. Non-blocking both ways, results as
// values, counters of everything that went wrong; the RT thread calls send()/receive() in
// its cycle and nothing else. Implementations: SocketCAN raw sockets (socketcan.hpp) and
// the in-process loopback bus (loopback.hpp); transport_factory.hpp builds either from a
// bus spec string.
//
// Semantics both implementations keep (those of a SocketCAN raw socket without
// CAN_RAW_RECV_OWN_MSGS): a frame sent by one endpoint reaches every other endpoint of the
// bus that accepts it by its filters, in send order, never the sender itself. Error frames
// are received (flag kErr) when enabled and also folded into bus_status().
//
// Threading: one thread may send while another receives on the same endpoint. Setup calls
// (set_filters) happen before traffic starts.
#include <cstddef>
#include <cstdint>
#include <span>

#include "pkmd/drivers/frame.hpp"
#include "pkmd/drivers/bus_error.hpp"

namespace pkmd::drivers {

enum class IoResult : std::uint8_t {
  ok,
  would_block,    // receive: nothing pending; send: transmit queue full (frame dropped, counted)
  invalid_frame,  // the frame cannot go on this bus (FD on a classical bus, bad length or id)
  bus_off,        // the controller is bus-off or the interface is down
  error,          // any other system error; last_errno() says which
};
const char* to_string(IoResult r) noexcept;

// Accept frame f when (f.id & mask) == (id & mask); 11-bit identifiers (struct can_filter's
// rule). No filter installed = accept every data frame.
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = drivers::kStandardIdMask;
};
inline constexpr std::size_t kMaxFilters = 64;

constexpr bool filters_accept(std::span<const CanFilter> filters, const Frame& f) noexcept {
  if (filters.empty()) return true;
  for (const CanFilter& flt : filters) {
    if ((f.id & flt.mask) == (flt.id & flt.mask)) return true;
  }
  return false;
}

struct TransportCounters {
  std::uint64_t tx_frames = 0;     // sent
  std::uint64_t rx_frames = 0;     // received data frames (error frames not included)
  std::uint64_t tx_dropped = 0;    // send refused for a full queue (kWouldBlock)
  std::uint64_t rx_dropped = 0;    // lost because this endpoint's receive queue was full
  std::uint64_t tx_errors = 0;     // send failures other than a full queue
  std::uint64_t rx_errors = 0;     // receive failures (system errors, malformed reads)
  std::uint64_t error_frames = 0;  // bus error frames received
};

class Transport {
 public:
  virtual ~Transport() = default;
  Transport() = default;
  Transport(const Transport&) = delete;
  Transport& operator=(const Transport&) = delete;

  virtual IoResult send(const Frame& f) noexcept = 0;
  // kOk with a frame (data or error frame), or kWouldBlock when nothing is pending.
  virtual IoResult receive(Frame& f) noexcept = 0;
  // Replace the receive filters (at most kMaxFilters; empty = accept all). Setup only.
  virtual IoResult set_filters(std::span<const CanFilter> filters) noexcept = 0;

  virtual TransportCounters counters() const noexcept = 0;
  virtual BusStatus bus_status() const noexcept = 0;
  virtual bool fd_enabled() const noexcept = 0;  // CAN FD frames may be sent and received
  virtual int last_errno() const noexcept { return 0; }
  virtual const char* kind() const noexcept = 0;  // "socketcan" or "loopback"
  // A descriptor that polls readable (POLLIN) when a frame is pending, or -1 (loopback: there
  // is none; its user polls receive()). For waiting without spinning (Master::wait_for_frames).
  virtual int poll_fd() const noexcept { return -1; }
};

}  // namespace pkmd::drivers
