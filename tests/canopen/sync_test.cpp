// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/sync.hpp"

#include <gtest/gtest.h>

namespace pkmd::canopen {
namespace {

TEST(Sync, RoundTripWithoutAndWithCounter) {
  SyncMessage m;
  Frame f = encode_sync();
  EXPECT_EQ(f.id, 0x080U);
  EXPECT_EQ(f.len, 0);
  ASSERT_EQ(decode_sync(f, m), DecodeResult::ok);
  EXPECT_FALSE(m.has_counter);
  for (std::uint8_t c : {std::uint8_t{1}, std::uint8_t{17}, std::uint8_t{240}}) {
    f = encode_sync(c);
    EXPECT_EQ(f.len, 1);
    ASSERT_EQ(decode_sync(f, m), DecodeResult::ok);
    EXPECT_TRUE(m.has_counter);
    EXPECT_EQ(m.counter, c);
  }
}

TEST(Sync, MalformedFramesAreRefused) {
  SyncMessage m;
  Frame f = make_frame(kSyncId, {1, 2});
  EXPECT_EQ(decode_sync(f, m), DecodeResult::wrong_length);
  f = make_frame(kSyncId, {0});
  EXPECT_EQ(decode_sync(f, m), DecodeResult::bad_value);
  f = make_frame(kSyncId, {241});
  EXPECT_EQ(decode_sync(f, m), DecodeResult::bad_value);
  f = make_frame(0x081, {});
  EXPECT_EQ(decode_sync(f, m), DecodeResult::wrong_id);
}

TEST(Sync, CounterWrapsAtOverflow) {
  SyncCounter none;
  EXPECT_EQ(none.next(), 0);
  SyncCounter c(3);
  EXPECT_EQ(c.next(), 1);
  EXPECT_EQ(c.next(), 2);
  EXPECT_EQ(c.next(), 3);
  EXPECT_EQ(c.next(), 1);
  SyncCounter bad(1);  // 1 is not a valid overflow value: no counter
  EXPECT_EQ(bad.overflow(), 0);
  EXPECT_EQ(bad.next(), 0);
}

}  // namespace
}  // namespace pkmd::canopen
