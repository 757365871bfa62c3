// SPDX-License-Identifier: Apache-2.0
#include "alloc_counter.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <vector>

// The counter must see what it is meant to see, or every zero-allocation test is vacuous.
TEST(AllocCounter, CountsNewAndMalloc) {
  pkmd::test::AllocationScope scope;
  auto p = std::make_unique<int>(3);
  EXPECT_EQ(scope.count(), 1u);
  std::vector<double> v(100);
  EXPECT_EQ(scope.count(), 2u);
  if (pkmd::test::counts_malloc()) {
    // volatile: the compiler may otherwise elide a malloc/free pair altogether.
    void* volatile m = std::malloc(16);
    EXPECT_EQ(scope.count(), 3u);
    std::free(m);
  }
}

TEST(AllocCounter, CountsNothingForStackWork) {
  pkmd::test::AllocationScope scope;
  double a[16] = {};
  for (int i = 0; i < 16; ++i) a[i] = i * 0.5;
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GT(a[15], 0.0);
}
