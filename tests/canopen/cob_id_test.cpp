// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/cob_id.hpp"

#include <gtest/gtest.h>

namespace pkmd::canopen {
namespace {

TEST(CobId, PredefinedConnectionSet) {
  EXPECT_EQ(emcy_id(5), 0x085U);
  EXPECT_EQ(heartbeat_id(127), 0x77FU);
  EXPECT_EQ(sdo_request_id(1), 0x601U);
  EXPECT_EQ(sdo_response_id(1), 0x581U);
  EXPECT_EQ(tpdo_id(1, 3), 0x183U);
  EXPECT_EQ(tpdo_id(2, 3), 0x283U);
  EXPECT_EQ(tpdo_id(4, 3), 0x483U);
  EXPECT_EQ(rpdo_id(1, 3), 0x203U);
  EXPECT_EQ(rpdo_id(2, 3), 0x303U);
  EXPECT_EQ(node_of(0x585), 5);
  EXPECT_EQ(function_of(0x585), 0x580U);
  EXPECT_FALSE(valid_node_id(0));
  EXPECT_TRUE(valid_node_id(1));
  EXPECT_TRUE(valid_node_id(127));
  EXPECT_FALSE(valid_node_id(128));
}

}  // namespace
}  // namespace pkmd::canopen
