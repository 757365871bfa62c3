// SPDX-License-Identifier: Apache-2.0
#include "lock_counter.hpp"

#include <gtest/gtest.h>

#include <mutex>

// The counter sees std::mutex, or the RT-loop test's "zero locks" proves nothing.
TEST(LockCounter, CountsStdMutex) {
  if (!pkmd::test::counts_locks()) GTEST_SKIP() << "lock counter off under AddressSanitizer";
  std::mutex m;
  pkmd::test::LockScope scope;
  { std::lock_guard<std::mutex> g(m); }
  EXPECT_EQ(scope.count(), 1u);
  EXPECT_TRUE(m.try_lock());
  m.unlock();
  EXPECT_EQ(scope.count(), 2u);
}
