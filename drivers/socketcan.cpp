// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/socketcan.hpp"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>

#include <array>
#include <cstring>

namespace pkmd::drivers {
namespace {

// The kernel delivers an error frame when its class bits meet this mask. Bus-error frames
// (berr-reporting) carry CAN_ERR_PROT | CAN_ERR_BUSERROR, arbitration losses CAN_ERR_LOSTARB:
// on a noisy bus they come by the thousand and would take the receive budget the TPDOs need.
// The controller state (warning, passive, bus-off, restart) is all pkmd acts on.
constexpr can_err_mask_t kErrorMask =
    CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_TRX | CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED | CAN_ERR_CNT;

SocketCanError failure(SocketCanErrorKind kind, std::string_view call, int err, std::string_view hint = {}) {
  std::string m = errno_message(call, err);
  if (!hint.empty()) {
    m += ": ";
    m += hint;
  }
  return {kind, err, std::move(m)};
}

template <class T>
int set_option(int fd, int level, int name, const T& value) {
  return ::setsockopt(fd, level, name, &value, sizeof value);
}

// Kernel frame <-> Frame. struct can_frame and canfd_frame share their layout up to data.
void to_kernel(const Frame& f, canfd_frame& k) {
  std::memset(&k, 0, sizeof k);
  k.can_id = f.id & (f.eff() ? CAN_EFF_MASK : CAN_SFF_MASK);
  if (f.eff()) k.can_id |= CAN_EFF_FLAG;
  if (f.rtr()) k.can_id |= CAN_RTR_FLAG;
  k.len = f.len;
  if (f.fd()) {
    k.flags = CANFD_FDF;
    if (f.brs()) k.flags |= CANFD_BRS;
  }
  std::memcpy(k.data, f.data.data(), f.len);
}

void from_kernel(const canfd_frame& k, bool is_fd, Frame& f) {
  f = Frame{};
  if ((k.can_id & CAN_ERR_FLAG) != 0) {
    f.flags = drivers::frame_flags::kErr;
    f.id = k.can_id & CAN_ERR_MASK;
  } else if ((k.can_id & CAN_EFF_FLAG) != 0) {
    f.flags = drivers::frame_flags::kEff;
    f.id = k.can_id & CAN_EFF_MASK;
  } else {
    f.id = k.can_id & CAN_SFF_MASK;
  }
  if ((k.can_id & CAN_RTR_FLAG) != 0) f.flags |= drivers::frame_flags::kRtr;
  if (is_fd) {
    f.flags |= drivers::frame_flags::kFd;
    if ((k.flags & CANFD_BRS) != 0) f.flags |= drivers::frame_flags::kBrs;
    if ((k.flags & CANFD_ESI) != 0) f.flags |= drivers::frame_flags::kEsi;
  }
  const std::uint8_t max = is_fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN;
  f.len = k.len <= max ? k.len : max;
  std::memcpy(f.data.data(), k.data, f.len);
}

}  // namespace

std::string errno_message(std::string_view call, int err) {
  std::string m(call);
  m += ": ";
  const char* desc = ::strerrordesc_np(err);
  const char* name = ::strerrorname_np(err);
  m += desc != nullptr ? desc : "unknown error";
  m += " (";
  m += name != nullptr ? name : ("errno " + std::to_string(err)).c_str();
  m += ")";
  return m;
}

SocketCanTransport::Opened SocketCanTransport::open(std::string_view ifname, const SocketCanOptions& options) {
  Opened out;
  const std::string name(ifname);
  if (name.empty() || name.size() >= IFNAMSIZ) {
    out.error = {SocketCanErrorKind::bad_name, 0,
                 "interface name '" + name + "' must have 1 to " + std::to_string(IFNAMSIZ - 1) + " characters"};
    return out;
  }

  UniqueFd fd(::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW));
  if (!fd) {
    const int err = errno;
    if (err == EAFNOSUPPORT) {
      out.error = failure(SocketCanErrorKind::no_kernel_support, "socket(PF_CAN, SOCK_RAW, CAN_RAW)", err,
                          "kernel has no SocketCAN (CONFIG_CAN); use the loopback bus (spec \"loopback\") "
                          "or a kernel with the can, can-raw and vcan modules (modprobe can-raw)");
    } else if (err == EPROTONOSUPPORT) {
      out.error = failure(SocketCanErrorKind::no_raw_protocol, "socket(PF_CAN, SOCK_RAW, CAN_RAW)", err,
                          "kernel has SocketCAN but no raw CAN protocol (CONFIG_CAN_RAW); modprobe can-raw");
    } else {
      out.error = failure(SocketCanErrorKind::system, "socket(PF_CAN, SOCK_RAW, CAN_RAW)", err);
    }
    return out;
  }

  ifreq ifr{};
  std::memcpy(ifr.ifr_name, name.c_str(), name.size() + 1);
  if (::ioctl(fd.get(), SIOCGIFINDEX, &ifr) < 0) {
    const int err = errno;
    out.error = failure(err == ENODEV ? SocketCanErrorKind::no_interface : SocketCanErrorKind::system,
                        "ioctl(SIOCGIFINDEX, " + name + ")", err,
                        err == ENODEV ? "no such interface (for a virtual bus: ip link add dev " + name +
                                            " type vcan && ip link set up " + name + ")"
                                      : "");
    return out;
  }
  const int ifindex = ifr.ifr_ifindex;

  if (::ioctl(fd.get(), SIOCGIFMTU, &ifr) < 0) {
    const int err = errno;  // before the message's string is built (it may allocate)
    out.error = failure(SocketCanErrorKind::system, "ioctl(SIOCGIFMTU, " + name + ")", err);
    return out;
  }
  const int mtu = ifr.ifr_mtu;
  if (mtu != static_cast<int>(CAN_MTU) && mtu < static_cast<int>(CANFD_MTU)) {
    out.error = {SocketCanErrorKind::not_can, 0,
                 "interface " + name + " has MTU " + std::to_string(mtu) + ": not a CAN interface"};
    return out;
  }
  // CANFD_MTU (72) or larger (CAN XL interfaces also carry FD): FD possible.
  const bool fd_enabled = options.want_fd && mtu >= static_cast<int>(CANFD_MTU);
  if (fd_enabled && set_option(fd.get(), SOL_CAN_RAW, CAN_RAW_FD_FRAMES, 1) < 0) {
    out.error = failure(SocketCanErrorKind::system, "setsockopt(CAN_RAW_FD_FRAMES)", errno);
    return out;
  }

  auto t = std::unique_ptr<SocketCanTransport>(new SocketCanTransport(std::move(fd), name, fd_enabled));
  if (!options.filters.empty() && t->set_filters(options.filters) != IoResult::ok) {
    out.error = failure(SocketCanErrorKind::system, "setsockopt(CAN_RAW_FILTER)", t->last_errno_);
    return out;
  }
  const int sock = t->fd();
  if (options.error_frames && set_option(sock, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, kErrorMask) < 0) {
    out.error = failure(SocketCanErrorKind::system, "setsockopt(CAN_RAW_ERR_FILTER)", errno);
    return out;
  }
  if (options.timestamps && set_option(sock, SOL_SOCKET, SO_TIMESTAMPNS, 1) < 0) {
    out.error = failure(SocketCanErrorKind::system, "setsockopt(SO_TIMESTAMPNS)", errno);
    return out;
  }
  if (set_option(sock, SOL_SOCKET, SO_RXQ_OVFL, 1) < 0) {
    out.error = failure(SocketCanErrorKind::system, "setsockopt(SO_RXQ_OVFL)", errno);
    return out;
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifindex;
  if (::bind(sock, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) < 0) {
    const int err = errno;
    out.error = failure(SocketCanErrorKind::system, "bind(" + name + ")", err);
    return out;
  }
  out.transport = std::move(t);
  return out;
}

IoResult SocketCanTransport::set_filters(std::span<const CanFilter> filters) noexcept {
  if (filters.size() > kMaxFilters) {
    last_errno_ = E2BIG;  // more identifiers than one socket's filter list holds here
    return IoResult::invalid_frame;
  }
  std::array<can_filter, kMaxFilters> k{};
  for (std::size_t i = 0; i < filters.size(); ++i) {
    // Match standard frames only: CAN_EFF_FLAG in the mask with a clear flag in the id.
    k[i].can_id = filters[i].id & CAN_SFF_MASK;
    k[i].can_mask = (filters[i].mask & CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
  }
  // An empty list would receive nothing at all; "accept all" is the kernel's default filter.
  static const can_filter kAll{0, 0};
  const void* data = filters.empty() ? static_cast<const void*>(&kAll) : static_cast<const void*>(k.data());
  const socklen_t size = static_cast<socklen_t>(sizeof(can_filter) * (filters.empty() ? 1 : filters.size()));
  if (::setsockopt(fd(), SOL_CAN_RAW, CAN_RAW_FILTER, data, size) < 0) {
    last_errno_ = errno;
    return IoResult::error;
  }
  return IoResult::ok;
}

IoResult SocketCanTransport::send(const Frame& f) noexcept {
  if (f.err() || !drivers::valid_shape(f) || (f.fd() && !fd_)) {
    tx_errors_.fetch_add(1, std::memory_order_relaxed);
    return IoResult::invalid_frame;
  }
  canfd_frame k;
  to_kernel(f, k);
  const std::size_t size = f.fd() ? CANFD_MTU : CAN_MTU;
  const ssize_t n = ::write(fd(), &k, size);
  if (n == static_cast<ssize_t>(size)) {
    tx_frames_.fetch_add(1, std::memory_order_relaxed);
    return IoResult::ok;
  }
  if (n < 0) {
    last_errno_ = errno;
    // ENOBUFS: the interface's tx queue is full (CAN drivers report it instead of EAGAIN).
    if (last_errno_ == EAGAIN || last_errno_ == EWOULDBLOCK || last_errno_ == ENOBUFS) {
      tx_dropped_.fetch_add(1, std::memory_order_relaxed);
      return IoResult::would_block;
    }
    tx_errors_.fetch_add(1, std::memory_order_relaxed);
    if (last_errno_ == ENETDOWN || last_errno_ == ENXIO) return IoResult::bus_off;
    return IoResult::error;
  }
  last_errno_ = EIO;  // a short write of a CAN frame cannot happen; treat it as an I/O error
  tx_errors_.fetch_add(1, std::memory_order_relaxed);
  return IoResult::error;
}

IoResult SocketCanTransport::receive(Frame& f) noexcept {
  canfd_frame k;
  iovec iov{&k, sizeof k};
  // Room for SCM_TIMESTAMPNS (timespec) and SO_RXQ_OVFL (uint32).
  alignas(cmsghdr) std::array<char, CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t))> control{};
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control.data();
  msg.msg_controllen = control.size();
  const ssize_t n = ::recvmsg(fd(), &msg, MSG_DONTWAIT);
  if (n < 0) {
    last_errno_ = errno;
    if (last_errno_ == EAGAIN || last_errno_ == EWOULDBLOCK) return IoResult::would_block;
    rx_errors_.fetch_add(1, std::memory_order_relaxed);
    if (last_errno_ == ENETDOWN) return IoResult::bus_off;
    return IoResult::error;
  }
  const bool is_fd = n == static_cast<ssize_t>(CANFD_MTU);
  if (!is_fd && n != static_cast<ssize_t>(CAN_MTU)) {
    last_errno_ = EPROTO;  // not a frame: never from a CAN_RAW socket; counted, not trusted
    rx_errors_.fetch_add(1, std::memory_order_relaxed);
    return IoResult::error;
  }
  from_kernel(k, is_fd, f);
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPNS && c->cmsg_len >= CMSG_LEN(sizeof(timespec))) {
      timespec ts;
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      f.timestamp_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
    } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(std::uint32_t))) {
      std::uint32_t drops;
      std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
      if (drops != kernel_drops_) {  // cumulative in the kernel: add the difference
        rx_dropped_.fetch_add(drops - kernel_drops_, std::memory_order_relaxed);
        kernel_drops_ = drops;
      }
    }
  }
  if (f.err()) {
    error_frames_.fetch_add(1, std::memory_order_relaxed);
    apply_error_event(status_, decode_error_frame(f));
  } else {
    rx_frames_.fetch_add(1, std::memory_order_relaxed);
  }
  return IoResult::ok;
}

TransportCounters SocketCanTransport::counters() const noexcept {
  TransportCounters c;
  c.tx_frames = tx_frames_.load(std::memory_order_relaxed);
  c.rx_frames = rx_frames_.load(std::memory_order_relaxed);
  c.tx_dropped = tx_dropped_.load(std::memory_order_relaxed);
  c.rx_dropped = rx_dropped_.load(std::memory_order_relaxed);
  c.tx_errors = tx_errors_.load(std::memory_order_relaxed);
  c.rx_errors = rx_errors_.load(std::memory_order_relaxed);
  c.error_frames = error_frames_.load(std::memory_order_relaxed);
  return c;
}

}  // namespace pkmd::drivers
