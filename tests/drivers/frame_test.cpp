// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/frame.hpp"

#include <gtest/gtest.h>

namespace pkmd::drivers {
namespace {

TEST(Frame, MakeFrameKeepsElevenBitsAndAtMostEightBytes) {
  const Frame f = make_frame(0xFFFF, {1, 2, 3, 4, 5, 6, 7, 8, 9});
  EXPECT_EQ(f.id, 0x7FFU);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[7], 8);
  EXPECT_EQ(f.data[8], 0);
  EXPECT_TRUE(f.is_standard_data());
}

TEST(Frame, FdLengthTable) {
  // ISO 11898-1:2015 DLC 9..15.
  const std::uint8_t expected[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  for (std::uint8_t dlc = 0; dlc < 16; ++dlc) {
    EXPECT_EQ(fd_dlc_to_len(dlc), expected[dlc]);
    EXPECT_EQ(fd_len_to_dlc(expected[dlc]), dlc);
  }
  EXPECT_EQ(fd_padded_len(9), 12);
  EXPECT_EQ(fd_padded_len(33), 48);
  EXPECT_TRUE(valid_fd_len(20));
  EXPECT_FALSE(valid_fd_len(21));
  EXPECT_FALSE(valid_fd_len(65));
}

TEST(Frame, ShapeRules) {
  Frame f = make_frame(0x181, {1, 2});
  EXPECT_TRUE(valid_shape(f));
  f.len = 9;
  EXPECT_FALSE(valid_shape(f));  // classical frames carry at most 8 bytes
  f.flags = frame_flags::kFd;
  EXPECT_FALSE(valid_shape(f));  // 9 is not an FD length
  f.len = 12;
  EXPECT_TRUE(valid_shape(f));
  f.flags |= frame_flags::kRtr;
  EXPECT_FALSE(valid_shape(f));  // no remote frames in FD
  Frame c = make_frame(0x100, {});
  c.flags = frame_flags::kBrs;
  EXPECT_FALSE(valid_shape(c));  // bit-rate switch without FD
  c.flags = 0;
  c.id = 0x800;
  EXPECT_FALSE(valid_shape(c));  // 12 bits in an 11-bit identifier
  c.flags = frame_flags::kEff;
  EXPECT_TRUE(valid_shape(c));
}

TEST(Frame, LittleEndianFields) {
  Frame f;
  put_le(f, 1, 4, 0x11223344U);
  EXPECT_EQ(f.data[1], 0x44);
  EXPECT_EQ(f.data[4], 0x11);
  EXPECT_EQ(get_le(f, 1, 4), 0x11223344U);
  EXPECT_EQ(get_le(f, 1, 2), 0x3344U);
  put_le(f, 62, 4, 0xAABBCCDDU);  // clipped at the end of the payload, no overrun
  EXPECT_EQ(get_le(f, 62, 4), 0xCCDDU);
}

TEST(Frame, DecodeResultNames) {
  EXPECT_STREQ(to_string(DecodeResult::wrong_length), "wrong length");
  EXPECT_STREQ(to_string(DecodeResult::ok), "ok");
}

}  // namespace
}  // namespace pkmd::drivers
