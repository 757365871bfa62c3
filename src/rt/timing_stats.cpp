// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/timing_stats.hpp"

#include <cmath>

namespace pkmd::rt {

std::int64_t LatencyHistogram::quantile_upper_bound_ns(double q, std::int64_t max_ns) const noexcept {
  const std::uint64_t n = total();
  if (n == 0) return 0;
  if (!(q > 0.0)) q = 0.0;
  if (q > 1.0) q = 1.0;
  // Rank of the quantile sample, 1-based: the smallest r with r >= q * n (at least 1).
  auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(n)));
  if (rank == 0) rank = 1;
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i < kBins; ++i) {
    cumulative += bins[i];
    if (cumulative >= rank) {
      const std::int64_t edge = static_cast<std::int64_t>(i + 1) * kBinWidthNs;
      return edge < max_ns ? edge : max_ns;
    }
  }
  return max_ns;  // in the overflow bin: the maximum is the only bound known
}

}  // namespace pkmd::rt
