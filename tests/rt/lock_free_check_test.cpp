// SPDX-License-Identifier: Apache-2.0
// Every atomic the rt floor uses must be lock-free on this target: a "lock-free" exchange
// built on an atomic that is secretly a mutex would block the RT thread.
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>
#include <cstdint>

#include "pkmd/rt/cyclic_timer.hpp"
#include "pkmd/rt/seqlock.hpp"
#include "pkmd/rt/spsc_ring.hpp"
#include "pkmd/rt/timing_stats.hpp"
#include "test_clocks.hpp"

namespace {

// Compile-time: the build fails on a target where any of these would need a lock.
static_assert(std::atomic<std::size_t>::is_always_lock_free);    // SpscRing indices
static_assert(std::atomic<std::uint64_t>::is_always_lock_free);  // overflow counter, seqlock words
static_assert(std::atomic<std::uint32_t>::is_always_lock_free);  // lockstep generation
static_assert(std::atomic<std::int64_t>::is_always_lock_free);   // lockstep clock time

TEST(LockFree, AtomicsUsedByTheRtFloorAreAlwaysLockFree) {
  EXPECT_TRUE(std::atomic<std::size_t>::is_always_lock_free);
  EXPECT_TRUE(std::atomic<std::uint64_t>::is_always_lock_free);
  EXPECT_TRUE(std::atomic<std::uint32_t>::is_always_lock_free);
  EXPECT_TRUE(std::atomic<std::int64_t>::is_always_lock_free);
  // And at run time, on the actual objects (alignment included).
  std::atomic<std::uint64_t> a{0};
  std::atomic<std::size_t> b{0};
  std::atomic<std::uint32_t> c{0};
  std::atomic<std::int64_t> d{0};
  EXPECT_TRUE(a.is_lock_free());
  EXPECT_TRUE(b.is_lock_free());
  EXPECT_TRUE(c.is_lock_free());
  EXPECT_TRUE(d.is_lock_free());
}

TEST(LockFree, ExchangeTypesInstantiate) {
  // The classes static_assert their own atomics; instantiating them runs those checks.
  pkmd::rt::SpscRing<int> ring(2);
  pkmd::rt::Seqlock<int> sl;
  pkmd::rt::TimingStats stats(500'000);
  pkmd::test::LockstepClock clock;
  EXPECT_EQ(ring.capacity(), 2U);
  EXPECT_EQ(sl.read(), 0);
  EXPECT_EQ(stats.snapshotFromNonRT().cycles, 0U);
  EXPECT_EQ(clock.now_ns(), 0);
}

}  // namespace
