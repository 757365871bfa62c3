// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/timing_stats.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>

namespace {

using pkmd::rt::LatencyHistogram;
using pkmd::rt::TimingSnapshot;
using pkmd::rt::TimingStats;

constexpr std::int64_t kPeriod = 500'000;  // [ns]

TEST(TimingStats, EmptyBeforeTheFirstPublication) {
  TimingStats st(kPeriod);
  const TimingSnapshot s = st.snapshotFromNonRT();
  EXPECT_EQ(s.period_ns, kPeriod);
  EXPECT_EQ(s.cycles, 0U);
  EXPECT_EQ(s.wake_latency.count, 0U);
  EXPECT_EQ(s.wake_latency.mean_ns(), 0.0);
  EXPECT_EQ(s.wake_latency_histogram.total(), 0U);
  EXPECT_EQ(s.publications, 0U);
}

TEST(TimingStats, SyntheticLatenciesGiveExactFigures) {
  TimingStats st(kPeriod);
  // Latencies [ns] chosen against the 10 us bin edges: 0, just below 10 us, exactly 10 us,
  // 1999.999 us (last bin), exactly 2000 us (overflow), 5 ms (overflow).
  const std::int64_t lat[] = {0, 9'999, 10'000, 1'999'999, 2'000'000, 5'000'000};
  const std::int64_t compute[] = {100'000, 200'000, 300'000, 400'000, 500'000, 600'000};
  for (int i = 0; i < 6; ++i) {
    st.recordWakeFromRT(lat[i], i >= 4, i == 5 ? 9U : 0U);
    st.recordComputeFromRT(compute[i]);
    if (i % 2 == 0) st.recordReceiveDeadlineMissFromRT();
    st.updateFromRT();
  }
  const TimingSnapshot s = st.snapshotFromNonRT();
  EXPECT_EQ(s.cycles, 6U);
  EXPECT_EQ(s.publications, 6U);
  EXPECT_EQ(s.wake_latency.count, 6U);
  EXPECT_EQ(s.wake_latency.min_ns, 0);
  EXPECT_EQ(s.wake_latency.max_ns, 5'000'000);
  EXPECT_EQ(s.wake_latency.sum_ns, 0 + 9'999 + 10'000 + 1'999'999 + 2'000'000 + 5'000'000);
  EXPECT_DOUBLE_EQ(s.wake_latency.mean_ns(), 9'019'998.0 / 6.0);
  EXPECT_EQ(s.compute_time.min_ns, 100'000);
  EXPECT_EQ(s.compute_time.max_ns, 600'000);
  EXPECT_DOUBLE_EQ(s.compute_time.mean_ns(), 350'000.0);
  const LatencyHistogram& h = s.wake_latency_histogram;
  EXPECT_EQ(h.bins[0], 2U);    // 0 and 9.999 us
  EXPECT_EQ(h.bins[1], 1U);    // 10 us exactly
  EXPECT_EQ(h.bins[199], 1U);  // 1999.999 us
  EXPECT_EQ(h.overflow, 2U);   // 2000 us and 5000 us
  EXPECT_EQ(h.total(), 6U);
  EXPECT_EQ(s.receive_deadline_misses, 3U);
  EXPECT_EQ(s.overruns, 2U);
  EXPECT_EQ(s.missed_cycles, 9U);
}

TEST(TimingStats, NegativeLatencyGoesIntoTheFirstBin) {
  LatencyHistogram h;
  h.add(-5);
  EXPECT_EQ(h.bins[0], 1U);
}

TEST(TimingStats, RecordedButUnpublishedIsInvisible) {
  TimingStats st(kPeriod);
  st.recordWakeFromRT(1000);
  EXPECT_EQ(st.snapshotFromNonRT().cycles, 0U);
  st.updateFromRT();
  EXPECT_EQ(st.snapshotFromNonRT().cycles, 1U);
}

TEST(LatencyHistogram, QuantileUpperBounds) {
  LatencyHistogram h;
  EXPECT_EQ(h.quantile_upper_bound_ns(0.5, 0), 0);
  for (int i = 0; i < 98; ++i) h.add(5'000);  // bin 0
  h.add(55'000);                              // bin 5
  h.add(3'000'000);                           // overflow
  const std::int64_t max = 3'000'000;
  EXPECT_EQ(h.quantile_upper_bound_ns(0.5, max), 10'000);
  EXPECT_EQ(h.quantile_upper_bound_ns(0.98, max), 10'000);
  EXPECT_EQ(h.quantile_upper_bound_ns(0.99, max), 60'000);
  EXPECT_EQ(h.quantile_upper_bound_ns(0.999, max), max);  // in overflow: the maximum bounds it
  EXPECT_EQ(h.quantile_upper_bound_ns(1.0, max), max);
  // Capped at the exact maximum when that is below the bin's upper edge.
  LatencyHistogram one;
  one.add(12'345);
  EXPECT_EQ(one.quantile_upper_bound_ns(0.5, 12'345), 12'345);
}

// The state after n cycles of the stress pattern below, computed independently.
constexpr std::int64_t latency_of(std::uint64_t i) { return static_cast<std::int64_t>(i % 250) * 10'000 + 5'000; }
constexpr std::int64_t compute_of(std::uint64_t i) { return static_cast<std::int64_t>(i % 17) * 1'000 + 100; }

TimingSnapshot expected_after(std::uint64_t n) {
  TimingSnapshot e;
  e.period_ns = kPeriod;
  e.cycles = n;
  e.publications = n;
  for (std::uint64_t i = 0; i < n; ++i) {
    e.wake_latency.add(latency_of(i));
    e.compute_time.add(compute_of(i));
    e.wake_latency_histogram.add(latency_of(i));
    if (i % 7 == 0) ++e.receive_deadline_misses;
    if (i % 11 == 0) {
      ++e.overruns;
      e.missed_cycles += i % 3;
    }
  }
  return e;
}

bool same(const TimingSnapshot& a, const TimingSnapshot& b) {
  auto eq = [](const pkmd::rt::DurationStats& x, const pkmd::rt::DurationStats& y) {
    return x.count == y.count && x.min_ns == y.min_ns && x.max_ns == y.max_ns && x.sum_ns == y.sum_ns;
  };
  return a.period_ns == b.period_ns && a.cycles == b.cycles && a.publications == b.publications &&
         eq(a.wake_latency, b.wake_latency) && eq(a.compute_time, b.compute_time) &&
         a.wake_latency_histogram.bins == b.wake_latency_histogram.bins &&
         a.wake_latency_histogram.overflow == b.wake_latency_histogram.overflow &&
         a.receive_deadline_misses == b.receive_deadline_misses && a.overruns == b.overruns &&
         a.missed_cycles == b.missed_cycles;
}

TEST(TimingStats, ConcurrentSnapshotsAreNeverTorn) {
  constexpr std::uint64_t kCycles = 20'000;
  TimingStats st(kPeriod);
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> taken{0};  // snapshots the reader has taken
  std::thread rt([&] {                  // plays the RT thread, at full speed (no sleeping)
    for (std::uint64_t i = 0; i < kCycles; ++i) {
      // Halfway, wait for the reader's first snapshot: otherwise a scheduler that runs this
      // thread to the end first leaves the reader one (final) snapshot and nothing to check.
      if (i == kCycles / 2)
        while (taken.load(std::memory_order_acquire) == 0) std::this_thread::yield();
      st.recordWakeFromRT(latency_of(i), i % 11 == 0, i % 11 == 0 ? i % 3 : 0);
      st.recordComputeFromRT(compute_of(i));
      if (i % 7 == 0) st.recordReceiveDeadlineMissFromRT();
      st.updateFromRT();
    }
    done.store(true, std::memory_order_release);
  });
  // Every snapshot must be exactly the state after some whole number of cycles. Checking is
  // slower than publishing, so the snapshots are a sample: record them, verify afterwards.
  std::uint64_t snapshots = 0;
  std::uint64_t torn = 0;
  std::uint64_t last = 0;
  std::uint64_t backwards = 0;
  // Cumulative expected state, advanced as the snapshots' cycle counts grow.
  TimingSnapshot exp = expected_after(0);
  std::uint64_t exp_n = 0;
  while (!done.load(std::memory_order_acquire) || last < kCycles) {
    const TimingSnapshot s = st.snapshotFromNonRT();
    ++snapshots;
    taken.store(snapshots, std::memory_order_release);
    if (s.cycles < last) {
      ++backwards;
      continue;
    }
    last = s.cycles;
    while (exp_n < s.cycles) {  // advance the model incrementally: O(total) overall
      const std::uint64_t i = exp_n++;
      exp.cycles = exp_n;
      exp.publications = exp_n;
      exp.wake_latency.add(latency_of(i));
      exp.compute_time.add(compute_of(i));
      exp.wake_latency_histogram.add(latency_of(i));
      if (i % 7 == 0) ++exp.receive_deadline_misses;
      if (i % 11 == 0) {
        ++exp.overruns;
        exp.missed_cycles += i % 3;
      }
    }
    if (!same(s, exp)) ++torn;
  }
  rt.join();
  EXPECT_EQ(torn, 0U);
  EXPECT_EQ(backwards, 0U);
  EXPECT_GT(snapshots, 1U);
  EXPECT_TRUE(same(st.snapshotFromNonRT(), expected_after(kCycles)));
}

}  // namespace
