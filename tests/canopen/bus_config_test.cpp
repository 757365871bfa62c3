// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/bus_config.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "pkmd/canopen/objects.hpp"

namespace pkmd::canopen {
namespace {

TEST(BusConfig, DefaultLayoutIsTheArchitectureNotesOne) {
  const BusLayout l = default_bus_layout();
  ASSERT_EQ(l.buses.size(), 3U);
  ASSERT_EQ(l.drives.size(), 6U);
  EXPECT_EQ(validate_layout(l), "");
  for (std::size_t j = 0; j < 6; ++j) {
    const DriveConfig& d = l.drives[j];
    EXPECT_EQ(d.node_id, j + 1);
    EXPECT_EQ(d.bus, j / 2);
    EXPECT_EQ(d.tpdo.cob_id, 0x180U + d.node_id);
    EXPECT_EQ(d.tpdo.length_bytes(), 4);
    EXPECT_EQ(d.status_tpdo.cob_id, 0x280U + d.node_id);
    EXPECT_EQ(d.control_rpdo.cob_id, 0x300U + d.node_id);
    EXPECT_EQ(d.rpdo.cob_id, 0x200U + 2 * (j / 2) + 1);  // one RPDO per bus
    EXPECT_EQ(d.rpdo.length_bytes(), 4);
    EXPECT_EQ(d.current_unit, CurrentUnit::milliamp);
    EXPECT_EQ(find_slot(d.rpdo, object::kTargetCurrent, 0).offset, 2 * (j % 2));
  }
  EXPECT_EQ(l.buses[1].name, "can1");
  EXPECT_EQ(l.buses[1].spec, "loopback:can1");
  EXPECT_DOUBLE_EQ(l.buses[0].bitrate, 1e6);
  EXPECT_DOUBLE_EQ(l.buses[0].load_limit, 0.70);
  EXPECT_EQ(l.drives_on(2), 2U);
}

TEST(BusConfig, CurrentConversion) {
  DriveConfig ma;
  EXPECT_EQ(current_to_raw(ma, 1.2345), 1235);  // mA, rounded
  EXPECT_EQ(current_to_raw(ma, -25.0), -25000);
  bool sat = false;
  EXPECT_EQ(current_to_raw(ma, 40.0, &sat), 32767);
  EXPECT_TRUE(sat);
  EXPECT_EQ(current_to_raw(ma, -40.0, &sat), -32768);
  EXPECT_TRUE(sat);
  EXPECT_EQ(current_to_raw(ma, std::nan(""), &sat), 0);
  EXPECT_TRUE(sat);
  EXPECT_DOUBLE_EQ(raw_to_current(ma, -1500), -1.5);
  DriveConfig pm;
  pm.current_unit = CurrentUnit::per_mille_rated;
  pm.rated_current = 8.0;
  EXPECT_EQ(current_to_raw(pm, 4.0), 500);  // half the rated current
  EXPECT_DOUBLE_EQ(raw_to_current(pm, 250), 2.0);
}

TEST(BusConfig, ValidationFindsInconsistencies) {
  auto broken = [](auto edit) {
    BusLayout l = default_bus_layout();
    edit(l);
    return validate_layout(l);
  };
  EXPECT_NE(broken([](BusLayout& l) { l.drives[1].node_id = 1; }).find("node id used by"), std::string::npos);
  EXPECT_NE(broken([](BusLayout& l) { l.drives[1].bus = 7; }).find("out of range"), std::string::npos);
  EXPECT_NE(broken([](BusLayout& l) { l.buses[2].name = "can0"; }).find("name used twice"), std::string::npos);
  EXPECT_NE(broken([](BusLayout& l) { l.buses[0].bitrate = 2e6; }).find("bitrate"), std::string::npos);
  EXPECT_NE(broken([](BusLayout& l) { l.buses[0].data_bitrate = 5e6; }).find("fd is false"), std::string::npos);
  EXPECT_NE(broken([](BusLayout& l) { l.buses[0].load_limit = 1.5; }).find("load_limit"), std::string::npos);
  // Both drives writing the same bytes of the shared RPDO.
  EXPECT_NE(broken([](BusLayout& l) { l.drives[1].rpdo = l.drives[0].rpdo; }).find("both write byte 0"),
            std::string::npos);
  // A TPDO on a heartbeat identifier.
  EXPECT_NE(broken([](BusLayout& l) { l.drives[0].tpdo.cob_id = 0x701; }).find("reserved"), std::string::npos);
  // Two kinds of PDO on one identifier.
  EXPECT_NE(broken([](BusLayout& l) { l.drives[0].status_tpdo.cob_id = l.drives[1].tpdo.cob_id; }).find("share COB-ID"),
            std::string::npos);
  // Position must be mapped.
  EXPECT_NE(broken([](BusLayout& l) {
              l.drives[0].tpdo = make_pdo(0x181, {PdoEntry::object(0x6041, 0, 16)});
            }).find("0x6064"),
            std::string::npos);
  EXPECT_NE(broken([](BusLayout& l) { l.drives[0].heartbeat_timeout_ms = 10; }).find("heartbeat"), std::string::npos);
  EXPECT_NE(broken([](BusLayout& l) {
              l.drives[0].current_object = object::kTargetTorque;
              l.drives[0].rpdo.entries[0].index = object::kTargetTorque;
            }).find("per mille"),
            std::string::npos);
  EXPECT_EQ(validate_layout(BusLayout{}), "no bus configured");
}

// A layout built in code is held to the transports that exist too.
TEST(BusConfig, ValidationRefusesASpecNoTransportOpens) {
  for (const char* spec : {"tcp:1.2.3.4", "socketcan:abcdefghijklmnop", "can0"}) {
    SCOPED_TRACE(spec);
    BusLayout l = default_bus_layout();
    l.buses[1].spec = spec;
    const std::string why = validate_layout(l);
    EXPECT_NE(why.find("bus 1 'can1': bus spec \"" + std::string(spec) + "\""), std::string::npos) << why;
  }
  EXPECT_EQ(parse_bus_spec("socketcan:vcan0").spec.name, "vcan0");
  EXPECT_EQ(parse_bus_spec("socketcan:vcan0").spec.kind, BusKind::socket_can);
}

TEST(BusConfig, PerMilleOnTargetTorqueIsValid) {
  BusLayout l = default_bus_layout();
  for (DriveConfig& d : l.drives) {
    d.current_unit = CurrentUnit::per_mille_rated;
    d.current_object = object::kTargetTorque;
    for (std::size_t i = 0; i < d.rpdo.count; ++i) {
      if (!d.rpdo.entries[i].is_dummy()) d.rpdo.entries[i].index = object::kTargetTorque;
    }
  }
  EXPECT_EQ(validate_layout(l), "");
}

}  // namespace
}  // namespace pkmd::canopen
