// SPDX-License-Identifier: Apache-2.0
// The rtnetlink description of a SocketCAN interface. This kernel has no SocketCAN, so the
// replies are built here the way the kernel's rtnl_fill_ifinfo and can_fill_info write them:
// nlmsghdr, ifinfomsg and rtattrs from the UAPI headers, every attribute padded to 4 bytes, a
// nest's length covering its padded children, the attributes pkmd does not read (statistics,
// qdisc, bit-timing constants, clock) in between. The builder knows nothing of the parser, so
// the expectations are the kernel's format, not the parser's output read back.
#include "pkmd/drivers/can_netlink.hpp"

#include <errno.h>
#include <gtest/gtest.h>
#include <linux/can/netlink.h>
#include <linux/if.h>
#include <linux/if_arp.h>
#include <linux/if_link.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

namespace pkmd::drivers {
namespace {

// Netlink messages as bytes, built as the kernel's nlmsg_put / nla_put / nla_nest_start do.
class NetlinkBuilder {
 public:
  // Starts a message; end_message() sets its length.
  std::size_t begin_message(std::uint16_t type, std::uint32_t seq = 1) {
    const std::size_t at = bytes.size();
    nlmsghdr h{};
    h.nlmsg_type = type;
    h.nlmsg_seq = seq;
    h.nlmsg_pid = 4242;
    append(&h, sizeof h);
    return at;
  }
  void end_message(std::size_t at) { set_u32(at, static_cast<std::uint32_t>(bytes.size() - at)); }

  template <class T>
  void put(const T& v) {
    append(&v, sizeof v);
  }
  // One attribute: header, payload, padding to 4 bytes (not counted in rta_len). Returns the
  // offset of its header.
  std::size_t attr(std::uint16_t type, const void* data, std::size_t n) {
    const std::size_t at = bytes.size();
    rtattr a{};
    a.rta_len = static_cast<unsigned short>(sizeof a + n);
    a.rta_type = type;
    append(&a, sizeof a);
    append(data, n);
    return at;
  }
  template <class T>
  std::size_t attr(std::uint16_t type, const T& v) {
    return attr(type, &v, sizeof v);
  }
  std::size_t attr_string(std::uint16_t type, std::string_view s) {  // nla_put_string: with its NUL
    std::string z(s);
    return attr(type, z.c_str(), z.size() + 1);
  }
  // A nest: its length, set by end_nest, covers its children with their padding.
  std::size_t begin_nest(std::uint16_t type) { return attr(type, nullptr, 0); }
  void end_nest(std::size_t at) {
    const auto len = static_cast<unsigned short>(bytes.size() - at);
    std::memcpy(bytes.data() + at, &len, sizeof len);
  }

  std::vector<std::uint8_t> bytes;

 private:
  void append(const void* data, std::size_t n) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    if (n != 0) bytes.insert(bytes.end(), p, p + n);
    while (bytes.size() % 4 != 0) bytes.push_back(0);
  }
  void set_u32(std::size_t at, std::uint32_t v) { std::memcpy(bytes.data() + at, &v, sizeof v); }
};

// What an interface looks like to the kernel, to build its RTM_NEWLINK from.
struct Link {
  std::string name = "can0";
  int index = 5;
  std::uint16_t type = ARPHRD_CAN;
  bool up = true;
  std::uint8_t operstate = IF_OPER_UP;
  std::uint32_t mtu = 16;  // CAN_MTU
  std::optional<std::string> kind = "can";
  bool info_data = true;  // an IFLA_INFO_DATA nest (a CAN controller's)
  std::optional<can_bittiming> bittiming;
  std::optional<can_bittiming> data_bittiming;
  std::uint32_t state = CAN_STATE_ERROR_ACTIVE;
  std::uint32_t ctrlmode = 0;
  std::uint32_t restart_ms = 100;
  std::optional<can_berr_counter> berr = can_berr_counter{0, 0};
  bool nested_flag = false;  // NLA_F_NESTED on the nests (nla_nest_start rather than _noflag)
};

// 40 MHz clock, one time quantum 25 ns: 1 Mbit/s = 40 tq, sample point (1 + 17 + 17) / 40.
can_bittiming nominal_1m() { return can_bittiming{1'000'000, 875, 25, 17, 17, 5, 1, 1}; }
// 500 kbit/s at the same clock: 80 tq.
can_bittiming nominal_500k() { return can_bittiming{500'000, 875, 25, 34, 35, 10, 1, 1}; }
// Data phase 5 Mbit/s = 8 tq, sample point (1 + 2 + 3) / 8.
can_bittiming data_5m() { return can_bittiming{5'000'000, 750, 25, 2, 3, 2, 1, 1}; }

// Offsets of the attributes a test corrupts.
struct Built {
  std::vector<std::uint8_t> bytes;
  std::size_t ifname = 0, mtu = 0, linkinfo = 0, info_data = 0, bittiming = 0;
};

Built build(const Link& l) {
  NetlinkBuilder b;
  Built out;
  const std::size_t msg = b.begin_message(RTM_NEWLINK);
  ifinfomsg ifi{};
  ifi.ifi_family = AF_UNSPEC;
  ifi.ifi_type = l.type;
  ifi.ifi_index = l.index;
  ifi.ifi_flags = static_cast<unsigned>(IFF_NOARP);
  if (l.up) ifi.ifi_flags |= static_cast<unsigned>(IFF_UP | IFF_RUNNING | IFF_LOWER_UP);
  b.put(ifi);
  out.ifname = b.attr_string(IFLA_IFNAME, l.name);
  b.attr(IFLA_TXQLEN, std::uint32_t{10});
  b.attr(IFLA_OPERSTATE, l.operstate);  // u8: rta_len 5, padded to 8
  b.attr(IFLA_LINKMODE, std::uint8_t{0});
  out.mtu = b.attr(IFLA_MTU, l.mtu);
  b.attr(IFLA_MIN_MTU, l.mtu);
  b.attr(IFLA_MAX_MTU, l.mtu);
  b.attr(IFLA_CARRIER, static_cast<std::uint8_t>(l.up ? 1 : 0));
  b.attr_string(IFLA_QDISC, "pfifo_fast");
  rtnl_link_stats64 stats{};
  stats.rx_packets = 123456;
  stats.tx_packets = 654321;
  b.attr(IFLA_STATS64, stats);
  if (l.kind) {
    const auto nested = static_cast<std::uint16_t>(l.nested_flag ? NLA_F_NESTED : 0);
    out.linkinfo = b.begin_nest(static_cast<std::uint16_t>(IFLA_LINKINFO | nested));
    b.attr_string(IFLA_INFO_KIND, *l.kind);
    if (l.info_data) {
      out.info_data = b.begin_nest(static_cast<std::uint16_t>(IFLA_INFO_DATA | nested));
      if (l.bittiming) out.bittiming = b.attr(IFLA_CAN_BITTIMING, *l.bittiming);
      can_bittiming_const btc{};
      std::memcpy(btc.name, "m_can", 6);
      btc.tseg1_min = 2;
      btc.tseg1_max = 256;
      btc.brp_max = 512;
      b.attr(IFLA_CAN_BITTIMING_CONST, btc);
      b.attr(IFLA_CAN_CLOCK, can_clock{40'000'000});
      b.attr(IFLA_CAN_STATE, l.state);
      b.attr(IFLA_CAN_CTRLMODE, can_ctrlmode{0, l.ctrlmode});
      b.attr(IFLA_CAN_RESTART_MS, l.restart_ms);
      if (l.berr) b.attr(IFLA_CAN_BERR_COUNTER, *l.berr);
      if (l.data_bittiming) {
        b.attr(IFLA_CAN_DATA_BITTIMING, *l.data_bittiming);
        b.attr(IFLA_CAN_DATA_BITTIMING_CONST, btc);
      }
      b.end_nest(out.info_data);
      b.attr(IFLA_INFO_XSTATS, can_device_stats{});
    }
    b.end_nest(out.linkinfo);
  }
  b.end_message(msg);
  out.bytes = std::move(b.bytes);
  return out;
}

Link classical() {
  Link l;
  l.bittiming = nominal_1m();
  return l;
}
Link fd_link() {
  Link l;
  l.mtu = 72;  // CANFD_MTU
  l.bittiming = nominal_1m();
  l.data_bittiming = data_5m();
  l.ctrlmode = CAN_CTRLMODE_FD;
  return l;
}
Link vcan() {
  Link l;
  l.name = "vcan0";
  l.kind = "vcan";
  l.info_data = false;
  l.operstate = IF_OPER_UNKNOWN;  // vcan does not manage a carrier
  return l;
}

CanNetlinkResult parse(const std::vector<std::uint8_t>& bytes) { return parse_can_link_reply(bytes); }

void set_u16(std::vector<std::uint8_t>& b, std::size_t at, std::uint16_t v) {
  std::memcpy(b.data() + at, &v, sizeof v);
}
void set_u32(std::vector<std::uint8_t>& b, std::size_t at, std::uint32_t v) {
  std::memcpy(b.data() + at, &v, sizeof v);
}

bool contains(const std::string& s, std::string_view part) { return s.find(part) != std::string::npos; }

// --- Replies the kernel sends -----------------------------------------------------------

TEST(CanNetlink, ClassicalCanAt1MbitErrorActive) {
  const CanNetlinkResult r = parse(build(classical()).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  const CanInterfaceInfo& i = r.info;
  EXPECT_EQ(i.name, "can0");
  EXPECT_EQ(i.index, 5);
  EXPECT_TRUE(i.is_can());
  EXPECT_FALSE(i.is_virtual());
  EXPECT_EQ(i.kind, "can");
  EXPECT_TRUE(i.up);
  EXPECT_EQ(i.operstate, IF_OPER_UP);
  EXPECT_EQ(i.mtu, 16U);
  EXPECT_EQ(i.bitrate, 1'000'000U);
  EXPECT_EQ(i.sample_point_permille, 875U);
  EXPECT_EQ(i.data_bitrate, std::nullopt);
  EXPECT_FALSE(i.fd);
  EXPECT_EQ(i.ctrlmode, 0U);
  EXPECT_EQ(i.state, CanLinkState::error_active);
  EXPECT_EQ(i.tx_errors, 0);
  EXPECT_EQ(i.rx_errors, 0);
  EXPECT_EQ(i.restart_ms, 100U);
  EXPECT_EQ(
      describe(i),
      "can0: up, can, 1000000 bit/s (sample point 87.5 %), error-active, tx errors 0, rx errors 0, restart-ms 100");
  EXPECT_EQ(check_can_bitrate(i, 1.0e6, false, 0.0), "");
}

TEST(CanNetlink, CanFdAt1MbitWith5MbitData) {
  const CanNetlinkResult r = parse(build(fd_link()).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_TRUE(r.info.fd);
  EXPECT_EQ(r.info.bitrate, 1'000'000U);
  EXPECT_EQ(r.info.data_bitrate, 5'000'000U);
  EXPECT_EQ(r.info.data_sample_point_permille, 750U);
  EXPECT_EQ(r.info.mtu, 72U);
  EXPECT_EQ(describe(r.info),
            "can0: up, can, 1000000 bit/s (sample point 87.5 %), FD data 5000000 bit/s (sample point 75.0 %), "
            "error-active, tx errors 0, rx errors 0, restart-ms 100");
  EXPECT_EQ(check_can_bitrate(r.info, 1.0e6, true, 5.0e6), "");
  EXPECT_EQ(check_can_bitrate(r.info, 1.0e6, true, 0.0), "") << "no data bit rate configured: any";
  EXPECT_EQ(check_can_bitrate(r.info, 1.0e6, false, 0.0), "") << "an FD interface carries classical frames";
}

TEST(CanNetlink, NestsFlaggedNlaFNestedAreReadAlike) {
  Link l = fd_link();
  l.nested_flag = true;
  const CanNetlinkResult r = parse(build(l).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.kind, "can");
  EXPECT_EQ(r.info.data_bitrate, 5'000'000U);
}

TEST(CanNetlink, ErrorPassiveWithItsCountersIsReportedNotRefused) {
  Link l = classical();
  l.state = CAN_STATE_ERROR_PASSIVE;
  l.berr = can_berr_counter{130, 5};
  const CanNetlinkResult r = parse(build(l).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.state, CanLinkState::error_passive);
  EXPECT_EQ(r.info.tx_errors, 130);
  EXPECT_EQ(r.info.rx_errors, 5);
  EXPECT_TRUE(contains(describe(r.info), ", error-passive, tx errors 130, rx errors 5, restart-ms 100"))
      << describe(r.info);
  EXPECT_EQ(check_can_bitrate(r.info, 1.0e6, false, 0.0), "");
}

TEST(CanNetlink, BusOffIsRefusedAndSaysWhetherItRestarts) {
  Link l = classical();
  l.state = CAN_STATE_BUS_OFF;
  l.berr = can_berr_counter{256, 0};
  l.restart_ms = 0;
  CanNetlinkResult r = parse(build(l).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.state, CanLinkState::bus_off);
  EXPECT_EQ(r.info.tx_errors, 256);
  EXPECT_TRUE(contains(describe(r.info), ", bus-off, tx errors 256, rx errors 0, restart-ms 0")) << describe(r.info);
  std::string e = check_can_bitrate(r.info, 1.0e6, false, 0.0);
  EXPECT_TRUE(contains(e, "interface can0 is bus-off and has no automatic restart (restart-ms 0)")) << e;
  EXPECT_TRUE(contains(e, "ip link set can0 type can restart")) << e;
  l.restart_ms = 100;
  r = parse(build(l).bytes);
  e = check_can_bitrate(r.info, 1.0e6, false, 0.0);
  EXPECT_TRUE(contains(e, "interface can0 is bus-off:")) << e;
}

TEST(CanNetlink, VcanHasNoBitRateAndThatIsNoMismatch) {
  const CanNetlinkResult r = parse(build(vcan()).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.kind, "vcan");
  EXPECT_TRUE(r.info.is_can());
  EXPECT_TRUE(r.info.is_virtual());
  EXPECT_EQ(r.info.bitrate, std::nullopt);
  EXPECT_EQ(r.info.state, std::nullopt);
  EXPECT_EQ(r.info.tx_errors, std::nullopt);
  EXPECT_FALSE(r.info.fd);
  EXPECT_EQ(describe(r.info), "vcan0: up, vcan (virtual, no bit rate)");
  EXPECT_EQ(check_can_bitrate(r.info, 1.0e6, false, 0.0), "");
  EXPECT_EQ(check_can_bitrate(r.info, 125.0e3, false, 0.0), "");
  // Configured FD on a vcan of MTU 16: refused with the MTU fix; at MTU 72 fine.
  const std::string e = check_can_bitrate(r.info, 1.0e6, true, 5.0e6);
  EXPECT_TRUE(contains(e, "interface vcan0 has MTU 16, the config says fd: true")) << e;
  EXPECT_TRUE(contains(e, "ip link set vcan0 mtu 72")) << e;
  Link l = vcan();
  l.mtu = 72;
  const CanNetlinkResult f = parse(build(l).bytes);
  ASSERT_TRUE(f.ok()) << f.error;
  EXPECT_TRUE(f.info.fd);
  EXPECT_EQ(describe(f.info), "vcan0: up, vcan (virtual, no bit rate), FD");
  EXPECT_EQ(check_can_bitrate(f.info, 1.0e6, true, 5.0e6), "");
}

TEST(CanNetlink, ADownInterfaceIsRefused) {
  Link l = classical();
  l.up = false;
  l.operstate = IF_OPER_DOWN;
  l.state = CAN_STATE_STOPPED;
  CanNetlinkResult r = parse(build(l).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_FALSE(r.info.up);
  EXPECT_EQ(r.info.state, CanLinkState::stopped);
  EXPECT_EQ(describe(r.info),
            "can0: down, can, 1000000 bit/s (sample point 87.5 %), stopped, tx errors 0, rx errors 0, restart-ms 100");
  EXPECT_EQ(check_can_bitrate(r.info, 1.0e6, false, 0.0),
            "interface can0 is down: ip link set can0 up (or networkctl up can0 where systemd-networkd manages it)");
  Link v = vcan();
  v.up = false;
  r = parse(build(v).bytes);
  EXPECT_TRUE(contains(check_can_bitrate(r.info, 1.0e6, false, 0.0), "interface vcan0 is down"));
}

TEST(CanNetlink, ANonCanInterfaceIsSaidToBeOne) {
  Link l;
  l.name = "lo";
  l.type = ARPHRD_LOOPBACK;
  l.mtu = 65536;
  l.kind.reset();
  const CanNetlinkResult r = parse(build(l).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_FALSE(r.info.is_can());
  EXPECT_EQ(r.info.kind, "");
  EXPECT_EQ(describe(r.info), "lo: up, not a CAN interface (link type 772)");
  const std::string e = check_can_bitrate(r.info, 1.0e6, false, 0.0);
  EXPECT_TRUE(contains(e, "interface lo is not a CAN interface (link type 772")) << e;
}

TEST(CanNetlink, UnknownControllerStateIsLeftOut) {
  Link l = classical();
  l.state = 9;  // newer than CAN_STATE_SLEEPING
  const CanNetlinkResult r = parse(build(l).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.state, std::nullopt);
  EXPECT_EQ(describe(r.info),
            "can0: up, can, 1000000 bit/s (sample point 87.5 %), tx errors 0, rx errors 0, restart-ms 100");
}

TEST(CanNetlink, StatesPrintAsIpDoes) {
  EXPECT_STREQ(to_string(CanLinkState::error_active), "error-active");
  EXPECT_STREQ(to_string(CanLinkState::error_warning), "error-warning");
  EXPECT_STREQ(to_string(CanLinkState::error_passive), "error-passive");
  EXPECT_STREQ(to_string(CanLinkState::bus_off), "bus-off");
  EXPECT_STREQ(to_string(CanLinkState::stopped), "stopped");
  EXPECT_STREQ(to_string(CanLinkState::sleeping), "sleeping");
}

// --- The bit-rate check -----------------------------------------------------------------

TEST(CanNetlinkCheck, AMismatchNamesTheInterfaceBothRatesAndTheFix) {
  Link l = classical();
  l.bittiming = nominal_500k();
  const CanNetlinkResult r = parse(build(l).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  const std::string e = check_can_bitrate(r.info, 1.0e6, false, 0.0);
  EXPECT_TRUE(contains(e, "interface can0 runs at 500000 bit/s, the config (can.buses[].bitrate) says 1000000 bit/s"))
      << e;
  EXPECT_TRUE(contains(e, "ip link set can0 type can bitrate 1000000")) << e;
  EXPECT_TRUE(contains(e, "BitRate=1000000")) << e;
  EXPECT_TRUE(contains(e, "docs/can-interfaces.md")) << e;
  EXPECT_FALSE(contains(e, "fd on")) << e;
  EXPECT_EQ(check_can_bitrate(r.info, 500.0e3, false, 0.0), "");
}

TEST(CanNetlinkCheck, TheRateTheClockReachesCountsAsTheConfiguredOne) {
  CanInterfaceInfo i;
  i.name = "can1";
  i.link_type = ARPHRD_CAN;
  i.kind = "can";
  i.up = true;
  i.bitrate = 999'000;  // 0.1 % below 1 Mbit/s
  EXPECT_EQ(check_can_bitrate(i, 1.0e6, false, 0.0), "");
  i.bitrate = 980'000;  // 2 %
  EXPECT_TRUE(contains(check_can_bitrate(i, 1.0e6, false, 0.0), "runs at 980000 bit/s"));
}

TEST(CanNetlinkCheck, AControllerWithoutBitTimingIsRefused) {
  Link l = classical();
  l.bittiming.reset();
  l.up = false;
  l.state = CAN_STATE_STOPPED;
  const CanNetlinkResult r = parse(build(l).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.bitrate, std::nullopt);
  EXPECT_TRUE(contains(describe(r.info), "can0: down, can, bit rate not set, stopped")) << describe(r.info);
  const std::string e = check_can_bitrate(r.info, 1.0e6, false, 0.0);
  EXPECT_TRUE(contains(e, "interface can0 has no bit rate set, the config says 1000000 bit/s")) << e;
  EXPECT_TRUE(contains(e, "ip link set can0 type can bitrate 1000000")) << e;
}

TEST(CanNetlinkCheck, FdConfiguredOnAClassicalControllerIsRefused) {
  const CanNetlinkResult r = parse(build(classical()).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  const std::string e = check_can_bitrate(r.info, 1.0e6, true, 5.0e6);
  EXPECT_TRUE(contains(e, "interface can0 is not in CAN FD mode, the config says fd: true")) << e;
  EXPECT_TRUE(contains(e, "ip link set can0 type can bitrate 1000000 dbitrate 5000000 fd on")) << e;
  EXPECT_TRUE(contains(e, "DataBitRate=5000000, FDMode=yes")) << e;
}

TEST(CanNetlinkCheck, ADataBitRateMismatchNamesBothRates) {
  const CanNetlinkResult r = parse(build(fd_link()).bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  const std::string e = check_can_bitrate(r.info, 1.0e6, true, 2.0e6);
  EXPECT_TRUE(contains(e,
                       "interface can0 runs its data phase at 5000000 bit/s, the config "
                       "(can.buses[].data_bitrate) says 2000000 bit/s"))
      << e;
  EXPECT_TRUE(contains(e, "dbitrate 2000000 fd on")) << e;
}

// --- Replies cut short or wrong: an error each, never a read outside the buffer ------------

TEST(CanNetlinkMalformed, EveryPrefixOfAGoodReplyIsAnError) {
  for (const Link& l : {classical(), fd_link(), vcan()}) {
    const std::vector<std::uint8_t> good = build(l).bytes;
    ASSERT_TRUE(parse(good).ok());
    for (std::size_t n = 0; n < good.size(); ++n) {
      // Its own allocation of exactly n bytes: ASan sees a read one past it.
      const std::vector<std::uint8_t> cut(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n));
      const CanNetlinkResult r = parse(cut);
      EXPECT_FALSE(r.ok()) << "prefix of " << n << " bytes";
      EXPECT_FALSE(r.error.empty());
      EXPECT_EQ(r.info.name, "") << "no half-read interface on an error";
    }
  }
  EXPECT_EQ(parse({}).error, "rtnetlink reply is empty");
  EXPECT_TRUE(contains(parse(std::vector<std::uint8_t>(10, 0)).error, "fewer than a message header")) << "10 bytes";
}

// A reply of the link and an acknowledgement: a prefix ending between them is the link,
// whole; any other prefix an error.
TEST(CanNetlinkMalformed, PrefixesOfALinkAndAnAckAreErrorsOrTheWholeLink) {
  std::vector<std::uint8_t> reply = build(classical()).bytes;
  const std::size_t link_size = reply.size();
  NetlinkBuilder ack;
  const std::size_t m = ack.begin_message(NLMSG_ERROR);
  nlmsgerr e{};
  e.error = 0;
  ack.put(e);
  ack.end_message(m);
  reply.insert(reply.end(), ack.bytes.begin(), ack.bytes.end());
  const CanNetlinkResult whole = parse(reply);
  ASSERT_TRUE(whole.ok()) << whole.error;
  for (std::size_t n = 0; n <= reply.size(); ++n) {
    const std::vector<std::uint8_t> cut(reply.begin(), reply.begin() + static_cast<std::ptrdiff_t>(n));
    const CanNetlinkResult r = parse(cut);
    if (n == link_size || n == reply.size()) {
      ASSERT_TRUE(r.ok()) << n << ": " << r.error;
      EXPECT_EQ(describe(r.info), describe(whole.info));
    } else {
      EXPECT_FALSE(r.ok()) << "prefix of " << n << " bytes";
    }
  }
}

TEST(CanNetlinkMalformed, MessageLengthsShorterThanTheHeaderOrPastTheEnd) {
  std::vector<std::uint8_t> b = build(classical()).bytes;
  set_u32(b, 0, 8);
  EXPECT_TRUE(contains(parse(b).error, "rtnetlink message at byte 0 of length 8, shorter than its header"))
      << parse(b).error;
  set_u32(b, 0, static_cast<std::uint32_t>(b.size() + 4));
  EXPECT_TRUE(contains(parse(b).error, "cut short")) << parse(b).error;
  set_u32(b, 0, 0xFFFFFFFFu);
  EXPECT_TRUE(contains(parse(b).error, "cut short")) << parse(b).error;
  // A body shorter than its ifinfomsg.
  NetlinkBuilder s;
  const std::size_t m = s.begin_message(RTM_NEWLINK);
  s.put(std::uint64_t{0});
  s.end_message(m);
  EXPECT_TRUE(contains(parse(s.bytes).error, "fewer than its ifinfomsg (16)")) << parse(s.bytes).error;
}

TEST(CanNetlinkMalformed, AnAttributeRunningPastTheMessageIsAnError) {
  Built b = build(classical());
  set_u16(b.bytes, b.ifname, 0xFFFF);
  CanNetlinkResult r = parse(b.bytes);
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(contains(r.error, "attribute of length 65535 in RTM_NEWLINK at byte " + std::to_string(b.ifname) +
                                    " runs past the end of its container"))
      << r.error;
  b = build(classical());  // the last attribute, one byte too long
  const std::size_t last = b.linkinfo;
  std::uint16_t len;
  std::memcpy(&len, b.bytes.data() + last, sizeof len);
  set_u16(b.bytes, last, static_cast<std::uint16_t>(len + 1));
  r = parse(b.bytes);
  EXPECT_TRUE(contains(r.error, "runs past the end of its container")) << r.error;
}

TEST(CanNetlinkMalformed, NestedLengthsThatDisagreeWithTheirContainerAreErrors) {
  // IFLA_INFO_DATA longer than the IFLA_LINKINFO around it (which ends the message, so the
  // bytes it claims are inside the reply).
  Built b = build(classical());
  b.bytes.resize(b.bytes.size() + 64, 0);
  set_u32(b.bytes, 0, static_cast<std::uint32_t>(b.bytes.size()));
  std::uint16_t linkinfo_len;
  std::memcpy(&linkinfo_len, b.bytes.data() + b.linkinfo, sizeof linkinfo_len);
  const std::size_t room = b.linkinfo + linkinfo_len - b.info_data;
  set_u16(b.bytes, b.info_data, static_cast<std::uint16_t>(room + 4));
  CanNetlinkResult r = parse(b.bytes);
  EXPECT_EQ(r.error, "rtnetlink reply: attribute of length " + std::to_string(room + 4) + " in IFLA_LINKINFO at byte " +
                         std::to_string(b.info_data) + " runs past the end of its container (" + std::to_string(room) +
                         " bytes left)");
  // 8 bytes longer only: it then ends inside IFLA_INFO_XSTATS, whose zeros read as an
  // attribute of length 0.
  b = build(classical());
  std::uint16_t len;
  std::memcpy(&len, b.bytes.data() + b.info_data, sizeof len);
  set_u16(b.bytes, b.info_data, static_cast<std::uint16_t>(len + 8));
  r = parse(b.bytes);
  EXPECT_TRUE(contains(r.error, "attribute of length 0 in IFLA_LINKINFO")) << r.error;
  // IFLA_CAN_BITTIMING longer than IFLA_INFO_DATA.
  b = build(classical());
  set_u16(b.bytes, b.bittiming, 2000);
  r = parse(b.bytes);
  EXPECT_TRUE(contains(r.error, "in IFLA_INFO_DATA at byte " + std::to_string(b.bittiming) + " runs past")) << r.error;
  // IFLA_LINKINFO shortened to cut IFLA_INFO_DATA in the middle: its bytes are then the
  // link's next attributes, and the first of them is cut.
  b = build(classical());
  set_u16(b.bytes, b.linkinfo, static_cast<std::uint16_t>(b.bittiming + 6 - b.linkinfo));
  r = parse(b.bytes);
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(r.error.empty());
}

TEST(CanNetlinkMalformed, ZeroLengthAttributes) {
  // rta_len 0: shorter than its own header (and no endless loop on it).
  Built b = build(classical());
  set_u16(b.bytes, b.mtu, 0);
  CanNetlinkResult r = parse(b.bytes);
  EXPECT_TRUE(contains(r.error, "attribute of length 0 in RTM_NEWLINK at byte " + std::to_string(b.mtu) +
                                    ", shorter than its header (4)"))
      << r.error;
  // A fixed-size attribute with no payload: rta_len 4.
  NetlinkBuilder n;
  const std::size_t m = n.begin_message(RTM_NEWLINK);
  ifinfomsg ifi{};
  ifi.ifi_type = ARPHRD_CAN;
  n.put(ifi);
  n.attr_string(IFLA_IFNAME, "can0");
  const std::size_t mtu = n.attr(IFLA_MTU, nullptr, 0);
  n.end_message(m);
  r = parse(n.bytes);
  EXPECT_EQ(r.error, "rtnetlink reply: IFLA_MTU at byte " + std::to_string(mtu + 4) +
                         " has 0 bytes, fewer than the 4 it carries");
  // An empty bit timing inside IFLA_INFO_DATA.
  NetlinkBuilder c;
  const std::size_t cm = c.begin_message(RTM_NEWLINK);
  c.put(ifi);
  c.attr_string(IFLA_IFNAME, "can0");
  const std::size_t li = c.begin_nest(IFLA_LINKINFO);
  c.attr_string(IFLA_INFO_KIND, "can");
  const std::size_t d = c.begin_nest(IFLA_INFO_DATA);
  c.attr(IFLA_CAN_BITTIMING, nullptr, 0);
  c.end_nest(d);
  c.end_nest(li);
  c.end_message(cm);
  r = parse(c.bytes);
  EXPECT_TRUE(contains(r.error, "IFLA_CAN_BITTIMING at byte") && contains(r.error, "has 0 bytes, fewer than the 32"))
      << r.error;
  // An empty name: no interface named.
  NetlinkBuilder e;
  const std::size_t em = e.begin_message(RTM_NEWLINK);
  e.put(ifi);
  e.attr(IFLA_IFNAME, nullptr, 0);
  e.end_message(em);
  r = parse(e.bytes);
  EXPECT_TRUE(contains(r.error, "names no interface (no IFLA_IFNAME)")) << r.error;
  // An empty IFLA_INFO_DATA and an empty kind are no error: nothing in them.
  NetlinkBuilder k;
  const std::size_t km = k.begin_message(RTM_NEWLINK);
  k.put(ifi);
  k.attr_string(IFLA_IFNAME, "can0");
  const std::size_t kli = k.begin_nest(IFLA_LINKINFO);
  k.attr(IFLA_INFO_KIND, nullptr, 0);
  k.attr(IFLA_INFO_DATA, nullptr, 0);
  k.end_nest(kli);
  k.end_message(km);
  r = parse(k.bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.kind, "");
  EXPECT_EQ(r.info.bitrate, std::nullopt);
}

TEST(CanNetlinkMalformed, StringsWithoutTheirNulEndAtTheirAttribute) {
  NetlinkBuilder n;
  const std::size_t m = n.begin_message(RTM_NEWLINK);
  ifinfomsg ifi{};
  ifi.ifi_type = ARPHRD_CAN;
  n.put(ifi);
  const std::size_t name = n.attr(IFLA_IFNAME, "can07", 5);  // no NUL; rta_len 9, 3 bytes of padding
  n.attr(IFLA_MTU, std::uint32_t{16});
  n.end_message(m);
  // The padding is zero here: make it not so, the name must still end at rta_len.
  n.bytes[name + 4 + 5] = 'X';
  const CanNetlinkResult r = parse(n.bytes);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.name, "can07");
}

TEST(CanNetlinkMalformed, TheKernelsErrorsComeBackWithTheirErrno) {
  NetlinkBuilder n;
  const std::size_t m = n.begin_message(NLMSG_ERROR);
  nlmsgerr e{};
  e.error = -ENODEV;
  e.msg.nlmsg_type = RTM_GETLINK;
  n.put(e);
  n.end_message(m);
  CanNetlinkResult r = parse(n.bytes);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.err, ENODEV);
  EXPECT_EQ(r.error, "the kernel answered RTM_GETLINK with NLMSG_ERROR: No such device (ENODEV)");
  // Cut inside the error code.
  std::vector<std::uint8_t> cut(n.bytes.begin(), n.bytes.begin() + 18);
  set_u32(cut, 0, 18);
  r = parse(cut);
  EXPECT_TRUE(contains(r.error, "NLMSG_ERROR at byte 0 of 2 bytes has no error code")) << r.error;
  // INT_MIN is no errno to negate.
  set_u32(n.bytes, sizeof(nlmsghdr), 0x80000000u);
  r = parse(n.bytes);
  EXPECT_EQ(r.err, EPROTO);
  // An acknowledgement alone names no interface.
  set_u32(n.bytes, sizeof(nlmsghdr), 0);
  r = parse(n.bytes);
  EXPECT_EQ(r.error, "rtnetlink reply has no RTM_NEWLINK message");
}

TEST(CanNetlinkMalformed, TwoLinksForOneNameAreAnError) {
  std::vector<std::uint8_t> two = build(classical()).bytes;
  const std::vector<std::uint8_t> second = build(vcan()).bytes;
  two.insert(two.end(), second.begin(), second.end());
  EXPECT_TRUE(contains(parse(two).error, "a second RTM_NEWLINK")) << parse(two).error;
}

TEST(CanNetlinkMalformed, AReplyAtAnOddAddressIsReadAlike) {
  const std::vector<std::uint8_t> good = build(fd_link()).bytes;
  std::vector<std::uint8_t> shifted(good.size() + 1);
  std::memcpy(shifted.data() + 1, good.data(), good.size());
  const CanNetlinkResult r = parse_can_link_reply(std::span<const std::uint8_t>(shifted).subspan(1));
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.data_bitrate, 5'000'000U);
}

// Random bytes flipped in good replies, seeded: any outcome but a crash or a read outside the
// buffer (ASan, UBSan in the sanitizer phase); what parses is described and checked too.
TEST(CanNetlinkMalformed, RandomByteFlipsNeverCrash) {
  std::mt19937 rng(20240917);
  const std::vector<std::vector<std::uint8_t>> goods = {build(classical()).bytes, build(fd_link()).bytes,
                                                        build(vcan()).bytes};
  std::size_t ok = 0, errors = 0;
  for (int i = 0; i < 30000; ++i) {
    std::vector<std::uint8_t> b = goods[static_cast<std::size_t>(i) % goods.size()];
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) {
      const std::size_t at = rng() % b.size();
      // Half of the flips in the length fields' low bytes, where they do the most harm.
      b[at] =
          (rng() % 2 == 0) ? static_cast<std::uint8_t>(rng()) : static_cast<std::uint8_t>(b[at] ^ (1U << (rng() % 8)));
    }
    if (rng() % 8 == 0) b.resize(rng() % b.size());
    const CanNetlinkResult r = parse(b);
    if (r.ok()) {
      ++ok;
      EXPECT_FALSE(r.info.name.empty());
      EXPECT_FALSE(describe(r.info).empty());
      (void)check_can_bitrate(r.info, 1.0e6, (i & 1) != 0, 5.0e6);
    } else {
      ++errors;
      EXPECT_FALSE(r.error.empty());
    }
  }
  EXPECT_GT(ok, 1000U) << "flips in payloads leave a parsable reply";
  EXPECT_GT(errors, 1000U) << "flips in lengths do not";
}

// --- The kernel itself: no SocketCAN here, but rtnetlink and "lo" ------------------------

bool netlink_available() {
  const int fd = ::socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

TEST(CanNetlinkQuery, LoopbackIsReadAndIsNoCanInterface) {
  if (!netlink_available()) GTEST_SKIP() << "no NETLINK_ROUTE socket in this sandbox";
  const CanNetlinkResult r = query_can_interface("lo");
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.info.name, "lo");
  EXPECT_GT(r.info.index, 0);
  EXPECT_FALSE(r.info.is_can());
  EXPECT_EQ(r.info.link_type, ARPHRD_LOOPBACK);
  EXPECT_EQ(r.info.bitrate, std::nullopt);
  EXPECT_TRUE(r.info.mtu.has_value());
  EXPECT_EQ(describe(r.info).rfind("lo: ", 0), 0U) << describe(r.info);
  EXPECT_TRUE(contains(describe(r.info), "not a CAN interface (link type 772)")) << describe(r.info);
  EXPECT_TRUE(contains(check_can_bitrate(r.info, 1.0e6, false, 0.0), "interface lo is not a CAN interface"));
}

TEST(CanNetlinkQuery, AMissingInterfaceIsNamed) {
  if (!netlink_available()) GTEST_SKIP() << "no NETLINK_ROUTE socket in this sandbox";
  const CanNetlinkResult r = query_can_interface("pkmdnosuch0");
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.err, ENODEV);
  EXPECT_TRUE(contains(r.error, "interface pkmdnosuch0: no such interface")) << r.error;
  EXPECT_TRUE(contains(r.error, "ip link add dev pkmdnosuch0 type vcan")) << r.error;
}

TEST(CanNetlinkQuery, BadNamesAreRefusedBeforeAnySystemCall) {
  CanNetlinkResult r = query_can_interface("");
  EXPECT_EQ(r.err, EINVAL);
  EXPECT_TRUE(contains(r.error, "1 to 15 characters")) << r.error;
  r = query_can_interface("a_name_much_too_long_for_ifnamsiz");
  EXPECT_EQ(r.err, EINVAL);
  r = query_can_interface(std::string_view("can\0x", 5));
  EXPECT_EQ(r.err, EINVAL);
  EXPECT_TRUE(contains(r.error, "interface can\\x00x: ")) << r.error;
}

}  // namespace
}  // namespace pkmd::drivers
