// SPDX-License-Identifier: Apache-2.0
#include "pkmd/identification/filter.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace pkmd::ident {

namespace {

// One pass of a biquad (transposed direct form II) over x, starting in the steady state of
// x[0] (output = input = x[0]: unity DC gain), so a constant start causes no transient.
template <class It>
void pass(const Biquad& s, It first, It last) {
  if (first == last) return;
  const double x0 = *first;
  double z2 = (s.b2 - s.a2) * x0;
  double z1 = (s.b1 - s.a1) * x0 + z2;
  for (It it = first; it != last; ++it) {
    const double x = *it;
    const double y = s.b0 * x + z1;
    z1 = s.b1 * x - s.a1 * y + z2;
    z2 = s.b2 * x - s.a2 * y;
    *it = y;
  }
}

}  // namespace

ZeroPhaseLowPass::ZeroPhaseLowPass(double cutoff_hz, double rate_hz) : cutoff_(cutoff_hz), rate_(rate_hz) {
  if (!std::isfinite(rate_hz) || !(rate_hz > 0) || !std::isfinite(cutoff_hz) || !(cutoff_hz > 0) ||
      !(cutoff_hz < 0.45 * rate_hz))
    throw std::invalid_argument("low-pass cut-off " + std::to_string(cutoff_hz) + " Hz is not in (0, 0.45 x " +
                                std::to_string(rate_hz) + " Hz)");
  // Butterworth poles of order 4: Q = 1 / (2 cos(pi/8)) and 1 / (2 cos(3 pi/8)). The RBJ
  // low-pass biquad is the bilinear transform pre-warped at w0, so the cascade is the digital
  // Butterworth with its -3 dB point exactly at the cut-off (per pass).
  const double w0 = 2.0 * std::numbers::pi * cutoff_hz / rate_hz;
  const double c = std::cos(w0), sn = std::sin(w0);
  const double q[2] = {1.0 / (2.0 * std::cos(std::numbers::pi / 8)), 1.0 / (2.0 * std::cos(3 * std::numbers::pi / 8))};
  for (int k = 0; k < 2; ++k) {
    const double alpha = sn / (2.0 * q[k]);
    const double a0 = 1.0 + alpha;
    Biquad& s = sections_[static_cast<std::size_t>(k)];
    s.b0 = (1.0 - c) / 2.0 / a0;
    s.b1 = (1.0 - c) / a0;
    s.b2 = s.b0;
    s.a1 = -2.0 * c / a0;
    s.a2 = (1.0 - alpha) / a0;
  }
  edge_ = static_cast<int>(std::ceil(4.0 * rate_hz / cutoff_hz));
  pad_ = edge_;
}

void ZeroPhaseLowPass::apply(std::span<double> x) const {
  const std::size_t n = x.size();
  if (n < 2) return;
  const std::size_t pad = std::min<std::size_t>(static_cast<std::size_t>(pad_), n - 1);
  std::vector<double> y(n + 2 * pad);
  for (std::size_t k = 0; k < pad; ++k) {
    y[pad - 1 - k] = 2.0 * x[0] - x[k + 1];          // odd reflection at the start
    y[pad + n + k] = 2.0 * x[n - 1] - x[n - 2 - k];  // and at the end
  }
  for (std::size_t k = 0; k < n; ++k) y[pad + k] = x[k];
  for (const Biquad& s : sections_) pass(s, y.begin(), y.end());
  for (const Biquad& s : sections_) pass(s, y.rbegin(), y.rend());
  for (std::size_t k = 0; k < n; ++k) x[k] = y[pad + k];
}

}  // namespace pkmd::ident
