// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/emcy.hpp"

#include <gtest/gtest.h>

namespace pkmd::canopen {
namespace {

TEST(Emcy, RoundTrip) {
  Emcy e;
  e.code = emcy_code::kRpdoTimeout;
  e.error_register = error_register::kGeneric | error_register::kCommunication;
  e.vendor = {1, 2, 3, 4, 5};
  const Frame f = encode_emcy(6, e);
  EXPECT_EQ(f.id, 0x086U);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[0], 0x50);  // code little-endian
  EXPECT_EQ(f.data[1], 0x82);
  std::uint8_t node = 0;
  Emcy d;
  ASSERT_EQ(decode_emcy(f, node, d), DecodeResult::ok);
  EXPECT_EQ(node, 6);
  EXPECT_EQ(d.code, e.code);
  EXPECT_EQ(d.error_register, e.error_register);
  EXPECT_EQ(d.vendor, e.vendor);
}

TEST(Emcy, MalformedFramesAreRefused) {
  std::uint8_t node = 0;
  Emcy d;
  Frame f = encode_emcy(6, {});
  f.len = 7;
  EXPECT_EQ(decode_emcy(f, node, d), DecodeResult::wrong_length);
  f = encode_emcy(6, {});
  f.id = 0x080;  // that is SYNC
  EXPECT_EQ(decode_emcy(f, node, d), DecodeResult::wrong_id);
  f.id = 0x186;
  EXPECT_EQ(decode_emcy(f, node, d), DecodeResult::wrong_id);
}

TEST(Emcy, ConsumerCountsAndLatches) {
  EmcyConsumer c;
  EXPECT_FALSE(c.latched());
  c.on_emcy({emcy_code::kCurrent, 0x03, {}}, 10);
  EXPECT_TRUE(c.latched());
  EXPECT_EQ(c.latched_code(), emcy_code::kCurrent);
  c.on_emcy({emcy_code::kNoError, 0, {}}, 20);  // "error reset" does not unlatch by itself
  EXPECT_TRUE(c.latched());
  EXPECT_EQ(c.latched_code(), emcy_code::kCurrent);
  EXPECT_EQ(c.count(), 2U);
  EXPECT_EQ(c.last().code, emcy_code::kNoError);
  c.clear();
  EXPECT_FALSE(c.latched());
  EXPECT_EQ(c.count(), 2U);
}

}  // namespace
}  // namespace pkmd::canopen
