// SPDX-License-Identifier: Apache-2.0
// EDS parsing (CiA 306): a good file read entry by entry, and each class of bad file refused
// with its file and the line at fault; hostile files (long lines, NUL bytes, FIFOs,
// directories, huge files) refused without reading them whole.
#include "pkmd/canopen/eds.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "temp_dir.hpp"

using namespace pkmd::canopen;

namespace {

// A small drive: the mandatory objects, a PDO mapping array, a target current in mA.
const std::string kGood = R"([FileInfo]
FileName=test-drive.eds
; a comment line
[DeviceInfo]
VendorName=Test Drives
ProductName=TD-1
VendorNumber=0x00000ABC
ProductNumber=17
RevisionNumber=0x00010002

[MandatoryObjects]
SupportedObjects=3
1=0x1000
2=0x1001
3=0x1018

[OptionalObjects]
SupportedObjects=2
1=0x1600
2=0x1800

[ManufacturerObjects]
SupportedObjects=1
1=0x2010

[1000]
ParameterName=Device type
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=0x00020192
PDOMapping=0

[1001]
ParameterName=Error register
ObjectType=0x7
DataType=0x0005
AccessType=ro
PDOMapping=1

[1018]
ParameterName=Identity
ObjectType=0x9
SubNumber=2

[1018sub0]
ParameterName=Highest sub-index
DataType=0x0005
AccessType=const
DefaultValue=1

[1018sub1]
ParameterName=Vendor-ID
DataType=0x0007
AccessType=ro
DefaultValue=0x00000ABC

[1600]
ParameterName=RPDO1 mapping
ObjectType=0x8
SubNumber=3

[1600sub0]
ParameterName=Number of entries
DataType=0x0005
AccessType=rw
DefaultValue=2
LowLimit=0
HighLimit=8

[1600sub1]
ParameterName=Entry 1
DataType=0x0007
AccessType=rw
DefaultValue=0x60400010

[1600Sub2]
ParameterName=Entry 2
DataType=0x0007
AccessType=rw
DefaultValue=0x20100010

[1800]
ParameterName=TPDO1 communication
ObjectType=0x9
SubNumber=2

[1800sub0]
ParameterName=Highest sub-index
DataType=0x0005
AccessType=const
DefaultValue=1

[1800sub1]
ParameterName=COB-ID
DataType=0x0007
AccessType=rw
DefaultValue=$NODEID+0x180

[2010]
ParameterName=Target current
ObjectType=0x7
DataType=0x0003
AccessType=rww
DefaultValue=-0
LowLimit=-25000
HighLimit=25000
PDOMapping=1
)";

// The good file with `from` replaced by `to`; the 1-based line where `from` started.
std::string edited(const std::string& from, const std::string& to, int* line = nullptr) {
  std::string t = kGood;
  const auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at == std::string::npos) return t;
  if (line) *line = 1 + static_cast<int>(std::count(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
  return t.replace(at, from.size(), to);
}

// The error of parsing `text`, which must be refused.
EdsError refused(const std::string& text) {
  try {
    (void)parse_eds(text, "drive.eds");
  } catch (const EdsError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted";
  return EdsError("", -1, "accepted");
}

}  // namespace

TEST(Eds, AGoodFileGivesEveryEntryWithItsTypeAccessMappingAndDefault) {
  const Eds eds = parse_eds(kGood, "drive.eds");
  EXPECT_EQ(eds.vendor_name, "Test Drives");
  EXPECT_EQ(eds.product_name, "TD-1");
  EXPECT_EQ(eds.vendor_number, 0xABCu);
  EXPECT_EQ(eds.product_number, 17u);
  EXPECT_EQ(eds.revision_number, 0x00010002u);
  EXPECT_EQ(eds.entries.size(), 10u);  // 1000, 1001, 1018 x2, 1600 x3, 1800 x2, 2010

  const EdsEntry* dt = eds.find(0x1000, 0);
  ASSERT_NE(dt, nullptr);
  EXPECT_EQ(dt->type->code, 0x0007);
  EXPECT_EQ(dt->access, EdsAccess::ro);
  EXPECT_FALSE(writable(dt->access));
  ASSERT_TRUE(dt->default_value);
  EXPECT_EQ(dt->default_value->for_node(1), 0x00020192);

  const EdsEntry* map2 = eds.find(0x1600, 2);  // [1600Sub2]: sub-index sections in any case
  ASSERT_NE(map2, nullptr);
  EXPECT_EQ(map2->default_value->for_node(1), 0x20100010);
  EXPECT_TRUE(writable(map2->access));

  const EdsEntry* cob = eds.find(0x1800, 1);
  ASSERT_NE(cob, nullptr);
  EXPECT_EQ(cob->default_value->kind, EdsValue::Kind::node_relative);
  EXPECT_EQ(cob->default_value->for_node(5), 0x185);

  const EdsEntry* current = eds.find(0x2010, 0);
  ASSERT_NE(current, nullptr);
  EXPECT_TRUE(current->pdo_mappable);
  EXPECT_EQ(current->type->bits, 16);
  EXPECT_TRUE(current->type->is_signed);
  EXPECT_EQ(current->access, EdsAccess::rww);
  EXPECT_EQ(current->low_limit->for_node(1), -25000);
  EXPECT_EQ(current->line,
            1 + static_cast<int>(std::count(kGood.begin(),
                                            kGood.begin() + static_cast<std::ptrdiff_t>(kGood.find("[2010]")), '\n')));

  EXPECT_EQ(eds.find(0x2010, 1), nullptr);
  EXPECT_EQ(eds.find(0x6071, 0), nullptr);
}

// Each class of bad file, refused at its line with what is wrong.
TEST(Eds, EachClassOfBadFileIsRefusedAtItsLine) {
  struct Case {
    std::string from, to, says;
    int line_offset;  // from the line of `from` to the reported one
  };
  const std::vector<Case> cases{
      {"3=0x1018\n", "3=0x1019\n", "no [1019]", 0},
      {"DataType=0x0003\n", "DataType=0x0042\n", "not a CiA 301 basic data type", 0},
      {"AccessType=rww\n", "AccessType=rx\n", "expected ro, wo, rw", 0},
      {"DefaultValue=2\nLowLimit", "DefaultValue=300\nLowLimit", "out of range for UNSIGNED8", 0},
      {"DefaultValue=-0\n", "DefaultValue=26000\n", "outside LowLimit..HighLimit", 0},
      {"DefaultValue=0x60400010", "DefaultValue=0x6040001G", "not an integer", 0},
      {"ObjectType=0x8\n", "ObjectType=0x3\n", "expected 0x7 (VAR)", 0},
      {"SubNumber=3\n", "SubNumber=4\n", "SubNumber=4 but 3", 0},
      {"SupportedObjects=2\n1=0x1600", "SupportedObjects=3\n1=0x1600", "no entry 3=", 0},
      {"ParameterName=Device type\n", "ParameterName=Device type\nParameterName=again\n", "given twice", 1},
      {"[1001]\n", "[1001]\njust a line without an equals sign\n", "not an INI line", 1},
      {"PDOMapping=0\n", "PDOMapping=2\n", "expected an integer in [0, 1]", 0},
      {"[1800sub1]\nParameterName=COB-ID\nDataType=0x0007",
       "[1800sub1]\nParameterName=COB-ID\nDataType=0x0009\nPDOMapping=1", "cannot be mapped", 3},
      {"DefaultValue=$NODEID+0x180", "DefaultValue=$NODEID+banana", "not $NODEID plus an offset", 0},
      {"ObjectType=0x7\nDataType=0x0005\nAccessType=ro\nPDOMapping=1", "ObjectType=0x7\nAccessType=ro\nPDOMapping=1",
       "no DataType=", -2},
  };
  for (const Case& c : cases) {
    int line = 0;
    const std::string text = edited(c.from, c.to, &line);
    const EdsError e = refused(text);
    EXPECT_EQ(e.file(), "drive.eds") << c.to;
    EXPECT_NE(e.why().find(c.says), std::string::npos) << c.to << ": " << e.what();
    EXPECT_EQ(e.line(), line + c.line_offset) << c.to << ": " << e.what();
  }
}

TEST(Eds, TheMandatoryObjectsMustBeThere) {
  const std::string text = edited("[MandatoryObjects]\nSupportedObjects=3\n1=0x1000\n2=0x1001\n3=0x1018",
                                  "[MandatoryObjects]\nSupportedObjects=2\n1=0x1000\n2=0x1001");
  const EdsError e = refused(text);
  EXPECT_NE(e.why().find("0x1018 is mandatory"), std::string::npos) << e.what();
  EXPECT_NE(refused("[FileInfo]\nFileName=x\n").why().find("no [MandatoryObjects]"), std::string::npos);
}

// Hostile text: a line longer than inih's buffer would be split and its rest read as a line
// of its own (a key the file never had): refused at that line. A NUL byte: not text. A key
// before any section.
TEST(Eds, HostileTextIsRefusedWhereItIs) {
  int line = 0;
  const std::string long_value(300, '7');
  EdsError e = refused(edited("ParameterName=Identity\n", "ParameterName=" + long_value + "\nAccessType=ro\n", &line));
  EXPECT_EQ(e.line(), line) << e.what();
  EXPECT_NE(e.why().find("longer than"), std::string::npos) << e.what();
  std::string with_nul = kGood;
  with_nul[with_nul.find("VendorName")] = '\0';
  EXPECT_NE(refused(with_nul).why().find("NUL"), std::string::npos);
  std::string orphan = "SupportedObjects=1\n";
  orphan.append(kGood);
  e = refused(orphan);
  EXPECT_EQ(e.line(), 1);
  EXPECT_NE(e.why().find("before the first [section]"), std::string::npos) << e.what();
  EXPECT_NE(refused(std::string(kMaxEdsBytes + 1, 'x')).why().find("larger than"), std::string::npos);
}

// From a file: read only when it is a regular file of bounded size; a FIFO nobody writes is
// refused at once (opened without blocking), a directory or a missing file named with why.
TEST(Eds, OnlyARegularFileOfBoundedSizeIsRead) {
  pkmd::test::TempDir dir;
  const std::string good = dir.file("good.eds");
  std::ofstream(good) << kGood;
  EXPECT_EQ(load_eds(good).product_name, "TD-1");
  const std::string fifo = dir.file("fifo.eds");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  try {
    (void)load_eds(fifo);
    ADD_FAILURE() << "a FIFO was read";
  } catch (const EdsError& e) {
    EXPECT_NE(e.why().find("not a regular file"), std::string::npos) << e.what();
    EXPECT_EQ(e.file(), fifo);
  }
  for (const std::string& p : {dir.path(), dir.file("missing.eds")}) {
    try {
      (void)load_eds(p);
      ADD_FAILURE() << p << " read";
    } catch (const EdsError& e) {
      EXPECT_EQ(e.file(), p);
      EXPECT_EQ(e.line(), 0);
    }
  }
  const std::string big = dir.file("big.eds");
  std::ofstream(big) << std::string(kMaxEdsBytes + 10, ';');
  try {
    (void)load_eds(big);
    ADD_FAILURE() << "a file over the limit was read";
  } catch (const EdsError& e) {
    EXPECT_NE(e.why().find("more than an EDS may have"), std::string::npos) << e.what();
  }
}

// Integers as CiA 306 writes them, and the range of each data type.
TEST(Eds, ValuesAreReadInEveryNotationAndCheckedAgainstTheirType) {
  struct Case {
    std::uint16_t type;
    const char* text;
    bool ok;
    std::int64_t value;
  };
  for (const Case& c : std::vector<Case>{{0x0005, "255", true, 255},
                                         {0x0005, "256", false, 0},
                                         {0x0005, "0xFF", true, 255},
                                         {0x0005, "017", true, 15},
                                         {0x0002, "-128", true, -128},
                                         {0x0002, "-129", false, 0},
                                         {0x0003, "0x8000", false, 0},
                                         {0x0004, "-2147483648", true, -2147483648LL},
                                         {0x0007, "0xFFFFFFFF", true, 0xFFFFFFFFLL},
                                         {0x0007, "-1", false, 0},
                                         {0x0001, "2", false, 0},
                                         {0x0015, "-9223372036854775808", true, INT64_MIN},
                                         {0x0015, "99999999999999999999", false, 0},
                                         {0x0007, "", false, 0},
                                         {0x0007, "12abc", false, 0}}) {
    const std::string text = edited(
        "[1001]\nParameterName=Error register\nObjectType=0x7\nDataType=0x0005",
        std::string("[1001]\nParameterName=Error register\nObjectType=0x7\nDataType=0x") +
            (c.type < 0x10 ? "000" : "00") +
            [&] {
              char b[8];
              std::snprintf(b, sizeof b, "%X", c.type);
              return std::string(b);
            }() +
            "\nDefaultValue=" + c.text);
    if (c.ok) {
      const Eds eds = parse_eds(text, "drive.eds");
      ASSERT_TRUE(eds.find(0x1001, 0)->default_value) << c.text;
      EXPECT_EQ(eds.find(0x1001, 0)->default_value->for_node(1), c.value) << c.text;
    } else if (std::string(c.text).empty()) {
      EXPECT_FALSE(parse_eds(text, "drive.eds").find(0x1001, 0)->default_value) << "empty: no default";
    } else {
      EXPECT_NO_FATAL_FAILURE((void)refused(text)) << c.text;
    }
  }
}
