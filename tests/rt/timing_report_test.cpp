// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/timing_report.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <string>

namespace {

using pkmd::rt::TimingReport;
using pkmd::rt::TimingStats;

TimingReport sample_report() {
  TimingStats st(500'000);
  for (int i = 0; i < 100; ++i) {
    st.recordWakeFromRT(i < 99 ? 12'000 : 2'500'000, i == 99, i == 99 ? 4U : 0U);
    st.recordComputeFromRT(80'000);
  }
  st.recordReceiveDeadlineMissFromRT();
  st.updateFromRT();
  return make_timing_report(st.snapshotFromNonRT());
}

TEST(TimingReport, ConvertsToMicroseconds) {
  const TimingReport r = sample_report();
  EXPECT_DOUBLE_EQ(r.period_us, 500.0);
  EXPECT_EQ(r.cycles, 100U);
  EXPECT_EQ(r.wake_latency.count, 100U);
  EXPECT_DOUBLE_EQ(r.wake_latency.min_us, 12.0);
  EXPECT_DOUBLE_EQ(r.wake_latency.max_us, 2500.0);
  EXPECT_DOUBLE_EQ(r.wake_latency.mean_us, (99 * 12.0 + 2500.0) / 100.0);
  EXPECT_DOUBLE_EQ(r.compute_time.mean_us, 80.0);
  EXPECT_DOUBLE_EQ(r.latency_p50_us, 20.0);
  EXPECT_DOUBLE_EQ(r.latency_p99_us, 20.0);
  EXPECT_DOUBLE_EQ(r.latency_p999_us, 2500.0);
  EXPECT_DOUBLE_EQ(r.histogram_bin_us, 10.0);
  EXPECT_DOUBLE_EQ(r.histogram_range_us, 2000.0);
  ASSERT_EQ(r.latency_histogram.size(), 1U);  // only non-empty bins
  EXPECT_DOUBLE_EQ(r.latency_histogram[0].lower_us, 10.0);
  EXPECT_DOUBLE_EQ(r.latency_histogram[0].upper_us, 20.0);
  EXPECT_EQ(r.latency_histogram[0].count, 99U);
  EXPECT_EQ(r.latency_overflow, 1U);
  EXPECT_EQ(r.receive_deadline_misses, 1U);
  EXPECT_EQ(r.overruns, 1U);
  EXPECT_EQ(r.missed_cycles, 4U);
}

TEST(TimingReport, TextNamesEveryFigureWithItsUnit) {
  const std::string t = format_timing_text(sample_report(), true);
  EXPECT_NE(t.find("cycles           100 at 2000.0 Hz (period 500.0 us)"), std::string::npos) << t;
  EXPECT_NE(t.find("wake-up latency"), std::string::npos) << t;
  EXPECT_NE(t.find("max    2500.0 us"), std::string::npos) << t;
  EXPECT_NE(t.find("p99 <= 20 us"), std::string::npos) << t;
  EXPECT_NE(t.find("compute time"), std::string::npos) << t;
  EXPECT_NE(t.find("receive deadline 1 missed"), std::string::npos) << t;
  EXPECT_NE(t.find("overruns         1 (4 cycles skipped)"), std::string::npos) << t;
  EXPECT_NE(t.find("10 -     20 us  99"), std::string::npos) << t;
  EXPECT_NE(t.find(">= 2000 us      1"), std::string::npos) << t;
}

TEST(TimingReport, TextOfAnEmptyRunSaysNoSamples) {
  const std::string t = format_timing_text(make_timing_report(TimingStats(500'000).snapshotFromNonRT()));
  EXPECT_NE(t.find("no samples"), std::string::npos) << t;
}

TEST(TimingReport, JsonRoundTrip) {
  const TimingReport r = sample_report();
  const nlohmann::json j = r;
  EXPECT_EQ(j.at("cycles").get<std::uint64_t>(), 100U);
  EXPECT_DOUBLE_EQ(j.at("wake_latency").at("max_us").get<double>(), 2500.0);
  EXPECT_EQ(j.at("latency_histogram").size(), 1U);
  const TimingReport back = nlohmann::json::parse(j.dump()).get<TimingReport>();
  EXPECT_EQ(format_timing_text(back, true), format_timing_text(r, true));
}

}  // namespace
