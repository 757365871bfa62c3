// SPDX-License-Identifier: Apache-2.0
// The zero-phase low-pass: unity DC gain, no lag, -6 dB at the cut-off (twice -3 dB), the
// stop band far down, constants and straight lines unchanged to the ends.
#include "pkmd/identification/filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

namespace pkmd::ident {
namespace {

// Amplitude and phase [rad] of a sine of f after the filter, fitted in the interior.
std::pair<double, double> response(double f, double fc = 30, double fs = 2000) {
  const ZeroPhaseLowPass lp(fc, fs);
  const std::size_t n = 8000;
  std::vector<double> x(n);
  for (std::size_t k = 0; k < n; ++k) x[k] = std::sin(2 * std::numbers::pi * f * static_cast<double>(k) / fs);
  lp.apply(x);
  double s = 0, c = 0;
  std::size_t m = 0;
  for (std::size_t k = 2000; k < 6000; ++k, ++m) {
    const double ph = 2 * std::numbers::pi * f * static_cast<double>(k) / fs;
    s += x[k] * std::sin(ph);
    c += x[k] * std::cos(ph);
  }
  return {2 * std::hypot(s, c) / static_cast<double>(m), std::atan2(c, s)};
}

TEST(Filter, PassBandWithoutLag) {
  const auto [a, ph] = response(5.0);
  EXPECT_NEAR(a, 1.0, 1e-6);  // |H|^2 = 1 / (1 + (1/6)^8) = 1 - 6e-7
  EXPECT_NEAR(ph, 0.0, 1e-6);
  const auto [a10, ph10] = response(10.0);
  EXPECT_NEAR(a10, 1.0 / (1.0 + std::pow(10.0 / 30.0, 8)), 2e-4);
  EXPECT_NEAR(ph10, 0.0, 1e-6);
}

TEST(Filter, HalfAtTheCutOff) {
  const auto [a, ph] = response(30.0);
  EXPECT_NEAR(a, 0.5, 2e-3);
  EXPECT_NEAR(ph, 0.0, 1e-6);
}

TEST(Filter, StopBand) {
  EXPECT_LT(response(200.0).first, 1e-5);  // ~130 dB down in theory; the fit's floor here
}

TEST(Filter, ConstantsAndLinesPassToTheEnds) {
  const ZeroPhaseLowPass lp(30, 2000);
  std::vector<double> x(1000, 0.9), y(1000);
  for (std::size_t k = 0; k < y.size(); ++k) y[k] = 0.8 + 1e-4 * static_cast<double>(k);
  lp.apply(x);
  lp.apply(y);
  const std::size_t edge = static_cast<std::size_t>(lp.edge_samples());
  for (std::size_t k = 0; k < x.size(); ++k) {
    EXPECT_NEAR(x[k], 0.9, 1e-13);
    // A line: within 1e-6 of one sample's step beyond the edges, 1e-3 at the very ends (each
    // pass starts in the steady state of a constant, the reflection carries the slope).
    const double tol = (k >= edge && k + edge < y.size()) ? 1e-10 : 1e-7;
    EXPECT_NEAR(y[k], 0.8 + 1e-4 * static_cast<double>(k), tol) << k;
  }
  EXPECT_EQ(lp.edge_samples(), 267);  // 4 cut-off periods at 2 kHz
}

TEST(Filter, ShortInputsAndBadCutOffs) {
  const ZeroPhaseLowPass lp(30, 2000);
  std::vector<double> one{1.0}, two{1.0, 2.0};
  lp.apply(one);
  lp.apply(two);
  EXPECT_EQ(one[0], 1.0);
  EXPECT_TRUE(std::isfinite(two[1]));
  EXPECT_THROW(ZeroPhaseLowPass(0, 2000), std::invalid_argument);
  EXPECT_THROW(ZeroPhaseLowPass(950, 2000), std::invalid_argument);
  EXPECT_THROW(ZeroPhaseLowPass(std::nan(""), 2000), std::invalid_argument);
}

}  // namespace
}  // namespace pkmd::ident
