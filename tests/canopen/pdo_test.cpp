// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/pdo.hpp"

#include <gtest/gtest.h>

#include <array>

namespace pkmd::canopen {
namespace {

TEST(Pdo, PackUnpackRoundTrip) {
  const PdoMapping m = make_pdo(
      0x181, {PdoEntry::object(0x6064, 0, 32), PdoEntry::object(0x6041, 0, 16), PdoEntry::object(0x6061, 0, 8)});
  EXPECT_EQ(validate_pdo(m, false), PdoError::ok);
  EXPECT_EQ(m.length_bytes(), 7);
  const std::array<std::uint32_t, 3> in{0xFFFFFF85U, 0x0237U, 10U};
  Frame f;
  ASSERT_TRUE(pdo_pack(m, in, f));
  EXPECT_EQ(f.id, 0x181U);
  EXPECT_EQ(f.len, 7);
  EXPECT_EQ(f.data[4], 0x37);
  std::array<std::uint32_t, 3> out{};
  ASSERT_EQ(pdo_unpack(m, f, out), DecodeResult::ok);
  EXPECT_EQ(out, in);
  EXPECT_EQ(read_slot_signed(f, find_slot(m, 0x6064, 0)), -123);
  const PdoSlot s = find_slot(m, 0x6061, 0);
  EXPECT_EQ(s.offset, 6);
  EXPECT_EQ(s.bytes, 1);
  EXPECT_FALSE(find_slot(m, 0x6040, 0).valid());
}

TEST(Pdo, SharedRpdoThroughDummyMapping) {
  // Drive A [current A][dummy 16], drive B [dummy 16][current B], one frame.
  const PdoMapping a = make_pdo(0x201, {PdoEntry::object(0x2071, 0, 16), PdoEntry::dummy(16)});
  const PdoMapping b = make_pdo(0x201, {PdoEntry::dummy(16), PdoEntry::object(0x2071, 0, 16)});
  EXPECT_TRUE(a.entries[1].is_dummy());
  EXPECT_EQ(a.entries[1].index, 0x0006);  // UNSIGNED16
  Frame f;
  const std::array<std::uint32_t, 1> ia{static_cast<std::uint16_t>(-1500)};
  const std::array<std::uint32_t, 1> ib{2500};
  ASSERT_TRUE(pdo_pack(a, ia, f));
  ASSERT_TRUE(pdo_pack(b, ib, f, false));  // into the same frame, leaving A's bytes alone
  EXPECT_EQ(f.len, 4);
  const PdoSlot sa = find_slot(a, 0x2071, 0);
  const PdoSlot sb = find_slot(b, 0x2071, 0);
  EXPECT_EQ(sa.offset, 0);
  EXPECT_EQ(sb.offset, 2);
  EXPECT_EQ(read_slot_signed(f, sa), -1500);
  EXPECT_EQ(read_slot_signed(f, sb), 2500);
  std::array<std::uint32_t, 1> out{};
  ASSERT_EQ(pdo_unpack(b, f, out), DecodeResult::ok);
  EXPECT_EQ(out[0], 2500U);
}

TEST(Pdo, ValidationNamesTheProblem) {
  EXPECT_EQ(validate_pdo(make_pdo(0, {PdoEntry::object(0x6064, 0, 32)}), false), PdoError::no_cob_id);
  EXPECT_EQ(validate_pdo(make_pdo(0x800, {PdoEntry::object(0x6064, 0, 32)}), false), PdoError::no_cob_id);
  EXPECT_EQ(validate_pdo(make_pdo(0x181, {}), false), PdoError::empty);
  EXPECT_EQ(validate_pdo(make_pdo(0x181, {PdoEntry::object(0x6064, 0, 12)}), false), PdoError::bad_size);
  const PdoMapping twelve = make_pdo(
      0x181, {PdoEntry::object(0x6064, 0, 32), PdoEntry::object(0x6064, 1, 32), PdoEntry::object(0x6064, 2, 32)});
  EXPECT_EQ(validate_pdo(twelve, false), PdoError::too_long);
  EXPECT_EQ(validate_pdo(twelve, true), PdoError::ok);  // 12 bytes fit CAN FD
  EXPECT_EQ(validate_pdo(make_pdo(0x181, {PdoEntry::object(0x6064, 0, 32), PdoEntry::object(0x6064, 0, 32)}), false),
            PdoError::duplicate);
  EXPECT_EQ(validate_pdo(make_pdo(0x181, {PdoEntry::dummy(16), PdoEntry::dummy(16)}), false), PdoError::ok);
  PdoMapping full;
  full.cob_id = 0x181;
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(full.add(PdoEntry::object(0x2000, static_cast<std::uint8_t>(i), 8)));
  EXPECT_FALSE(full.add(PdoEntry::object(0x2000, 9, 8)));
  EXPECT_STREQ(to_string(PdoError::duplicate), "the same object is mapped twice");
}

TEST(Pdo, WrongLengthOrIdIsRefused) {
  const PdoMapping m = make_pdo(0x181, {PdoEntry::object(0x6064, 0, 32)});
  std::array<std::uint32_t, 1> out{};
  Frame f = make_frame(0x181, {1, 2, 3});
  EXPECT_EQ(pdo_unpack(m, f, out), DecodeResult::wrong_length);
  f = make_frame(0x181, {1, 2, 3, 4, 5});
  EXPECT_EQ(pdo_unpack(m, f, out), DecodeResult::wrong_length);
  f = make_frame(0x182, {1, 2, 3, 4});
  EXPECT_EQ(pdo_unpack(m, f, out), DecodeResult::wrong_id);
  f = make_frame(0x181, {1, 2, 3, 4});
  EXPECT_EQ(pdo_unpack(m, f, out), DecodeResult::ok);
  EXPECT_EQ(out[0], 0x04030201U);
}

TEST(Pdo, FdPdoIsPaddedToAnFdLength) {
  const PdoMapping m = make_pdo(
      0x181, {PdoEntry::object(0x6064, 0, 32), PdoEntry::object(0x6064, 1, 32), PdoEntry::object(0x6041, 0, 16)});
  Frame f;
  const std::array<std::uint32_t, 3> in{1, 2, 3};
  ASSERT_TRUE(pdo_pack(m, in, f));
  EXPECT_TRUE(f.fd());
  EXPECT_EQ(f.len, 12);  // 10 bytes mapped, 12 on the wire
  std::array<std::uint32_t, 3> out{};
  EXPECT_EQ(pdo_unpack(m, f, out), DecodeResult::ok);
  EXPECT_EQ(out, in);
}

}  // namespace
}  // namespace pkmd::canopen
