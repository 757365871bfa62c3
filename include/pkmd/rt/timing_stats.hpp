// SPDX-License-Identifier: Apache-2.0
#pragma once
// The loop's timing statistics, what a user of a real-time system reads first: wake-up
// latency (min/mean/max and a histogram), compute time, receive-deadline misses, overruns,
// missed cycles, cycles.
//
// Sides:
//   RT thread (one): record*FromRT() while the cycle runs, then updateFromRT() once a cycle to
//                    publish. No lock, no allocation, no syscall, no floating point; wait-free.
//   non-RT (any):    snapshotFromNonRT() copies the last published state (never torn: a
//                    seqlock, see seqlock.hpp). Formatting (timing_report.hpp) is done on the
//                    copy, off the RT thread.
//
// Histogram: linear, 10 us bins from 0 to 2000 us (200 bins) plus one overflow bin. Linear so
// that reading it needs no decoding and it compares directly with cyclictest's; 10 us is 2 %
// of the 500 us period; 2 ms covers four periods at 2 kHz, beyond which a wake-up is a
// missed-cycle event anyway (and the exact maximum is kept separately). 1.6 KiB, so
// publishing it every cycle costs about 200 word stores.
#include <array>
#include <cstddef>
#include <cstdint>

#include "pkmd/rt/seqlock.hpp"

namespace pkmd::rt {

// Min/mean/max of a duration, kept as integers so the RT side does no floating point and the
// mean is exact (sum / count).
struct DurationStats {
  std::uint64_t count = 0;  // samples [1]
  std::int64_t min_ns = 0;  // smallest sample; 0 while count == 0 [ns]
  std::int64_t max_ns = 0;  // largest sample; 0 while count == 0 [ns]
  std::int64_t sum_ns = 0;  // of all samples, for the mean [ns] (1 ms samples at 2 kHz overflow it after 146 years)

  void add(std::int64_t ns) noexcept {
    if (count == 0 || ns < min_ns) min_ns = ns;
    if (count == 0 || ns > max_ns) max_ns = ns;
    sum_ns += ns;
    ++count;
  }
  double mean_ns() const noexcept {
    return count == 0 ? 0.0 : static_cast<double>(sum_ns) / static_cast<double>(count);
  }
};

struct LatencyHistogram {
  static constexpr std::int64_t kBinWidthNs = 10'000;                          // [ns] = 10 us
  static constexpr std::size_t kBins = 200;                                    // [bins]
  static constexpr std::int64_t kRangeNs = kBinWidthNs * std::int64_t{kBins};  // [ns] = 2000 us

  std::array<std::uint64_t, kBins> bins{};  // bins[i]: samples in [i*10, (i+1)*10) us [1]
  std::uint64_t overflow = 0;               // samples >= 2000 us [1]

  void add(std::int64_t ns) noexcept {
    if (ns < 0) ns = 0;
    if (ns >= kRangeNs) {
      ++overflow;
    } else {
      ++bins[static_cast<std::size_t>(ns / kBinWidthNs)];
    }
  }
  std::uint64_t total() const noexcept {
    std::uint64_t t = overflow;
    for (std::uint64_t b : bins) t += b;
    return t;
  }
  // Upper bound of the q-quantile (0 < q <= 1) [ns]: the upper edge of the bin in which the
  // cumulative count reaches q * total, capped at `max_ns` (the exact maximum, which also
  // bounds a quantile falling into the overflow bin). 0 when empty.
  std::int64_t quantile_upper_bound_ns(double q, std::int64_t max_ns) const noexcept;
};

struct TimingSnapshot {
  std::int64_t period_ns = 0;                 // configured cycle period [ns]
  std::uint64_t cycles = 0;                   // wake-ups recorded [cycles]
  DurationStats wake_latency;                 // wake time - scheduled slot time [ns]
  DurationStats compute_time;                 // wake-up to commands sent [ns]
  LatencyHistogram wake_latency_histogram;    // of wake_latency
  std::uint64_t receive_deadline_misses = 0;  // cycles with a TPDO missing at the receive deadline [cycles]
  std::uint64_t overruns = 0;                 // cycles that started after their slot was due [cycles]
  std::uint64_t missed_cycles = 0;            // slots skipped by the overrun policy [cycles]
  std::uint64_t publications = 0;             // updateFromRT() calls since construction [1]
};

class TimingStats {
 public:
  explicit TimingStats(std::int64_t period_ns) noexcept : published_(initial(period_ns)), acc_(initial(period_ns)) {}

  // RT thread. One wake-up: its latency [ns], whether it was an overrun, and how many slots the
  // overrun policy skipped before it [cycles] (CycleTick's latency_ns, overrun, missed).
  void recordWakeFromRT(std::int64_t latency_ns, bool overrun = false, std::uint64_t missed = 0) noexcept {
    ++acc_.cycles;
    acc_.wake_latency.add(latency_ns);
    acc_.wake_latency_histogram.add(latency_ns);
    if (overrun) ++acc_.overruns;
    acc_.missed_cycles += missed;
  }
  // RT thread. The cycle's compute time [ns].
  void recordComputeFromRT(std::int64_t compute_ns) noexcept { acc_.compute_time.add(compute_ns); }
  // RT thread. The receive deadline passed with a TPDO missing (once per cycle at most).
  void recordReceiveDeadlineMissFromRT() noexcept { ++acc_.receive_deadline_misses; }

  // RT thread. Publish the state so far.
  void updateFromRT() noexcept {
    ++acc_.publications;
    published_.write(acc_);
  }

  // Any non-RT thread. The last published state, never torn.
  TimingSnapshot snapshotFromNonRT() const noexcept { return published_.read(); }

 private:
  static TimingSnapshot initial(std::int64_t period_ns) noexcept {
    TimingSnapshot s;
    s.period_ns = period_ns;
    return s;
  }
  Seqlock<TimingSnapshot> published_;
  TimingSnapshot acc_;  // RT thread's own
};

}  // namespace pkmd::rt
