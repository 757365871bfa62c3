// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/bus_config_yaml.hpp"

#include "pkmd/canopen/eds.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "temp_dir.hpp"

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
      eds: builtin:pkmd-emulated-drive-b.eds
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
  // No eds: the built-in family A, checked against the drive's layout like a named one.
  ASSERT_EQ(l.commissioning.size(), 2U);
  EXPECT_EQ(l.commissioning[0].eds, "builtin:pkmd-emulated-drive-b.eds");
  EXPECT_EQ(l.commissioning[0].eds_data.get(), &builtin_eds(BuiltinEds::emulated_b));
  EXPECT_EQ(l.commissioning[1].eds, "");
  EXPECT_EQ(l.commissioning[1].eds_data.get(), &builtin_eds(BuiltinEds::emulated_a));
}

// A drive without eds: is family A: a layout family A cannot take is refused, saying so.
TEST(BusConfigYaml, ADriveWithoutEdsIsCheckedAsFamilyA) {
  try {
    (void)parse(R"(can:
  buses:
    - {name: a, spec: loopback:a}
  drives:
    - {node_id: 1, bus: a, current_unit: per_mille}
)");
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "can.drives[0].eds") << e.what();
    EXPECT_NE(std::string(e.what()).find("0x6071:0 is not in pkmd-emulated-drive.eds (built in)"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("taken for the built-in family A"), std::string::npos) << e.what();
  }
  try {
    (void)parse(R"(can:
  buses:
    - {name: a, spec: loopback:a}
  drives:
    - {node_id: 1, bus: a, eds: "builtin:nothing.eds"}
)");
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "can.drives[0].eds") << e.what();
    EXPECT_NE(std::string(e.what()).find("no built-in EDS 'nothing.eds'"), std::string::npos) << e.what();
  }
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

// ---- Commissioning: the drive's EDS and its object writes, checked at load ----------------

namespace {

const std::string& emulated_eds_text() {
  static const std::string t = [] {
    std::ifstream f(PKMD_SOURCE_DIR "/config/eds/pkmd-emulated-drive.eds");
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  }();
  return t;
}

// Two drives on one bus (the default layout's pair), the first with `drive0` as extra keys.
std::string two_drives(const std::string& drive0) {
  return "can:\n  buses:\n    - {name: can0, spec: \"loopback:can0\"}\n  drives:\n"
         "    - node_id: 1\n      bus: can0\n" +
         drive0 + "    - node_id: 2\n      bus: can0\n";
}

}  // namespace

// The shipped EDS of the emulated drive describes what the default layout maps and what
// start-up writes: accepted; its path is taken relative to the config file; the writes come
// out in order with their values.
TEST(BusConfigYaml, AnEdsThatAllowsTheLayoutAndItsWritesIsAccepted) {
  test::TempDir dir;
  std::ofstream(dir.file("drive.eds")) << emulated_eds_text();
  const std::string text = two_drives(
      "      eds: drive.eds\n      commissioning:\n"
      "        - {index: 0x1017, value: 20}\n        - {index: 0x2071, subindex: 0, value: -100}\n");
  const YAML::Node root = YAML::Load(text);
  const BusLayout l = parse_buses(root["can"], dir.file("pkmd.yaml"));
  ASSERT_EQ(l.commissioning.size(), 2u);
  EXPECT_EQ(l.commissioning[0].eds, dir.file("drive.eds"));
  ASSERT_EQ(l.commissioning[0].writes.size(), 2u);
  EXPECT_EQ(l.commissioning[0].writes[0].index, 0x1017);
  EXPECT_EQ(l.commissioning[0].writes[0].value, 20);
  EXPECT_EQ(l.commissioning[0].writes[1].value, -100);
  EXPECT_TRUE(l.commissioning[1].eds.empty());
}

// A value may say its unit; it must be the one the EDS gives the object ("[Hz]").
TEST(BusConfigYaml, ACommissioningValuesUnitMustBeTheObjects) {
  const auto load = [](const std::string& item) {
    return parse_buses(
        YAML::Load(two_drives("      eds: builtin:pkmd-emulated-drive.eds\n      commissioning:\n        - " + item +
                              "\n"))["can"],
        "pkmd.yaml");
  };
  EXPECT_EQ(load("{index: 0x2010, value: 1500, unit: Hz}").commissioning[0].writes[0].value, 1500);
  EXPECT_EQ(load("{index: 0x2010, value: 1500}").commissioning[0].writes[0].value, 1500);
  for (const auto& [item, says] :
       {std::pair<const char*, const char*>{"{index: 0x2010, value: 1500, unit: kHz}", "'kHz', but 0x2010:0 is in Hz"},
        {"{index: 0x1019, value: 0, unit: ms}", "has no unit"}}) {
    try {
      (void)load(item);
      ADD_FAILURE() << "accepted: " << item;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), "can.drives[0].commissioning[0].unit") << e.what();
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  }
}

// What the config maps or writes, against what the EDS allows: each refusal names the key
// and the EDS's line.
TEST(BusConfigYaml, WhatTheEdsDoesNotAllowIsRefusedNamingKeyAndEdsLine) {
  test::TempDir dir;
  int files = 0;
  const auto eds_with = [&](const std::string& from, const std::string& to) {
    std::string t = emulated_eds_text();
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    std::string edited = at == std::string::npos ? t : t.substr(0, at);
    if (at != std::string::npos) edited.append(to).append(t, at + from.size(), std::string::npos);
    std::string name = "d";
    name.append(std::to_string(++files)).append(".eds");
    const std::string path = dir.file(name);
    std::ofstream(path) << edited;
    return path;
  };
  struct Case {
    std::string eds_from, eds_to, drive, key, says;
  };
  const std::vector<Case> cases{
      // The position TPDO maps an object the drive cannot put into a PDO.
      {"[6064]\nParameterName=Position actual value [counts]\nObjectType=0x7\nDataType=0x0004\nAccessType=ro\n"
       "DefaultValue=0\nPDOMapping=1",
       "[6064]\nParameterName=Position actual value [counts]\nObjectType=0x7\nDataType=0x0004\nAccessType=ro\n"
       "DefaultValue=0\nPDOMapping=0",
       "", "can.drives[0].eds", "0x6064:0 Position actual value [counts] is not PDO-mappable"},
      // The current object has another size than mapped.
      {"[2071]\nParameterName=Target current [mA]\nObjectType=0x7\nDataType=0x0003",
       "[2071]\nParameterName=Target current [mA]\nObjectType=0x7\nDataType=0x0004", "", "can.drives[0].eds",
       "INTEGER32 (32 bits), mapped as 16 bits"},
      // The mode of operation is read-only in this drive.
      {"[6060]\nParameterName=Modes of operation\nObjectType=0x7\nDataType=0x0002\nAccessType=rw",
       "[6060]\nParameterName=Modes of operation\nObjectType=0x7\nDataType=0x0002\nAccessType=ro", "",
       "can.drives[0].eds", "the mode of operation, but 0x6060:0 Modes of operation cannot be written"},
      // A write to an object the drive does not have, one it cannot write, a value out of range
      // for the type, and one outside the EDS's limits.
      {"", "", "      commissioning:\n        - {index: 0x6072, value: 1000}\n", "can.drives[0].commissioning[0].index",
       "0x6072:0 is not in"},
      {"", "", "      commissioning:\n        - {index: 0x6075, value: 1000}\n", "can.drives[0].commissioning[0].index",
       "cannot be written: AccessType=ro"},
      {"", "", "      commissioning:\n        - {index: 0x1017, value: 70000}\n",
       "can.drives[0].commissioning[0].value", ""},
      {"[2071]\nParameterName=Target current [mA]\nObjectType=0x7\nDataType=0x0003\nAccessType=rww\nDefaultValue=0\n"
       "LowLimit=-32767\nHighLimit=32767",
       "[2071]\nParameterName=Target current [mA]\nObjectType=0x7\nDataType=0x0003\nAccessType=rww\nDefaultValue=0\n"
       "LowLimit=-25000\nHighLimit=25000",
       "      commissioning:\n        - {index: 0x2071, value: 30000}\n", "can.drives[0].commissioning[0].value",
       "outside 0x2071:0's limits -25000..25000"},
  };
  for (const Case& c : cases) {
    const std::string eds = c.eds_from.empty() ? eds_with("[FileInfo]", "[FileInfo]") : eds_with(c.eds_from, c.eds_to);
    const std::string text = two_drives("      eds: " + eds + "\n" + c.drive);
    try {
      (void)parse_buses(YAML::Load(text)["can"], dir.file("pkmd.yaml"));
      ADD_FAILURE() << "accepted: " << c.says;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), c.key) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.says), std::string::npos) << e.what();
      if (!c.eds_from.empty() && c.key == "can.drives[0].eds") {
        EXPECT_NE(std::string(e.what()).find(" line "), std::string::npos) << "names the EDS line: " << e.what();
      }
      EXPECT_GT(e.line(), 0) << e.what();
    }
  }
}

// The EDS file itself: missing, a FIFO (never opened blocking), or broken: refused at the
// eds: key, with the EDS's own file and line. A commissioning list needs an EDS to be checked.
TEST(BusConfigYaml, AnEdsThatCannotBeReadIsRefusedAtItsKey) {
  test::TempDir dir;
  ASSERT_EQ(::mkfifo(dir.file("fifo.eds").c_str(), 0600), 0);
  std::string broken = emulated_eds_text();
  broken.replace(broken.find("DataType=0x0006\nAccessType=rw\n"), 29, "DataType=0x0006\nAccessType=xx\n");
  std::ofstream(dir.file("broken.eds")) << broken;
  for (const auto& [eds, says] : std::vector<std::pair<std::string, std::string>>{
           {"missing.eds", "cannot open it"}, {"fifo.eds", "not a regular file"}, {"broken.eds", "broken.eds:"}}) {
    try {
      (void)parse_buses(YAML::Load(two_drives("      eds: " + eds + "\n"))["can"], dir.file("pkmd.yaml"));
      ADD_FAILURE() << eds << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), "can.drives[0].eds") << e.what();
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  }
  try {
    (void)parse_buses(YAML::Load(two_drives("      commissioning:\n        - {index: 0x1017, value: 20}\n"))["can"],
                      dir.file("pkmd.yaml"));
    ADD_FAILURE() << "commissioning without an eds accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "can.drives[0].commissioning") << e.what();
  }
}

}  // namespace pkmd::canopen
