// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/can_netlink.hpp"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/netlink.h>
#include <linux/if.h>
#include <linux/if_arp.h>
#include <linux/if_link.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <sys/socket.h>
#include <sys/time.h>

#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "pkmd/common/escaped.hpp"
#include "pkmd/common/unique_fd.hpp"
#include "pkmd/drivers/socketcan.hpp"

namespace pkmd::drivers {
namespace {

// Netlink's 4-byte alignment of messages (NLMSG_ALIGN) and attributes (RTA_ALIGN), without
// the headers' macros (some of them cast the old way).
constexpr std::size_t align4(std::size_t n) noexcept { return (n + 3) & ~std::size_t{3}; }
constexpr std::size_t kNlHeader = align4(sizeof(nlmsghdr));
constexpr std::size_t kAttrHeader = align4(sizeof(rtattr));

// The reply's buffer: a CAN interface's RTM_NEWLINK is about 1.5 KiB (with statistics); a
// reply over this is refused (MSG_TRUNC tells), not read in part.
constexpr std::size_t kReplyBuffer = 32 * 1024;

// The request: the headers' structs back to back (all 4-byte aligned, no padding between).
struct Request {
  nlmsghdr h;
  ifinfomsg ifi;
  rtattr name_attr;
  char name[IFNAMSIZ];
};
static_assert(offsetof(Request, ifi) == kNlHeader && offsetof(Request, name_attr) == kNlHeader + sizeof(ifinfomsg) &&
              offsetof(Request, name) == offsetof(Request, name_attr) + kAttrHeader);

std::string at(std::size_t offset) { return " at byte " + std::to_string(offset); }

CanNetlinkResult failure(std::string message, int err = 0) {
  CanNetlinkResult r;
  r.error = std::move(message);
  r.err = err;
  return r;
}

// The name a parse error gives an attribute: the ones read here by their header's name.
std::string link_attr_name(unsigned type) {
  switch (type) {
    case IFLA_IFNAME: return "IFLA_IFNAME";
    case IFLA_MTU: return "IFLA_MTU";
    case IFLA_OPERSTATE: return "IFLA_OPERSTATE";
    case IFLA_LINKINFO: return "IFLA_LINKINFO";
    default: return "link attribute " + std::to_string(type);
  }
}
std::string can_attr_name(unsigned type) {
  switch (type) {
    case IFLA_CAN_BITTIMING: return "IFLA_CAN_BITTIMING";
    case IFLA_CAN_DATA_BITTIMING: return "IFLA_CAN_DATA_BITTIMING";
    case IFLA_CAN_STATE: return "IFLA_CAN_STATE";
    case IFLA_CAN_CTRLMODE: return "IFLA_CAN_CTRLMODE";
    case IFLA_CAN_RESTART_MS: return "IFLA_CAN_RESTART_MS";
    case IFLA_CAN_BERR_COUNTER: return "IFLA_CAN_BERR_COUNTER";
    default: return "IFLA_CAN attribute " + std::to_string(type);
  }
}

// One attribute: its type (without NLA_F_NESTED / NLA_F_NET_BYTEORDER), its payload and the
// payload's offset in the whole reply (for the messages).
struct Attr {
  unsigned type = 0;
  std::span<const std::uint8_t> payload;
  std::size_t offset = 0;
};

// Calls fn(Attr) -> std::string (an error or "") for each attribute of `s`, which starts at
// byte `base` of the reply. Every length is checked against what is left of `s`: an
// attribute shorter than its header, or one running past the end of `s`, is an error, and
// so are bytes after the last attribute too few for a header.
template <class Fn>
std::string for_each_attr(std::span<const std::uint8_t> s, std::size_t base, const char* container, Fn&& fn) {
  std::size_t off = 0;
  while (off < s.size()) {
    const std::size_t left = s.size() - off;
    if (left < sizeof(rtattr))
      return std::to_string(left) + " bytes after the last attribute of " + container + at(base + off) +
             ", fewer than an attribute header (4)";
    rtattr a;
    std::memcpy(&a, s.data() + off, sizeof a);
    if (a.rta_len < sizeof(rtattr))
      return "attribute of length " + std::to_string(a.rta_len) + " in " + container + at(base + off) +
             ", shorter than its header (4)";
    if (a.rta_len > left)
      return "attribute of length " + std::to_string(a.rta_len) + " in " + container + at(base + off) +
             " runs past the end of its container (" + std::to_string(left) + " bytes left)";
    Attr attr;
    attr.type = static_cast<unsigned>(a.rta_type & NLA_TYPE_MASK);
    attr.payload = s.subspan(off + kAttrHeader, a.rta_len - kAttrHeader);
    attr.offset = base + off + kAttrHeader;
    if (std::string e = fn(attr); !e.empty()) return e;
    const std::size_t step = align4(a.rta_len);  // the last attribute's padding may be missing
    off = step < left ? off + step : s.size();
  }
  return {};
}

// A fixed-size attribute: at least sizeof(T) bytes (the kernel's structs only grow at their
// end), read by copy (the reply's bytes need not be aligned for T).
template <class T>
std::string read_fixed(const Attr& a, const std::string& name, T& out) {
  if (a.payload.size() < sizeof(T))
    return name + at(a.offset) + " has " + std::to_string(a.payload.size()) + " bytes, fewer than the " +
           std::to_string(sizeof(T)) + " it carries";
  std::memcpy(&out, a.payload.data(), sizeof(T));
  return {};
}

// A string attribute: up to its first NUL, never past its payload.
std::string read_string(const Attr& a) {
  std::size_t n = 0;
  while (n < a.payload.size() && a.payload[n] != 0) ++n;
  return std::string(reinterpret_cast<const char*>(a.payload.data()), n);
}

// The kernel leaves a bit rate it does not have out, or (CAN_BITRATE_UNKNOWN) says so.
std::optional<std::uint32_t> known_rate(std::uint32_t r) {
  if (r == 0 || r == 0xFFFFFFFFu) return std::nullopt;
  return r;
}

std::string parse_can_data(std::span<const std::uint8_t> data, std::size_t base, CanInterfaceInfo& info) {
  return for_each_attr(data, base, "IFLA_INFO_DATA", [&info](const Attr& a) -> std::string {
    const std::string name = can_attr_name(a.type);
    switch (a.type) {
      case IFLA_CAN_BITTIMING:
      case IFLA_CAN_DATA_BITTIMING: {
        can_bittiming bt{};
        if (std::string e = read_fixed(a, name, bt); !e.empty()) return e;
        const bool is_data = a.type == IFLA_CAN_DATA_BITTIMING;
        (is_data ? info.data_bitrate : info.bitrate) = known_rate(bt.bitrate);
        (is_data ? info.data_sample_point_permille : info.sample_point_permille) =
            bt.sample_point != 0 ? std::optional<std::uint32_t>(bt.sample_point) : std::nullopt;
        return {};
      }
      case IFLA_CAN_STATE: {
        std::uint32_t s = 0;
        if (std::string e = read_fixed(a, name, s); !e.empty()) return e;
        if (s <= static_cast<std::uint32_t>(CanLinkState::sleeping)) info.state = static_cast<CanLinkState>(s);
        return {};  // a state newer than this code: not reported
      }
      case IFLA_CAN_CTRLMODE: {
        can_ctrlmode cm{};
        if (std::string e = read_fixed(a, name, cm); !e.empty()) return e;
        info.ctrlmode = cm.flags;
        return {};
      }
      case IFLA_CAN_RESTART_MS: {
        std::uint32_t ms = 0;
        if (std::string e = read_fixed(a, name, ms); !e.empty()) return e;
        info.restart_ms = ms;
        return {};
      }
      case IFLA_CAN_BERR_COUNTER: {
        can_berr_counter c{};
        if (std::string e = read_fixed(a, name, c); !e.empty()) return e;
        info.tx_errors = c.txerr;
        info.rx_errors = c.rxerr;
        return {};
      }
      default: return {};  // clock, bit-timing constants, termination, TDC: not needed here
    }
  });
}

std::string parse_link(std::span<const std::uint8_t> body, std::size_t base, CanInterfaceInfo& info) {
  if (body.size() < sizeof(ifinfomsg))
    return "RTM_NEWLINK" + at(base) + " has " + std::to_string(body.size()) + " bytes, fewer than its ifinfomsg (" +
           std::to_string(sizeof(ifinfomsg)) + ")";
  ifinfomsg ifi;
  std::memcpy(&ifi, body.data(), sizeof ifi);
  info.index = ifi.ifi_index;
  info.link_type = ifi.ifi_type;
  info.up = (ifi.ifi_flags & IFF_UP) != 0;
  const std::size_t attrs_at = align4(sizeof(ifinfomsg));  // = sizeof(ifinfomsg): checked above
  std::span<const std::uint8_t> can_data;                  // IFLA_INFO_DATA, read once the kind is known
  std::size_t can_data_at = 0;
  std::string e = for_each_attr(body.subspan(attrs_at), base + attrs_at, "RTM_NEWLINK", [&](const Attr& a) {
    switch (a.type) {
      case IFLA_IFNAME: info.name = read_string(a); return std::string();
      case IFLA_MTU: {
        std::uint32_t mtu = 0;
        if (std::string err = read_fixed(a, link_attr_name(a.type), mtu); !err.empty()) return err;
        info.mtu = mtu;
        return std::string();
      }
      case IFLA_OPERSTATE: {
        std::uint8_t s = 0;
        if (std::string err = read_fixed(a, link_attr_name(a.type), s); !err.empty()) return err;
        info.operstate = s;
        return std::string();
      }
      case IFLA_LINKINFO:
        return for_each_attr(a.payload, a.offset, "IFLA_LINKINFO", [&](const Attr& i) {
          if (i.type == IFLA_INFO_KIND) {
            info.kind = read_string(i);
          } else if (i.type == IFLA_INFO_DATA) {
            can_data = i.payload;
            can_data_at = i.offset;
          }
          return std::string();
        });
      default: return std::string();
    }
  });
  if (!e.empty()) return e;
  if (info.name.empty()) return "RTM_NEWLINK" + at(base) + " names no interface (no IFLA_IFNAME)";
  // IFLA_INFO_DATA is the link kind's own: CAN's attributes only under kind "can".
  if (info.kind == "can" && !can_data.empty()) {
    if (e = parse_can_data(can_data, can_data_at, info); !e.empty()) return e;
  }
  if (info.kind == "can")
    info.fd = info.ctrlmode && (*info.ctrlmode & CAN_CTRLMODE_FD) != 0;
  else
    info.fd = info.mtu && *info.mtu >= CANFD_MTU;  // a virtual bus carries FD frames at MTU 72
  return {};
}

std::string rate(std::uint32_t r) { return std::to_string(r) + " bit/s"; }
std::string rate(double r) { return std::to_string(std::llround(r)) + " bit/s"; }
std::string number(double r) { return std::to_string(std::llround(r)); }
std::string permille(std::uint32_t p) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%u.%u %%", p / 10, p % 10);
  return buf;
}
bool same_rate(std::uint32_t actual, double configured) {
  return std::fabs(static_cast<double>(actual) - configured) <= kCanBitrateTolerance * configured;
}

// The fix for a controller's timing, as one `ip link` and as the .network file's keys.
std::string timing_fix(const std::string& name, double bitrate, bool fd, double data_bitrate) {
  std::string ip = "ip link set " + name + " down && ip link set " + name + " type can bitrate " + number(bitrate);
  std::string networkd = "BitRate=" + number(bitrate);
  if (fd) {
    ip += data_bitrate > 0 ? " dbitrate " + number(data_bitrate) : std::string(" dbitrate ...");
    ip += " fd on";
    networkd += data_bitrate > 0 ? ", DataBitRate=" + number(data_bitrate) : std::string(", DataBitRate=...");
    networkd += ", FDMode=yes";
  }
  ip += " restart-ms 100 && ip link set " + name + " up";
  return "set the interface's timing (" + ip + "; or " + networkd + " in the [CAN] section of its systemd-networkd " +
         ".network file, see docs/can-interfaces.md) or correct the config";
}

}  // namespace

const char* to_string(CanLinkState s) noexcept {
  switch (s) {
    case CanLinkState::error_active: return "error-active";
    case CanLinkState::error_warning: return "error-warning";
    case CanLinkState::error_passive: return "error-passive";
    case CanLinkState::bus_off: return "bus-off";
    case CanLinkState::stopped: return "stopped";
    case CanLinkState::sleeping: return "sleeping";
  }
  return "unknown";
}

bool CanInterfaceInfo::is_can() const noexcept { return link_type == ARPHRD_CAN; }
bool CanInterfaceInfo::is_virtual() const noexcept { return kind == "vcan" || kind == "vxcan"; }

CanNetlinkResult parse_can_link_reply(std::span<const std::uint8_t> reply) {
  CanNetlinkResult out;
  bool found = false;
  std::size_t off = 0;
  while (off < reply.size()) {
    const std::size_t left = reply.size() - off;
    if (left < sizeof(nlmsghdr))
      return failure("rtnetlink reply cut short: " + std::to_string(left) + " bytes" + at(off) +
                     ", fewer than a message header (" + std::to_string(sizeof(nlmsghdr)) + ")");
    nlmsghdr h;
    std::memcpy(&h, reply.data() + off, sizeof h);
    if (h.nlmsg_len < sizeof(nlmsghdr))
      return failure("rtnetlink message" + at(off) + " of length " + std::to_string(h.nlmsg_len) +
                     ", shorter than its header");
    if (h.nlmsg_len > left)
      return failure("rtnetlink reply cut short: the message" + at(off) + " has length " + std::to_string(h.nlmsg_len) +
                     ", " + std::to_string(left) + " bytes are left");
    const std::size_t body_at = off + kNlHeader;
    const auto body = reply.subspan(body_at, h.nlmsg_len - kNlHeader);
    if (h.nlmsg_type == NLMSG_DONE) break;
    if (h.nlmsg_type == NLMSG_ERROR) {
      int code;  // nlmsgerr's first member; the request it answers follows
      if (body.size() < sizeof code)
        return failure("rtnetlink NLMSG_ERROR" + at(off) + " of " + std::to_string(body.size()) +
                       " bytes has no error code");
      std::memcpy(&code, body.data(), sizeof code);
      if (code != 0) {
        const int err = code == std::numeric_limits<int>::min() ? EPROTO : std::abs(code);  // -errno
        return failure("the kernel answered RTM_GETLINK with " + errno_message("NLMSG_ERROR", err), err);
      }
      // error 0: an acknowledgement
    } else if (h.nlmsg_type == RTM_NEWLINK) {
      if (found) return failure("rtnetlink reply has a second RTM_NEWLINK" + at(off) + ": one interface was asked for");
      found = true;
      if (std::string e = parse_link(body, body_at, out.info); !e.empty()) return failure("rtnetlink reply: " + e);
    }
    // other types (NLMSG_NOOP, ...): skipped
    const std::size_t step = align4(h.nlmsg_len);
    off = step < left ? off + step : reply.size();
  }
  if (!found) return failure(reply.empty() ? "rtnetlink reply is empty" : "rtnetlink reply has no RTM_NEWLINK message");
  return out;
}

CanNetlinkResult query_can_interface(std::string_view ifname) {
  const std::string name(ifname);
  const std::string who = "interface " + escaped(name) + ": ";
  if (name.empty() || name.size() >= IFNAMSIZ || name.find('\0') != std::string::npos)
    return failure(who + "the name must have 1 to " + std::to_string(IFNAMSIZ - 1) + " characters", EINVAL);

  UniqueFd fd(::socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE));
  if (!fd) {
    const int err = errno;
    return failure(who + errno_message("socket(AF_NETLINK, SOCK_RAW, NETLINK_ROUTE)", err), err);
  }
  timeval tv{};
  tv.tv_sec = 1;
  if (::setsockopt(fd.get(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv) < 0) {
    const int err = errno;
    return failure(who + errno_message("setsockopt(SO_RCVTIMEO)", err), err);
  }

  // nlmsghdr + ifinfomsg + IFLA_IFNAME (NUL-terminated), as `ip link show NAME` sends it.
  const std::uint32_t seq = 1;
  Request req{};
  const std::size_t size = offsetof(Request, name) + align4(name.size() + 1);
  req.h.nlmsg_len = static_cast<std::uint32_t>(size);
  req.h.nlmsg_type = RTM_GETLINK;
  req.h.nlmsg_flags = NLM_F_REQUEST;
  req.h.nlmsg_seq = seq;
  req.ifi.ifi_family = AF_UNSPEC;
  req.name_attr.rta_len = static_cast<unsigned short>(sizeof req.name_attr + name.size() + 1);
  req.name_attr.rta_type = IFLA_IFNAME;
  std::memcpy(req.name, name.c_str(), name.size() + 1);

  sockaddr_nl kernel{};
  kernel.nl_family = AF_NETLINK;
  ssize_t n;
  do {
    n = ::sendto(fd.get(), &req, size, 0, reinterpret_cast<const sockaddr*>(&kernel), sizeof kernel);
  } while (n < 0 && errno == EINTR);
  if (n < 0) {
    const int err = errno;
    return failure(who + errno_message("sendto(RTM_GETLINK)", err), err);
  }
  if (static_cast<std::size_t>(n) != size)
    return failure(who + "sendto(RTM_GETLINK) sent " + std::to_string(n) + " of " + std::to_string(size) + " bytes",
                   EIO);

  std::vector<std::uint8_t> buf(kReplyBuffer);
  sockaddr_nl from{};
  socklen_t from_len = sizeof from;
  do {
    from_len = sizeof from;
    n = ::recvfrom(fd.get(), buf.data(), buf.size(), MSG_TRUNC, reinterpret_cast<sockaddr*>(&from), &from_len);
  } while (n < 0 && errno == EINTR);
  if (n < 0) {
    const int err = errno;
    if (err == EAGAIN || err == EWOULDBLOCK) return failure(who + "no rtnetlink reply within 1 s", err);
    return failure(who + errno_message("recvfrom(rtnetlink)", err), err);
  }
  if (static_cast<std::size_t>(n) > buf.size())
    return failure(who + "rtnetlink reply of " + std::to_string(n) + " bytes exceeds the " +
                       std::to_string(buf.size()) + "-byte buffer",
                   EMSGSIZE);
  if (from_len < sizeof from || from.nl_family != AF_NETLINK || from.nl_pid != 0)
    return failure(who + "rtnetlink reply not from the kernel (port " + std::to_string(from.nl_pid) + ")", EPROTO);
  const auto reply = std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(n));
  if (reply.size() >= sizeof(nlmsghdr)) {
    nlmsghdr rh;
    std::memcpy(&rh, reply.data(), sizeof rh);
    if (rh.nlmsg_seq != seq)
      return failure(
          who + "rtnetlink reply to sequence number " + std::to_string(rh.nlmsg_seq) + ", not " + std::to_string(seq),
          EPROTO);
  }

  CanNetlinkResult r = parse_can_link_reply(reply);
  if (!r.ok()) {
    if (r.err == ENODEV)
      r.error = who + "no such interface (ip link show; for a virtual bus: ip link add dev " + escaped(name) +
                " type vcan && ip link set up " + escaped(name) + ")";
    else
      r.error = who + r.error;
    return r;
  }
  if (r.info.name != name) return failure(who + "the kernel answered for interface " + escaped(r.info.name), EPROTO);
  return r;
}

std::string check_can_bitrate(const CanInterfaceInfo& info, double configured_bitrate, bool fd,
                              double configured_data_bitrate) {
  const std::string name = escaped(info.name);
  const std::string iface = "interface " + name;
  if (!info.is_can())
    return iface + " is not a CAN interface (link type " + std::to_string(info.link_type) +
           ", not ARPHRD_CAN 280): the bus's socketcan: spec must name one (ip -details link show lists them)";
  if (info.kind == "can") {
    if (!info.bitrate)
      return iface + " has no bit rate set, the config says " + rate(configured_bitrate) + ": " +
             timing_fix(name, configured_bitrate, fd, configured_data_bitrate);
    if (!same_rate(*info.bitrate, configured_bitrate))
      return iface + " runs at " + rate(*info.bitrate) + ", the config (can.buses[].bitrate) says " +
             rate(configured_bitrate) + ": " + timing_fix(name, configured_bitrate, fd, configured_data_bitrate);
    if (fd && !info.fd)
      return iface + " is not in CAN FD mode, the config says fd: true: " +
             timing_fix(name, configured_bitrate, fd, configured_data_bitrate);
    if (fd && configured_data_bitrate > 0) {
      if (!info.data_bitrate)
        return iface + " has no data bit rate set, the config (can.buses[].data_bitrate) says " +
               rate(configured_data_bitrate) + ": " + timing_fix(name, configured_bitrate, fd, configured_data_bitrate);
      if (!same_rate(*info.data_bitrate, configured_data_bitrate))
        return iface + " runs its data phase at " + rate(*info.data_bitrate) +
               ", the config (can.buses[].data_bitrate) says " + rate(configured_data_bitrate) + ": " +
               timing_fix(name, configured_bitrate, fd, configured_data_bitrate);
    }
  } else if (fd && !info.fd && info.mtu) {
    // A virtual bus (or a CAN interface without a link kind): no bit timing to compare.
    return iface + " has MTU " + std::to_string(*info.mtu) +
           ", the config says fd: true, which needs MTU 72 (ip link set " + name + " mtu 72)";
  }
  if (!info.up)
    return iface + " is down: ip link set " + name + " up (or networkctl up " + name +
           " where systemd-networkd manages it)";
  if (info.state == CanLinkState::bus_off)
    return iface + " is bus-off" +
           (info.restart_ms && *info.restart_ms > 0 ? std::string()
                                                    : std::string(" and has no automatic restart (restart-ms 0)")) +
           ": check the wiring, termination and every node's bit rate, then ip link set " + name + " type can restart";
  if (info.state == CanLinkState::stopped)
    return iface + " is up but its controller is stopped: ip link set " + name + " down && ip link set " + name + " up";
  return {};
}

std::string describe(const CanInterfaceInfo& info) {
  std::string s = escaped(info.name) + ": " + (info.up ? "up" : "down");
  if (!info.is_can()) return s + ", not a CAN interface (link type " + std::to_string(info.link_type) + ")";
  if (info.is_virtual()) {
    s += ", " + escaped(info.kind) + " (virtual, no bit rate)";
    if (info.fd) s += ", FD";
    return s;
  }
  s += ", " + (info.kind.empty() ? std::string("no link kind") : escaped(info.kind));
  if (info.bitrate) {
    s += ", " + rate(*info.bitrate);
    if (info.sample_point_permille) s += " (sample point " + permille(*info.sample_point_permille) + ")";
  } else {
    s += info.kind == "can" ? ", bit rate not set" : ", bit rate unknown";
  }
  if (info.fd) {
    s += ", FD";
    if (info.data_bitrate) {
      s += " data " + rate(*info.data_bitrate);
      if (info.data_sample_point_permille) s += " (sample point " + permille(*info.data_sample_point_permille) + ")";
    }
  }
  if (info.state) s += std::string(", ") + to_string(*info.state);
  if (info.tx_errors) s += ", tx errors " + std::to_string(*info.tx_errors);
  if (info.rx_errors) s += ", rx errors " + std::to_string(*info.rx_errors);
  if (info.restart_ms) s += ", restart-ms " + std::to_string(*info.restart_ms);
  return s;
}

}  // namespace pkmd::drivers
