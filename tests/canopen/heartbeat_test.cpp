// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/heartbeat.hpp"

#include <gtest/gtest.h>

namespace pkmd::canopen {
namespace {

TEST(Heartbeat, RoundTripEveryState) {
  for (NmtState s : {NmtState::boot_up, NmtState::stopped, NmtState::operational, NmtState::pre_operational}) {
    const Frame f = encode_heartbeat(42, s);
    EXPECT_EQ(f.id, 0x72AU);
    EXPECT_EQ(f.len, 1);
    std::uint8_t node = 0;
    NmtState d = NmtState::stopped;
    ASSERT_EQ(decode_heartbeat(f, node, d), DecodeResult::ok);
    EXPECT_EQ(node, 42);
    EXPECT_EQ(d, s);
  }
}

TEST(Heartbeat, MalformedFramesAreRefused) {
  std::uint8_t node = 0;
  NmtState s = NmtState::stopped;
  Frame f = encode_heartbeat(1, NmtState::operational);
  f.data[0] = 0x85;  // toggle bit of node guarding: not a heartbeat
  EXPECT_EQ(decode_heartbeat(f, node, s), DecodeResult::bad_value);
  f = encode_heartbeat(1, NmtState::operational);
  f.len = 2;
  EXPECT_EQ(decode_heartbeat(f, node, s), DecodeResult::wrong_length);
  f = make_frame(0x700, {5});
  EXPECT_EQ(decode_heartbeat(f, node, s), DecodeResult::wrong_id);  // node 0 does not exist
}

TEST(Heartbeat, ConsumerTimesOutAndLatches) {
  HeartbeatConsumer c(60'000'000);
  EXPECT_EQ(c.check(1'000'000'000), HeartbeatStatus::not_seen);  // monitoring starts with the first
  c.on_heartbeat(NmtState::boot_up, 0);
  EXPECT_EQ(c.boot_ups(), 1U);
  c.on_heartbeat(NmtState::operational, 20'000'000);
  EXPECT_EQ(c.check(80'000'000), HeartbeatStatus::alive);
  EXPECT_EQ(c.check(80'000'001), HeartbeatStatus::timed_out);
  c.on_heartbeat(NmtState::operational, 90'000'000);  // back, but not trusted silently
  EXPECT_EQ(c.check(90'000'000), HeartbeatStatus::timed_out);
  c.reset();
  EXPECT_EQ(c.check(90'000'000), HeartbeatStatus::not_seen);
  c.on_heartbeat(NmtState::operational, 95'000'000);
  EXPECT_EQ(c.check(100'000'000), HeartbeatStatus::alive);
  EXPECT_EQ(c.state(), NmtState::operational);
}

// Armed (the master wrote the node's producer time, or reset a lost one): silence for the
// consumer time is a loss even before the first heartbeat. Unarmed it is "not seen".
TEST(Heartbeat, AnArmedConsumerTimesOutWithoutAFirstHeartbeat) {
  HeartbeatConsumer c(60'000'000);
  c.arm(1'000'000'000);
  EXPECT_EQ(c.check(1'060'000'000), HeartbeatStatus::not_seen);
  EXPECT_EQ(c.check(1'060'000'001), HeartbeatStatus::timed_out);
  EXPECT_EQ(c.check(1'100'000'000), HeartbeatStatus::timed_out);  // latched
  c.reset();
  EXPECT_EQ(c.check(5'000'000'000), HeartbeatStatus::not_seen);  // reset disarms
  c.arm(5'000'000'000);
  c.on_heartbeat(NmtState::operational, 5'030'000'000);
  EXPECT_EQ(c.check(5'080'000'000), HeartbeatStatus::alive);  // from then on the usual rule
  EXPECT_EQ(c.check(5'090'000'001), HeartbeatStatus::timed_out);
}

}  // namespace
}  // namespace pkmd::canopen
