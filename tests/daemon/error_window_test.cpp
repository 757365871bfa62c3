// SPDX-License-Identifier: Apache-2.0
// ErrorWindow against a brute-force oracle: the peak-to-peak of every drive's error over the
// same cycles, computed from all samples kept in a plain vector.
#include "pkmd/daemon/error_window.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace pkmd::daemon {
namespace {

using Six = ErrorWindow::Six;

struct Sample {
  std::uint64_t cycle;
  Six e;
};

// Largest peak-to-peak of any drive over the samples with cycle in [from, to].
double brute_ripple(const std::vector<Sample>& all, std::uint64_t from, std::uint64_t to) {
  double r = 0.0;
  for (std::size_t j = 0; j < 6; ++j) {
    double lo = 1e300, hi = -1e300;
    for (const Sample& s : all)
      if (s.cycle >= from && s.cycle <= to) {
        lo = std::min(lo, s.e[j]);
        hi = std::max(hi, s.e[j]);
      }
    r = std::max(r, hi - lo);
  }
  return r;
}

TEST(ErrorWindow, SeededSweepMatchesTheBruteForcePeakToPeakOfTheSameCycles) {
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1e-4, 1e-4);
    const std::uint64_t window = 200, len = window / ErrorWindow::kBlocks;
    ErrorWindow w(window);
    std::vector<Sample> all;
    const std::uint64_t start = rng() % 1000;
    for (std::uint64_t c = start; c < start + 1500; ++c) {
      Sample s{c, {}};
      // A decaying ring plus noise: the kind of signal settle waits on.
      for (std::size_t j = 0; j < 6; ++j)
        s.e[j] = 1e-3 * std::exp(-0.004 * double(c - start)) *
                     std::sin(0.2 * static_cast<double>(c) + static_cast<double>(j)) +
                 u(rng);
      all.push_back(s);
      w.add(c, s.e);
      const std::uint64_t newest_block = c / len;
      const auto r = w.ripple();
      // The window's blocks before the newest are all seen from their first cycle.
      const bool whole =
          newest_block + 1 >= ErrorWindow::kBlocks && (newest_block + 1 - ErrorWindow::kBlocks) * len >= start;
      if (!whole) continue;
      ASSERT_TRUE(r.has_value()) << "seed " << seed << " cycle " << c;
      const double expected = brute_ripple(all, (newest_block + 1 - ErrorWindow::kBlocks) * len, c);
      ASSERT_DOUBLE_EQ(*r, expected) << "seed " << seed << " cycle " << c;
    }
  }
}

TEST(ErrorWindow, NoneUntilAWholeWindowAndAgainAfterAGap) {
  ErrorWindow w(100);  // 10 blocks of 10 cycles
  const Six e{};
  EXPECT_FALSE(w.ripple().has_value());
  for (std::uint64_t c = 0; c < 90; ++c) w.add(c, e);
  EXPECT_FALSE(w.ripple().has_value()) << "blocks 0..8 seen, the window's newest (9) not begun";
  w.add(90, e);
  EXPECT_TRUE(w.ripple().has_value()) << "the newest block may be partial";
  for (std::uint64_t c = 91; c < 120; ++c) w.add(c, e);
  ASSERT_TRUE(w.ripple().has_value());
  // Cycles 120..149 lost (a stalled supervisor): the window is broken until it is seen anew.
  for (std::uint64_t c = 150; c < 200; ++c) {
    w.add(c, e);
    EXPECT_FALSE(w.ripple().has_value()) << c;
  }
  for (std::uint64_t c = 200; c < 250; ++c) w.add(c, e);
  EXPECT_TRUE(w.ripple().has_value());
}

TEST(ErrorWindow, ASteadyErrorIsNoRippleAndAStepIsUntilItLeavesTheWindow) {
  ErrorWindow w(100);
  Six e;
  e.fill(60e-6);  // a payload held by kp alone: steady, not moving
  for (std::uint64_t c = 0; c < 300; ++c) w.add(c, e);
  ASSERT_TRUE(w.ripple().has_value());
  EXPECT_EQ(*w.ripple(), 0.0);
  EXPECT_DOUBLE_EQ(w.newest_abs_max(), 60e-6);
  e[3] = -40e-6;  // one drive moves by 100 um
  w.add(300, e);
  EXPECT_DOUBLE_EQ(*w.ripple(), 100e-6);
  EXPECT_DOUBLE_EQ(w.newest_abs_max(), 60e-6);
  for (std::uint64_t c = 301; c < 410; ++c) w.add(c, e);
  EXPECT_EQ(*w.ripple(), 0.0) << "the step has left the window";
}

}  // namespace
}  // namespace pkmd::daemon
