// SPDX-License-Identifier: Apache-2.0
// The RT-side calls of the rt floor allocate nothing: this binary links pkmd::test_support,
// which replaces operator new and malloc with counting versions, and each call is made 10^5
// times inside an AllocationScope after the objects were constructed (off the "RT" path).
#include <gtest/gtest.h>

#include <cstdint>
#include <thread>

#include "alloc_counter.hpp"
#include "test_clocks.hpp"
#include "pkmd/rt/cyclic_timer.hpp"
#include "pkmd/rt/seqlock.hpp"
#include "pkmd/rt/spsc_ring.hpp"
#include "pkmd/rt/timing_stats.hpp"

namespace {

using pkmd::test::AllocationScope;
constexpr int kCalls = 100'000;

struct Sample {
  std::int64_t t_ns;
  double q[6];
};

TEST(NoAlloc, CounterWorks) {
  AllocationScope scope;
  int* volatile p = new int(3);  // volatile: a new/delete pair may otherwise be elided
  delete p;
  EXPECT_GE(scope.count(), 1U);  // proves the counter is live in this binary
}

TEST(NoAlloc, SpscRingPushAndPop) {
  pkmd::rt::SpscRing<Sample> ring(1024);
  AllocationScope scope;
  Sample s{};
  std::uint64_t popped = 0;
  for (int i = 0; i < kCalls; ++i) {
    s.t_ns = i;
    ring.try_push(s);
    if (i % 3 != 0 && ring.try_pop(s)) ++popped;  // fills up now and then: overflow path too
  }
  EXPECT_EQ(scope.count(), 0U);
  EXPECT_GT(ring.overflows(), 0U);
  EXPECT_GT(popped, 0U);
}

TEST(NoAlloc, SeqlockWrite) {
  pkmd::rt::Seqlock<Sample> sl;
  AllocationScope scope;
  for (int i = 0; i < kCalls; ++i) {
    sl.write(Sample{i, {}});
  }
  EXPECT_EQ(scope.count(), 0U);
  EXPECT_EQ(sl.read().t_ns, kCalls - 1);
}

TEST(NoAlloc, TimingStatsUpdate) {
  pkmd::rt::TimingStats stats(500'000);
  AllocationScope scope;
  for (int i = 0; i < kCalls; ++i) {
    stats.recordWakeFromRT((i % 300) * 10'000, i % 50 == 0, 0);
    stats.recordComputeFromRT(100'000 + i % 1000);
    if (i % 97 == 0) stats.recordReceiveDeadlineMissFromRT();
    stats.updateFromRT();
  }
  EXPECT_EQ(scope.count(), 0U);
  EXPECT_EQ(stats.snapshotFromNonRT().cycles, static_cast<std::uint64_t>(kCalls));
}

TEST(NoAlloc, TimerWaitOnTheManualClock) {
  pkmd::test::ManualClock clock(0);
  pkmd::rt::CyclicTimer timer(clock, 500'000);
  timer.start(1'000'000);
  AllocationScope scope;
  std::int64_t last = 0;
  for (int i = 0; i < kCalls; ++i) {
    clock.advance_ns(i % 1000 == 0 ? 1'300'000 : 200'000);  // now and then an overrun with skips
    last = timer.wait().scheduled_ns;
  }
  EXPECT_EQ(scope.count(), 0U);
  EXPECT_GT(last, 0);
  EXPECT_GT(timer.missed_cycles(), 0U);
}

// The lockstep clock's sleeping side (C++20 atomic wait: a futex, no lock, no allocation), as
// a daemon test would run the real loop against a driver. Fewer calls: each is a handshake.
TEST(NoAlloc, TimerWaitOnTheLockstepClock) {
  constexpr int kCycles = 10'000;
  pkmd::test::LockstepClock clock(0);
  std::uint64_t loop_allocations = 1;
  std::thread loop([&] {
    pkmd::rt::CyclicTimer timer(clock, 500'000);
    timer.start(1'000'000);
    AllocationScope scope;  // counts this thread only
    for (int i = 0; i < kCycles; ++i) timer.wait();
    loop_allocations = scope.count();
  });
  for (int i = 0; i < kCycles; ++i) clock.step(i % 7);
  loop.join();
  EXPECT_EQ(loop_allocations, 0U);
}

}  // namespace
