// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/nmt.hpp"

#include <gtest/gtest.h>

namespace pkmd::canopen {
namespace {

TEST(Nmt, RoundTripEveryCommand) {
  for (NmtCommand c : {NmtCommand::start, NmtCommand::stop, NmtCommand::enter_pre_operational, NmtCommand::reset_node,
                       NmtCommand::reset_communication}) {
    for (std::uint8_t node : {std::uint8_t{0}, std::uint8_t{1}, std::uint8_t{127}}) {
      const Frame f = encode_nmt(c, node);
      EXPECT_EQ(f.id, 0x000U);
      EXPECT_EQ(f.len, 2);
      NmtMessage m;
      ASSERT_EQ(decode_nmt(f, m), DecodeResult::ok);
      EXPECT_EQ(m.command, c);
      EXPECT_EQ(m.node, node);
    }
  }
}

TEST(Nmt, MalformedFramesAreRefused) {
  NmtMessage m;
  Frame f = encode_nmt(NmtCommand::start, 1);
  f.len = 1;
  EXPECT_EQ(decode_nmt(f, m), DecodeResult::wrong_length);
  f = encode_nmt(NmtCommand::start, 1);
  f.data[0] = 0x03;  // no such command
  EXPECT_EQ(decode_nmt(f, m), DecodeResult::bad_value);
  f = encode_nmt(NmtCommand::start, 1);
  f.data[1] = 128;  // no such node
  EXPECT_EQ(decode_nmt(f, m), DecodeResult::bad_value);
  f = encode_nmt(NmtCommand::start, 1);
  f.id = 0x001;
  EXPECT_EQ(decode_nmt(f, m), DecodeResult::wrong_id);
  f = encode_nmt(NmtCommand::start, 1);
  f.flags = frame_flags::kRtr;
  EXPECT_EQ(decode_nmt(f, m), DecodeResult::not_data);
}

TEST(Nmt, Addressing) {
  EXPECT_TRUE(nmt_addresses({NmtCommand::start, 0}, 5));
  EXPECT_TRUE(nmt_addresses({NmtCommand::start, 5}, 5));
  EXPECT_FALSE(nmt_addresses({NmtCommand::start, 4}, 5));
  EXPECT_TRUE(valid_nmt_state(0x7F));
  EXPECT_FALSE(valid_nmt_state(0x06));
  EXPECT_STREQ(to_string(NmtState::pre_operational), "pre-operational");
}

}  // namespace
}  // namespace pkmd::canopen
