// SPDX-License-Identifier: Apache-2.0
// The browser test's judgements on made-up input: each must reject what a broken page or
// stream would give it, not only accept the good case.
#include "browser_checks.hpp"

#include <gtest/gtest.h>

namespace pkmd::web_test {
namespace {

TEST(WebBrowserChecks, LogStampReadsSpdlogsDefaultStampAsLocalTime) {
  const auto ms = log_stamp_ms("[2026-12-24 03:57:04.123] [pkmd] [error] FAULT: drive fault");
  ASSERT_TRUE(ms);
  std::tm tm{};
  tm.tm_year = 126;
  tm.tm_mon = 11;
  tm.tm_mday = 24;
  tm.tm_hour = 3;
  tm.tm_min = 57;
  tm.tm_sec = 4;
  tm.tm_isdst = -1;
  EXPECT_EQ(*ms, static_cast<long long>(::mktime(&tm)) * 1000 + 123);
  // A millisecond later is a millisecond later.
  EXPECT_EQ(*log_stamp_ms("[2026-12-24 03:57:04.124] x"), *ms + 1);
}

TEST(WebBrowserChecks, LogStampRefusesLinesWithoutAMillisecondStamp) {
  EXPECT_FALSE(log_stamp_ms("FAULT: drive fault"));                             // journal form: no stamp
  EXPECT_FALSE(log_stamp_ms("<3>FAULT: drive fault"));                          // sd-daemon priority prefix
  EXPECT_FALSE(log_stamp_ms("[2026-12-24 03:57:04] [pkmd] [error] FAULT"));     // no milliseconds
  EXPECT_FALSE(log_stamp_ms("[2026-12-24 03:57:04.12] [pkmd] [error] FAULT"));  // two digits
  EXPECT_FALSE(log_stamp_ms("[2026-13-24 03:57:04.123] x"));                    // month 13
  EXPECT_FALSE(log_stamp_ms(""));
}

TEST(WebBrowserChecks, LineWithFindsTheFirstLine) {
  const std::string log = "a\n[t] FAULT: one\n[t] FAULT: two\n";
  EXPECT_EQ(line_with(log, "FAULT:"), std::string("[t] FAULT: one"));
  EXPECT_FALSE(line_with(log, "nothing"));
}

TEST(WebBrowserChecks, SampleCountCompleteOnlyWithEverySampleAndAlignedCycles) {
  EXPECT_TRUE((SampleCount{101, 4000, 8000, 40}.complete()));
  EXPECT_FALSE((SampleCount{100, 4000, 8000, 40}.complete()));  // one lost
  EXPECT_FALSE((SampleCount{102, 4000, 8000, 40}.complete()));  // one twice
  EXPECT_FALSE((SampleCount{101, 4001, 8001, 40}.complete()));  // not multiples of d
  EXPECT_FALSE((SampleCount{1, 0, 0, 0}.complete()));           // no decimation
  EXPECT_EQ((SampleCount{101, 4000, 8000, 40}.expected()), 101);
}

Circle inclined_circle() {
  Circle c;
  c.centre = {0.0, 0.0, 0.8};
  c.radius = 0.15;
  c.e1 = Eigen::Vector3d::UnitX();
  c.e2 = {0.0, std::cos(std::numbers::pi / 4), std::sin(std::numbers::pi / 4)};
  return c;
}

std::vector<std::array<double, 4>> track_on(const Circle& c, double turns, int n, double radial_offset = 0,
                                            double plane_offset = 0) {
  std::vector<std::array<double, 4>> t;
  const Eigen::Vector3d nrm = c.e1.cross(c.e2);
  for (int i = 0; i < n; ++i) {
    const double phi = 2 * std::numbers::pi * turns * i / (n - 1);
    const Eigen::Vector3d p =
        c.centre + (c.radius + radial_offset) * (std::cos(phi) * c.e1 + std::sin(phi) * c.e2) + plane_offset * nrm;
    t.push_back({40.0 * i, p.x(), p.y(), p.z()});
  }
  return t;
}

TEST(WebBrowserChecks, FitTrackAcceptsTheInclinedCircleAndMeasuresTheSweep) {
  const Circle c = inclined_circle();
  const TrackFit f = fit_track(track_on(c, 1.16, 70), c, 0, 1e9);
  EXPECT_EQ(f.points, 70u);
  EXPECT_LT(f.max_radial, 1e-12);
  EXPECT_LT(f.max_plane, 1e-12);
  EXPECT_NEAR(f.swept, 2 * std::numbers::pi * 1.16, 1e-9);
  EXPECT_EQ(f.sectors, 12);
}

TEST(WebBrowserChecks, FitTrackSeesAWrongRadiusAPlaneOffsetAndAFlatProjection) {
  const Circle c = inclined_circle();
  EXPECT_NEAR(fit_track(track_on(c, 1, 50, 0.002), c, 0, 1e9).max_radial, 0.002, 1e-12);
  EXPECT_NEAR(fit_track(track_on(c, 1, 50, 0, 0.003), c, 0, 1e9).max_plane, 0.003, 1e-12);
  // The circle's x, y drawn in the floor plane (z held): off the inclined plane by up to
  // R sin(45 deg) = 106 mm.
  auto flat = track_on(c, 1, 50);
  for (auto& p : flat) p[3] = 0.8;
  EXPECT_GT(fit_track(flat, c, 0, 1e9).max_plane, 0.07);
  // The pose frozen at the centre (a page that never moves its platform).
  std::vector<std::array<double, 4>> still(50, {0.0, 0.0, 0.0, 0.8});
  for (std::size_t i = 0; i < still.size(); ++i) still[i][0] = 40.0 * static_cast<double>(i);
  const TrackFit s = fit_track(still, c, 0, 1e9);
  EXPECT_NEAR(s.max_radial, 0.15, 1e-12);
  EXPECT_EQ(s.swept, 0.0);
}

TEST(WebBrowserChecks, FitTrackCountsOnlyTheCyclesAskedAndAHalfTurnIsNotATurn) {
  const Circle c = inclined_circle();
  const auto t = track_on(c, 1, 101);  // cycles 0, 40, ..., 4000
  const TrackFit half = fit_track(t, c, 0, 2000);
  EXPECT_EQ(half.points, 51u);
  EXPECT_NEAR(half.swept, std::numbers::pi, 1e-9);
  EXPECT_LE(half.sectors, 7);
}

TEST(WebBrowserChecks, BannerLatencyTakesOutOnlyThePagesLagBeforeTheDispatch) {
  BannerLatency b;
  b.log_ms = 1000;
  b.received_ms = 1400;
  b.shown_ms = 1405;
  EXPECT_EQ(b.total(), 405);
  EXPECT_EQ(b.delivery(), 400);
  EXPECT_EQ(b.page(), 5);
  EXPECT_EQ(b.beyond_lag(), 405);        // no lag seen: all of it counts
  b.gaps = {{900, 1300}, {2000, 2500}};  // stalled 1000..1300 of the window; the later gap is outside
  EXPECT_EQ(b.stalled(), 300);
  EXPECT_EQ(b.beyond_lag(), 105);
  // The backlog and the stall overlap: the larger one counts, not their sum.
  b.backlog = 350;
  EXPECT_EQ(b.lag(), 350);
  EXPECT_EQ(b.beyond_lag(), 55);
  b.backlog = -3;  // dispatched "before" it was made: the stamps' rounding
  EXPECT_EQ(b.lag(), 300);
  // A stall after the dispatch (the page's own reaction) is never taken out.
  b.gaps = {{1400, 1800}};
  b.backlog = 0;
  b.shown_ms = 1800;
  EXPECT_EQ(b.stalled(), 0);
  EXPECT_EQ(b.beyond_lag(), 800);
}

TEST(WebBrowserChecks, CpuPressureReadsATotalThatGrowsOrIsAbsent) {
  const auto a = cpu_pressure_total_us();
  if (!a) GTEST_SKIP() << "no /proc/pressure/cpu on this kernel";
  EXPECT_GE(*a, 0);
  const auto b = cpu_pressure_total_us();
  ASSERT_TRUE(b);
  EXPECT_GE(*b, *a);
}

}  // namespace
}  // namespace pkmd::web_test
