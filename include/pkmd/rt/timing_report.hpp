// SPDX-License-Identifier: Apache-2.0
#pragma once
// Off-RT presentation of the timing statistics: a JSON-able struct in microseconds (what the
// control socket's `stats` reply carries and pkmctl parses back), and a text rendering (what
// `pkmctl stats` prints and the log states at shutdown). Allocates freely: never call it on
// the RT thread, only on a snapshotFromNonRT() copy.
#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "pkmd/rt/timing_stats.hpp"

namespace pkmd::rt {

struct DurationReport {
  std::uint64_t count = 0;  // samples [1]
  double min_us = 0.0;      // [us]
  double mean_us = 0.0;     // [us]
  double max_us = 0.0;      // [us]
};

struct HistogramBinReport {
  double lower_us = 0.0;    // bin covers [lower, upper) [us]
  double upper_us = 0.0;    // [us]
  std::uint64_t count = 0;  // samples [1]
};

struct TimingReport {
  double period_us = 0.0;                             // configured period [us]
  std::uint64_t cycles = 0;                           // wake-ups [cycles]
  DurationReport wake_latency;                        // [us]
  DurationReport compute_time;                        // [us]
  double latency_p50_us = 0.0;                        // upper bound of the median latency [us]
  double latency_p99_us = 0.0;                        // upper bound of the 99th percentile [us]
  double latency_p999_us = 0.0;                       // upper bound of the 99.9th percentile [us]
  double histogram_bin_us = 0.0;                      // bin width [us]
  double histogram_range_us = 0.0;                    // upper end of the last bin [us]
  std::vector<HistogramBinReport> latency_histogram;  // non-empty bins only, ascending
  std::uint64_t latency_overflow = 0;                 // samples >= histogram_range_us [1]
  std::uint64_t receive_deadline_misses = 0;          // [cycles]
  std::uint64_t overruns = 0;                         // [cycles]
  std::uint64_t missed_cycles = 0;                    // [cycles]
};

TimingReport make_timing_report(const TimingSnapshot& s);

// Multi-line, aligned, units on every figure. With `histogram` the non-empty bins follow.
std::string format_timing_text(const TimingReport& r, bool histogram = false);

// nlohmann-json conversions (found by ADL): keys are the member names.
void to_json(nlohmann::json& j, const DurationReport& r);
void from_json(const nlohmann::json& j, DurationReport& r);
void to_json(nlohmann::json& j, const HistogramBinReport& r);
void from_json(const nlohmann::json& j, HistogramBinReport& r);
void to_json(nlohmann::json& j, const TimingReport& r);
void from_json(const nlohmann::json& j, TimingReport& r);

}  // namespace pkmd::rt
