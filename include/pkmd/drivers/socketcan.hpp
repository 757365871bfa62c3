// SPDX-License-Identifier: Apache-2.0
#pragma once
// SocketCAN raw socket transport ("socketcan:IFNAME"): real CAN hardware or vcan. One
// non-blocking CAN_RAW socket per bus with
//  - CAN_RAW_FILTER on the identifiers the bus uses (given by the caller),
//  - CAN_RAW_ERR_FILTER: error frames for bus-off, controller state (warning/passive),
//    transceiver errors, missing ACK, TX timeouts, restarts, decoded by bus_error.hpp and
//    folded into bus_status(); protocol/bus errors (CAN_ERR_PROT, which bus-error frames
//    carry) and lost arbitration stay off because they may flood,
//  - SO_TIMESTAMPNS: the kernel's receive time of every frame (CLOCK_REALTIME) via recvmsg,
//  - SO_RXQ_OVFL: the kernel's count of frames dropped for a full socket buffer (rx_dropped),
//  - CAN_RAW_FD_FRAMES when the caller wants FD and the interface MTU is CANFD_MTU.
// Every system call is checked; failures come back as values with a message built from
// errno. The bit rate is the interface's (`ip link set can0 type can bitrate ...`), not set here.
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "pkmd/common/unique_fd.hpp"
#include "pkmd/drivers/transport.hpp"

namespace pkmd::drivers {

struct SocketCanOptions {
  std::span<const CanFilter> filters;  // empty: receive every data frame
  bool want_fd = false;                // enable CAN FD if the interface supports it
  bool error_frames = true;            // receive and decode error frames
  bool timestamps = true;              // kernel receive timestamps
};

enum class SocketCanErrorKind : std::uint8_t {
  none,
  no_kernel_support,  // socket(PF_CAN) -> EAFNOSUPPORT: CONFIG_CAN missing or can.ko not loaded
  no_raw_protocol,    // -> EPROTONOSUPPORT: can-raw.ko not loaded
  bad_name,           // interface name empty or too long
  no_interface,       // no such interface
  not_can,            // the interface is not a CAN interface (MTU is not CAN_MTU/CANFD_MTU)
  system,             // any other failing call (errno in SocketCanError::err)
};

struct SocketCanError {
  SocketCanErrorKind kind = SocketCanErrorKind::none;
  int err = 0;          // errno of the failing call, 0 if none
  std::string message;  // names the call, errno (name and text) and what to do
};

// "socket(PF_CAN, SOCK_RAW, CAN_RAW): Address family not supported by protocol (EAFNOSUPPORT)".
std::string errno_message(std::string_view call, int err);

class SocketCanTransport final : public Transport {
 public:
  struct Opened {
    std::unique_ptr<SocketCanTransport> transport;  // null on failure
    SocketCanError error;
  };
  static Opened open(std::string_view ifname, const SocketCanOptions& options = {});

  IoResult send(const Frame& f) noexcept override;
  IoResult receive(Frame& f) noexcept override;
  IoResult set_filters(std::span<const CanFilter> filters) noexcept override;
  TransportCounters counters() const noexcept override;
  BusStatus bus_status() const noexcept override { return status_; }
  bool fd_enabled() const noexcept override { return fd_; }
  int last_errno() const noexcept override { return last_errno_; }
  const char* kind() const noexcept override { return "socketcan"; }
  int poll_fd() const noexcept override { return fd_handle_.get(); }

  const std::string& ifname() const noexcept { return ifname_; }
  int fd() const noexcept { return fd_handle_.get(); }

 private:
  SocketCanTransport(UniqueFd fd, std::string ifname, bool fd_enabled) noexcept
      : fd_handle_(std::move(fd)), ifname_(std::move(ifname)), fd_(fd_enabled) {}

  UniqueFd fd_handle_;
  std::string ifname_;
  bool fd_ = false;
  int last_errno_ = 0;
  std::uint32_t kernel_drops_ = 0;  // last SO_RXQ_OVFL value (cumulative in the kernel)
  BusStatus status_;
  std::atomic<std::uint64_t> tx_frames_{0}, rx_frames_{0}, tx_dropped_{0}, rx_dropped_{0}, tx_errors_{0}, rx_errors_{0},
      error_frames_{0};
};

}  // namespace pkmd::drivers
