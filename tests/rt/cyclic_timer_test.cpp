// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/cyclic_timer.hpp"

#include "test_clocks.hpp"

#include <gtest/gtest.h>

#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace {

using pkmd::rt::CycleTick;
using pkmd::rt::CyclicTimer;
using pkmd::rt::MonotonicClock;
using pkmd::test::LockstepClock;
using pkmd::test::ManualClock;

constexpr std::int64_t kP = 500'000;         // period [ns]
constexpr std::int64_t kT0 = 1'000'000'000;  // first slot [ns]

static_assert(pkmd::rt::CycleClock<MonotonicClock>);
static_assert(pkmd::rt::CycleClock<ManualClock>);
static_assert(pkmd::rt::CycleClock<LockstepClock>);

TEST(CyclicTimer, OnTimeSlotsAreExactMultiplesOfThePeriod) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  for (std::int64_t k = 0; k < 1000; ++k) {
    clock.advance_ns(123'456);  // the cycle's work, well inside the period
    const CycleTick t = timer.wait();
    ASSERT_EQ(t.index, k);
    ASSERT_EQ(t.scheduled_ns, kT0 + k * kP);
    ASSERT_EQ(t.woke_ns, t.scheduled_ns);
    ASSERT_EQ(t.latency_ns, 0);
    ASSERT_FALSE(t.overrun);
    ASSERT_EQ(t.missed, 0U);
  }
  EXPECT_EQ(clock.sleeps(), 1000U);
  EXPECT_EQ(timer.cycles(), 1000U);
  EXPECT_EQ(timer.overruns(), 0U);
  EXPECT_EQ(timer.missed_cycles(), 0U);
}

TEST(CyclicTimer, WakeLatencyIsReportedAndDoesNotShiftTheGrid) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  for (std::int64_t k = 0; k < 50; ++k) {
    clock.set_wake_latency_ns(k * 1'000);
    const CycleTick t = timer.wait();
    ASSERT_EQ(t.scheduled_ns, kT0 + k * kP);  // not kT0 + k * (kP + latency): no drift
    ASSERT_EQ(t.latency_ns, k * 1'000);
    ASSERT_EQ(t.woke_ns, t.scheduled_ns + k * 1'000);
  }
}

TEST(CyclicTimer, StartWithoutArgumentIsOnePeriodFromNow) {
  ManualClock clock(42);
  CyclicTimer timer(clock, kP);
  timer.start();
  EXPECT_EQ(timer.wait().scheduled_ns, 42 + kP);
}

TEST(CyclicTimer, ExactlyDueIsOnTime) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  timer.wait();
  clock.advance_ns(kP);  // the cycle used its whole period
  const CycleTick t = timer.wait();
  EXPECT_EQ(t.index, 1);
  EXPECT_FALSE(t.overrun);
  EXPECT_EQ(t.latency_ns, 0);
  EXPECT_EQ(clock.sleeps(), 1U);  // no sleep needed for the second slot
}

TEST(CyclicTimer, LateByLessThanAPeriodRunsTheSlotAtOnce) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  timer.wait();                    // slot 0 at kT0
  clock.advance_ns(kP + 200'000);  // overran slot 1 by 200 us
  const CycleTick t = timer.wait();
  EXPECT_EQ(t.index, 1);
  EXPECT_EQ(t.scheduled_ns, kT0 + kP);
  EXPECT_TRUE(t.overrun);
  EXPECT_EQ(t.missed, 0U);
  EXPECT_EQ(t.latency_ns, 200'000);
  EXPECT_EQ(clock.sleeps(), 1U);        // ran at once
  const CycleTick next = timer.wait();  // back on the grid
  EXPECT_EQ(next.index, 2);
  EXPECT_EQ(next.scheduled_ns, kT0 + 2 * kP);
  EXPECT_FALSE(next.overrun);
  EXPECT_EQ(next.latency_ns, 0);
  EXPECT_EQ(timer.overruns(), 1U);
  EXPECT_EQ(timer.missed_cycles(), 0U);
}

TEST(CyclicTimer, LateByExactlyOnePeriodStillRunsTheSlot) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  timer.wait();
  clock.advance_ns(2 * kP);  // slot 1 is a whole period overdue, slot 2 exactly due
  const CycleTick t1 = timer.wait();
  EXPECT_EQ(t1.index, 1);
  EXPECT_TRUE(t1.overrun);
  EXPECT_EQ(t1.missed, 0U);
  EXPECT_EQ(t1.latency_ns, kP);
  const CycleTick t2 = timer.wait();
  EXPECT_EQ(t2.index, 2);
  EXPECT_FALSE(t2.overrun);
  EXPECT_EQ(t2.latency_ns, 0);
}

TEST(CyclicTimer, LateByMoreThanAPeriodSkipsToTheNextFutureSlot) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  timer.wait();                 // slot 0 at kT0
  clock.advance_ns(1'200'000);  // now kT0 + 1.2 ms: slots 1 (0.5 ms) and 2 (1.0 ms) are gone
  clock.set_wake_latency_ns(7'000);
  const CycleTick t = timer.wait();
  EXPECT_TRUE(t.overrun);
  EXPECT_EQ(t.missed, 2U);
  EXPECT_EQ(t.index, 3);
  EXPECT_EQ(t.scheduled_ns, kT0 + 3 * kP);  // the first slot after kT0 + 1.2 ms
  EXPECT_EQ(t.latency_ns, 7'000);
  EXPECT_EQ(clock.sleeps(), 2U);  // it slept to the future slot
  EXPECT_EQ(timer.missed_cycles(), 2U);
  EXPECT_EQ(timer.next_index(), 4);
}

TEST(CyclicTimer, ALongStallCountsEveryMissedSlot) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  timer.wait();                          // slot 0
  clock.advance_ns(kP + 1'000'000'000);  // slot 1 overdue by one second
  const CycleTick t = timer.wait();
  // late = 1 s = 2000 periods: slots 1 .. 2001 never run; slot 2002 is at kT0 + 1.001 s.
  EXPECT_EQ(t.missed, 2001U);
  EXPECT_EQ(t.index, 2002);
  EXPECT_EQ(t.scheduled_ns, kT0 + 2002 * kP);
  EXPECT_GT(t.scheduled_ns, kT0 + kP + 1'000'000'000);
  EXPECT_LE(t.scheduled_ns - kP, kT0 + kP + 1'000'000'000);  // and no later one
}

TEST(CyclicTimer, LateKernelWakeupIsLatencyThenAnOverrunOfTheNextSlot) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  clock.set_wake_latency_ns(700'000);  // the kernel wakes the loop 700 us late
  const CycleTick t0 = timer.wait();
  EXPECT_EQ(t0.latency_ns, 700'000);
  EXPECT_FALSE(t0.overrun);           // not an overrun by itself
  const CycleTick t1 = timer.wait();  // entered 200 us after slot 1
  EXPECT_EQ(t1.index, 1);
  EXPECT_TRUE(t1.overrun);
  EXPECT_EQ(t1.missed, 0U);
  EXPECT_EQ(t1.latency_ns, 200'000);
}

TEST(CyclicTimer, ScheduledTimesStayOnTheGridUnderAMixedLoad) {
  ManualClock clock(0);
  CyclicTimer timer(clock, kP);
  timer.start(kT0);
  std::uint64_t state = 12345;
  std::int64_t last_index = -1;
  std::uint64_t missed_total = 0;
  for (int i = 0; i < 5000; ++i) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;      // deterministic LCG
    const auto r = static_cast<std::int64_t>((state >> 33) % 1'600'000);  // work 0 .. 3.2 periods
    clock.set_wake_latency_ns(static_cast<std::int64_t>((state >> 20) % 50'000));
    clock.advance_ns(r);
    const CycleTick t = timer.wait();
    ASSERT_EQ(t.scheduled_ns, kT0 + t.index * kP);
    ASSERT_EQ(t.index, last_index + 1 + static_cast<std::int64_t>(t.missed));
    ASSERT_GE(t.latency_ns, 0);
    ASSERT_LE(t.latency_ns, kP + 50'000);  // never more than a period late plus the wake latency
    ASSERT_EQ(t.woke_ns, t.scheduled_ns + t.latency_ns);
    last_index = t.index;
    missed_total += t.missed;
  }
  EXPECT_EQ(timer.missed_cycles(), missed_total);
  EXPECT_GT(timer.overruns(), 0U);
  EXPECT_GT(timer.missed_cycles(), 0U);
}

TEST(LockstepClock, LoopThreadAdvancesOnlyWhenTheDriverSteps) {
  constexpr int kCycles = 200;
  LockstepClock clock(0);
  std::vector<CycleTick> ticks(kCycles);
  std::thread loop([&] {
    CyclicTimer timer(clock, kP);
    timer.start(kT0);
    for (auto& t : ticks) t = timer.wait();
  });
  std::vector<std::int64_t> slots;
  for (int k = 0; k < kCycles; ++k) slots.push_back(clock.step(static_cast<std::int64_t>(k) * 100));
  loop.join();
  for (int k = 0; k < kCycles; ++k) {
    EXPECT_EQ(slots[k], kT0 + k * kP);
    EXPECT_EQ(ticks[k].index, k);
    EXPECT_EQ(ticks[k].scheduled_ns, kT0 + k * kP);
    EXPECT_EQ(ticks[k].latency_ns, k * 100);
    EXPECT_FALSE(ticks[k].overrun);
  }
  EXPECT_EQ(clock.now_ns(), kT0 + (kCycles - 1) * kP + (kCycles - 1) * 100);
}

TEST(LockstepClock, AdvanceNeverGoesBackwards) {
  LockstepClock clock(100);
  clock.advance_to_ns(50);
  EXPECT_EQ(clock.now_ns(), 100);
  clock.advance_to_ns(200);
  EXPECT_EQ(clock.now_ns(), 200);
  EXPECT_EQ(clock.sleep_until_ns(150), 0);  // already past: returns at once
}

// The real clock on this (non-RT, noisy) machine: no timing thresholds, only properties that
// hold however late the kernel wakes us.
TEST(MonotonicTimer, TwoHundredCyclesAtOneKilohertz) {
  constexpr std::int64_t kPeriod = 1'000'000;
  MonotonicClock clock;
  CyclicTimer timer(clock, kPeriod);
  timer.start();
  std::int64_t last_index = -1;
  std::int64_t last_scheduled = 0;
  std::int64_t last_woke = 0;
  std::int64_t max_latency = 0;
  for (int i = 0; i < 200; ++i) {
    const CycleTick t = timer.wait();
    ASSERT_EQ(t.sleep_error, 0);
    ASSERT_GT(t.index, last_index);
    ASSERT_GT(t.scheduled_ns, last_scheduled);
    ASSERT_EQ((t.scheduled_ns - timer.slot_time(0)) % kPeriod, 0);
    ASSERT_GE(t.woke_ns, last_woke);
    ASSERT_GE(t.latency_ns, 0);
    ASSERT_GE(t.woke_ns, t.scheduled_ns);  // never woken before the slot
    last_index = t.index;
    last_scheduled = t.scheduled_ns;
    last_woke = t.woke_ns;
    if (t.latency_ns > max_latency) max_latency = t.latency_ns;
  }
  RecordProperty("max_latency_us", static_cast<int>(max_latency / 1000));
  RecordProperty("overruns", static_cast<int>(timer.overruns()));
}

TEST(MonotonicClock, SleepInThePastReturnsAtOnce) {
  MonotonicClock clock;
  EXPECT_EQ(clock.sleep_until_ns(clock.now_ns() - 1'000'000'000), 0);
  EXPECT_EQ(clock.sleep_until_ns(-5), 0);  // negative absolute time is valid input
}

std::atomic<int> g_signals{0};
void on_signal(int) { g_signals.fetch_add(1, std::memory_order_relaxed); }

TEST(MonotonicClock, SignalsDoNotCutTheSleepShort) {
  struct sigaction sa {};
  sa.sa_handler = on_signal;  // no SA_RESTART: clock_nanosleep returns EINTR
  sigemptyset(&sa.sa_mask);
  struct sigaction old {};
  ASSERT_EQ(sigaction(SIGUSR1, &sa, &old), 0);
  MonotonicClock clock;
  std::atomic<bool> asleep{false};
  std::atomic<bool> awake{false};
  std::int64_t target = 0;
  std::int64_t after = 0;
  int rc = -1;
  std::thread sleeper([&] {
    target = clock.now_ns() + 100'000'000;  // 100 ms
    asleep.store(true);
    rc = clock.sleep_until_ns(target);
    after = clock.now_ns();
    awake.store(true);
  });
  while (!asleep.load()) std::this_thread::yield();
  // Interrupt it repeatedly while it sleeps (until it is done, or a bounded number of times).
  for (int i = 0; i < 20 && !awake.load(); ++i) {
    pthread_kill(sleeper.native_handle(), SIGUSR1);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  sleeper.join();
  sigaction(SIGUSR1, &old, nullptr);
  EXPECT_EQ(rc, 0);
  EXPECT_GE(after, target);  // returned only once the deadline had passed
  // Normally several signals landed mid-sleep; not asserted, as a stalled main thread on a
  // loaded machine could send its first one only after the sleeper finished.
  RecordProperty("signals_during_sleep", g_signals.load());
}

}  // namespace
