// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/transport_factory.hpp"

#include <gtest/gtest.h>

namespace pkmd::drivers {
namespace {

TEST(TransportFactory, ParsesTheThreeForms) {
  BusSpecParse p = parse_bus_spec("loopback");
  ASSERT_TRUE(p.ok);
  EXPECT_EQ(p.spec.kind, BusKind::loopback);
  EXPECT_EQ(p.spec.name, "default");
  p = parse_bus_spec("loopback:can1");
  ASSERT_TRUE(p.ok);
  EXPECT_EQ(p.spec.name, "can1");
  p = parse_bus_spec("socketcan:vcan0");
  ASSERT_TRUE(p.ok);
  EXPECT_EQ(p.spec.kind, BusKind::socket_can);
  EXPECT_EQ(p.spec.name, "vcan0");
}

TEST(TransportFactory, ClearErrors) {
  EXPECT_EQ(parse_bus_spec("").error,
            R"(bus spec "": empty; expected "loopback", "loopback:NAME" or "socketcan:IFNAME")");
  EXPECT_EQ(
      parse_bus_spec("pcan:0").error,
      R"(bus spec "pcan:0": unknown bus kind "pcan"; expected "loopback", "loopback:NAME" or "socketcan:IFNAME")");
  EXPECT_EQ(parse_bus_spec("socketcan").error,
            R"(bus spec "socketcan": missing interface name, e.g. "socketcan:can0")");
  EXPECT_EQ(parse_bus_spec("socketcan:").error,
            R"(bus spec "socketcan:": missing interface name, e.g. "socketcan:can0")");
  EXPECT_NE(parse_bus_spec("socketcan:abcdefghijklmnop").error.find("longer than 15"), std::string::npos);
  EXPECT_NE(parse_bus_spec("socketcan:can 0").error.find("may not contain"), std::string::npos);
  EXPECT_NE(parse_bus_spec("loopback:").error.find("empty loopback bus name"), std::string::npos);
  EXPECT_NE(parse_bus_spec("loopback:a:b").error.find("may not contain"), std::string::npos);
}

TEST(TransportFactory, SameLoopbackNameIsTheSameBus) {
  LoopbackRegistry reg;
  OpenedTransport a = open_transport("loopback:x", {}, reg);
  OpenedTransport b = open_transport("loopback:x", {}, reg);
  OpenedTransport c = open_transport("loopback:y", {}, reg);
  ASSERT_TRUE(a.transport && b.transport && c.transport);
  EXPECT_EQ(reg.size(), 2U);
  EXPECT_STREQ(a.transport->kind(), "loopback");
  ASSERT_EQ(a.transport->send(drivers::make_frame(0x123, {1})), IoResult::ok);
  Frame f;
  EXPECT_EQ(b.transport->receive(f), IoResult::ok);
  EXPECT_EQ(f.id, 0x123U);
  EXPECT_EQ(c.transport->receive(f), IoResult::would_block);  // another bus
}

// `rx` receives only 0x181: of a classical 0x182 and a 12-byte FD 0x181 sent by `tx`, exactly
// the FD frame arrives, whole.
void expect_fd_frame_through_filter(Transport& tx, Transport& rx) {
  Frame fd = drivers::make_frame(0x181, {});
  fd.flags = drivers::frame_flags::kFd;
  fd.len = 12;
  ASSERT_EQ(tx.send(drivers::make_frame(0x182, {1})), IoResult::ok);
  ASSERT_EQ(tx.send(fd), IoResult::ok);
  Frame f;
  ASSERT_EQ(rx.receive(f), IoResult::ok);
  EXPECT_EQ(f.id, 0x181U);
  EXPECT_EQ(f.len, 12);
  EXPECT_EQ(rx.receive(f), IoResult::would_block);
}

TEST(TransportFactory, FiltersAndFdAreApplied) {
  LoopbackRegistry reg;
  TransportOptions o;
  o.fd = true;
  o.filters = {{0x181, 0x7FF}};
  OpenedTransport rx = open_transport("loopback:fd", o, reg);
  OpenedTransport tx = open_transport("loopback:fd", {}, reg);
  ASSERT_TRUE(rx.transport && tx.transport);
  EXPECT_TRUE(tx.transport->fd_enabled());  // the bus was created with FD
  expect_fd_frame_through_filter(*tx.transport, *rx.transport);
}

TEST(TransportFactory, FullLoopbackBusAndSocketCanFailuresAreReported) {
  LoopbackRegistry reg;
  TransportOptions o;
  o.loopback.max_endpoints = 1;
  OpenedTransport a = open_transport("loopback", o, reg);
  ASSERT_TRUE(a.transport);
  OpenedTransport b = open_transport("loopback", o, reg);
  EXPECT_FALSE(b.transport);
  EXPECT_EQ(b.error, "loopback bus 'default': all 1 endpoints are in use");
  OpenedTransport s = open_transport("socketcan:nosuchcan7", {}, reg);
  EXPECT_FALSE(s.transport);  // no kernel CAN here, or no such interface elsewhere
  EXPECT_NE(s.error.find("bus spec \"socketcan:nosuchcan7\": "), std::string::npos) << s.error;
  EXPECT_NE(s.socketcan_error, SocketCanErrorKind::none);
  OpenedTransport bad = open_transport("can0", {}, reg);
  EXPECT_NE(bad.error.find("unknown bus kind"), std::string::npos);
}

// The configured-bus opening pkmd and pkm-plant share: FD from the bus config, the filters,
// and errors that name the bus.
struct ConfiguredBuses {
  struct Bus {
    std::string name, spec;
    bool fd = false;
  };
  std::vector<Bus> buses;
};
ConfiguredBuses two_buses() {
  ConfiguredBuses l;
  l.buses.resize(2);
  l.buses[0].name = "left";
  l.buses[0].spec = "loopback:left";
  l.buses[1].name = "right";
  l.buses[1].spec = "loopback:right";
  l.buses[1].fd = true;
  return l;
}

TEST(TransportFactory, ConfiguredBusGetsItsFdAndTheFilters) {
  const ConfiguredBuses l = two_buses();
  LoopbackRegistry reg;
  OpenedTransport rx = open_configured_bus(l.buses[1].name, l.buses[1].spec, l.buses[1].fd, {{0x181, 0x7FF}}, reg);
  OpenedTransport tx = open_configured_bus(l.buses[1].name, l.buses[1].spec, l.buses[1].fd, {}, reg);
  OpenedTransport classic = open_configured_bus(l.buses[0].name, l.buses[0].spec, l.buses[0].fd, {}, reg);
  ASSERT_TRUE(rx.transport && tx.transport && classic.transport) << rx.error << tx.error << classic.error;
  EXPECT_TRUE(rx.transport->fd_enabled());
  EXPECT_FALSE(classic.transport->fd_enabled());
  ASSERT_NE(reg.find("right"), nullptr);  // the spec's bus, not the config's index
  EXPECT_EQ(reg.size(), 2U);
  expect_fd_frame_through_filter(*tx.transport, *rx.transport);
}

TEST(TransportFactory, ConfiguredFdBusWithoutFdIsRefusedNamingTheBus) {
  const ConfiguredBuses l = two_buses();
  LoopbackRegistry reg;
  reg.bus("right", LoopbackOptions{});  // already there, created without FD
  OpenedTransport o = open_configured_bus(l.buses[1].name, l.buses[1].spec, l.buses[1].fd, {}, reg);
  EXPECT_FALSE(o.transport);
  EXPECT_EQ(
      o.error.rfind("bus 'right' (loopback:right): configured fd: true, but the interface does not carry CAN FD", 0),
      0U)
      << o.error;
}

TEST(TransportFactory, ConfiguredBusErrorsNameTheBus) {
  ConfiguredBuses l = two_buses();
  l.buses[0].spec = "pcan:0";
  LoopbackRegistry reg;
  OpenedTransport o = open_configured_bus(l.buses[0].name, l.buses[0].spec, l.buses[0].fd, {}, reg);
  EXPECT_FALSE(o.transport);
  EXPECT_EQ(o.error.rfind("bus 'left' (pcan:0): bus spec \"pcan:0\": unknown bus kind", 0), 0U) << o.error;
}

}  // namespace
}  // namespace pkmd::drivers
