#include "pkmd/canopen/bus_config_yaml.hpp"

#include <gtest/gtest.h>

#include "pkmd/canopen/bus_budget.hpp"
#include "pkmd/canopen/objects.hpp"
#include "pkmd/model/config_error.hpp"

namespace pkmd::canopen {
namespace {

BusLayout parse(const std::string& text) {
  const YAML::Node root = YAML::Load(text);
  return parse_buses(root["can"], "test.yaml");
}

ConfigError parse_error(const std::string& text) {
  try {
    parse(text);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no ConfigError for:\n" << text;
  return ConfigError("", 0, "", "");
}

const char* kThreeBuses = R"(can:
  buses:
    - name: can0
      spec: loopback:can0
    - name: can1
      spec: socketcan:vcan1
    - name: can2
      spec: loopback:can2
      bitrate: 500000
      load_limit: 0.9
)";

TEST(BusConfigYaml, ThreeBusesGiveTheDefaultDrives) {
  const BusLayout l = parse(kThreeBuses);
  ASSERT_EQ(l.buses.size(), 3U);
  EXPECT_EQ(l.buses[0].spec, "loopback:can0");
  EXPECT_EQ(l.buses[1].spec, "socketcan:vcan1");
  EXPECT_DOUBLE_EQ(l.buses[2].bitrate, 500000.0);
  EXPECT_DOUBLE_EQ(l.buses[2].load_limit, 0.9);
  ASSERT_EQ(l.drives.size(), 6U);
  EXPECT_EQ(l.drives[5].node_id, 6);
  EXPECT_EQ(l.drives[5].bus, 2U);
  // 500 kbit/s: 250 bit times a cycle, the 340 of the default layout do not fit.
  EXPECT_FALSE(compute_budget(l, 2000.0).buses[2].within_limit);
}

TEST(BusConfigYaml, ExplicitDrivesAndMappings) {
  const BusLayout l = parse(R"(can:
  buses:
    - name: a
      spec: loopback:a
      fd: true
      data_bitrate: 5000000
  drives:
    - node_id: 10
      bus: a
      current_unit: per_mille
      rated_current: 8.0
      identity: {vendor_id: 0x9A, product_code: 0x1234}
      tpdo: {cob_id: 0x190, mapping: [{index: 0x6064, bits: 32}, {index: 0x6041, bits: 16}]}
    - node_id: 11
      bus: a
      heartbeat_period_ms: 10
      heartbeat_timeout_ms: 35
)");
  ASSERT_EQ(l.drives.size(), 2U);
  const DriveConfig& a = l.drives[0];
  EXPECT_EQ(a.current_unit, CurrentUnit::per_mille_rated);
  EXPECT_EQ(a.current_object, object::kTargetTorque);
  EXPECT_DOUBLE_EQ(a.rated_current, 8.0);
  EXPECT_EQ(a.identity.vendor_id, 0x9AU);
  EXPECT_EQ(a.tpdo.cob_id, 0x190U);
  EXPECT_EQ(a.tpdo.length_bytes(), 6);
  // Two drives on the bus: the shared RPDO on 0x200 + the first node, halves by dummy mapping.
  EXPECT_EQ(a.rpdo.cob_id, 0x20AU);
  EXPECT_EQ(find_slot(a.rpdo, object::kTargetTorque, 0).offset, 0);
  const DriveConfig& b = l.drives[1];
  EXPECT_EQ(b.rpdo.cob_id, 0x20AU);
  EXPECT_EQ(find_slot(b.rpdo, object::kTargetCurrent, 0).offset, 2);
  EXPECT_EQ(b.heartbeat_period_ms, 10);
  EXPECT_TRUE(l.buses[0].fd);
}

TEST(BusConfigYaml, DummyEntriesAndOwnRpdos) {
  const BusLayout l = parse(R"(can:
  buses:
    - name: solo
      spec: loopback:solo
  drives:
    - node_id: 1
      bus: solo
      rpdo: {cob_id: 0x201, mapping: [{dummy: 16}, {index: 0x2071, bits: 16}]}
)");
  EXPECT_TRUE(l.drives[0].rpdo.entries[0].is_dummy());
  EXPECT_EQ(find_slot(l.drives[0].rpdo, object::kTargetCurrent, 0).offset, 2);
}

TEST(BusConfigYaml, ErrorsNameFileLineAndKey) {
  ConfigError e = parse_error(R"(can:
  buses:
    - name: can0
      spec: loopback:can0
      bitrate: 2000000
)");
  EXPECT_EQ(e.file(), "test.yaml");
  EXPECT_EQ(e.line(), 5);
  EXPECT_EQ(e.key(), "can.buses[0].bitrate");

  e = parse_error(R"(can:
  buses:
    - name: can0
      spec: loopback:can0
      bitrat: 1000000
    - name: can1
      spec: loopback:can1
    - name: can2
      spec: loopback:can2
)");
  EXPECT_EQ(e.key(), "can.buses[0].bitrat");
  EXPECT_NE(e.detail().find("unknown key"), std::string::npos) << e.what();

  e = parse_error(R"(can:
  buses:
    - name: only
      spec: loopback:only
)");
  EXPECT_EQ(e.key(), "can.drives");
  EXPECT_NE(e.detail().find("exactly three buses"), std::string::npos);

  e = parse_error(R"(can:
  buses:
    - name: x
      spec: loopback:x
  drives:
    - node_id: 1
      bus: y
)");
  EXPECT_EQ(e.key(), "can.drives[0].bus");
  EXPECT_EQ(e.line(), 7);

  e = parse_error(R"(can:
  buses:
    - name: x
      spec: loopback:x
  drives:
    - node_id: 1
      bus: x
    - node_id: 1
      bus: x
)");
  EXPECT_EQ(e.key(), "can.drives");
  EXPECT_NE(e.detail().find("node id used by"), std::string::npos) << e.what();

  e = parse_error(R"(can:
  buses:
    - name: x
      spec: loopback:x
  drives:
    - node_id: 1
      bus: x
      tpdo: {cob_id: 0x181, mapping: [{index: 0x6064, bits: 12}]}
)");
  EXPECT_EQ(e.key(), "can.drives[0].tpdo.mapping[0].bits");

  e = parse_error(R"(can:
  buses:
    - name: x
      spec: loopback:x
  drives:
    - node_id: 1
      bus: x
      current_unit: amps
)");
  EXPECT_EQ(e.key(), "can.drives[0].current_unit");
}

// A bus without a spec used to run on the in-process emulated drives, and a spec no transport
// opens (tcp:, a 16-character interface) passed the load and failed only at start (exit 4).
TEST(BusConfigYaml, ASpecIsRequiredAndMustNameATransportThatExists) {
  ConfigError e = parse_error(R"(can:
  buses:
    - name: can0
      bitrate: 1000000
    - name: can1
      spec: loopback:can1
    - name: can2
      spec: loopback:can2
)");
  EXPECT_EQ(e.key(), "can.buses[0].spec");
  EXPECT_EQ(e.line(), 3);
  EXPECT_NE(e.detail().find("missing"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("loopback:NAME"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("socketcan:IFNAME"), std::string::npos) << e.what();

  const auto with_spec = [](const std::string& spec) {
    return "can:\n  buses:\n    - name: can0\n      spec: loopback:can0\n    - name: can1\n      spec: \"" + spec +
           "\"\n    - name: can2\n      spec: loopback:can2\n";
  };
  const struct {
    const char* spec;
    const char* says;
  } bad[] = {{"tcp:1.2.3.4", "unknown bus kind \"tcp\""}, {"socketcan:abcdefghijklmnop", "longer than 15 characters"},
             {"socketcan:", "missing interface name"},    {"socketcan:can 1", "may not contain spaces"},
             {"loopback:", "empty loopback bus name"},    {"", "empty"}};
  for (const auto& b : bad) {
    SCOPED_TRACE(b.spec);
    e = parse_error(with_spec(b.spec));
    EXPECT_EQ(e.key(), "can.buses[1].spec");
    EXPECT_EQ(e.line(), 6);
    EXPECT_NE(e.detail().find(b.says), std::string::npos) << e.what();
  }
  EXPECT_EQ(parse(with_spec("socketcan:abcdefghijklmno")).buses[1].spec, "socketcan:abcdefghijklmno");  // 15
  EXPECT_EQ(parse(with_spec("loopback")).buses[1].spec, "loopback");
}

}  // namespace
}  // namespace pkmd::canopen
