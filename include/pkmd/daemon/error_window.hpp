// SPDX-License-Identifier: Apache-2.0
#pragma once
// Whether the machine has come to rest, from its following error: per drive the extremes of
// e = q_d - q over the last `window` cycles (kept as kBlocks blocks, so memory and work per
// sample are fixed). The ripple, the largest peak-to-peak of any drive's error over the
// window, is what `pkmctl settle` waits on: a machine still ringing from the last motion
// (the constant-gain modes' heaviest coupled mode rings at about 7 Hz) shows it, a machine
// at rest shows its encoder's quantisation. The steady error itself (a payload held by kp
// alone in the PD modes) is no sign of motion and does not count.
//
// Supervisor side, fed from the telemetry samples in cycle order; not for the RT thread
// (it would be allocation-free, but nothing there needs it).
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>

namespace pkmd::daemon {

class ErrorWindow {
 public:
  static constexpr std::size_t kBlocks = 10;
  static constexpr std::size_t kDrives = 6;
  using Six = std::array<double, kDrives>;

  // window_cycles: the span judged [cycles], rounded down to a multiple of kBlocks (at least
  // kBlocks).
  explicit ErrorWindow(std::uint64_t window_cycles) noexcept
      : block_len_(window_cycles / kBlocks > 0 ? window_cycles / kBlocks : 1) {}

  // The error of cycle `cycle` [m]. Cycles go forward; a gap (lost samples) leaves its blocks
  // empty, so the window is not whole again until it has been seen anew.
  void add(std::uint64_t cycle, const Six& e) noexcept {
    const std::uint64_t id = cycle / block_len_;
    Block& b = blocks_[id % kBlocks];
    if (!b.used || b.id != id) {
      b = Block{};
      b.used = true;
      b.id = id;
      b.first = cycle;
      b.lo.fill(std::numeric_limits<double>::infinity());
      b.hi.fill(-std::numeric_limits<double>::infinity());
    }
    for (std::size_t j = 0; j < kDrives; ++j) {
      if (e[j] < b.lo[j]) b.lo[j] = e[j];
      if (e[j] > b.hi[j]) b.hi[j] = e[j];
    }
    double m = 0.0;
    for (double x : e) m = x < 0 ? (-x > m ? -x : m) : (x > m ? x : m);
    newest_abs_ = m;
    newest_id_ = id;
    any_ = true;
  }

  // Largest peak-to-peak error of any drive over the last window [m]: the newest block (maybe
  // begun only) and the kBlocks - 1 before it, each of those seen whole. None until such a
  // window has been seen, and again after a gap until it has been seen anew.
  std::optional<double> ripple() const noexcept {
    if (!any_ || newest_id_ + 1 < kBlocks) return std::nullopt;
    Six lo, hi;
    lo.fill(std::numeric_limits<double>::infinity());
    hi.fill(-std::numeric_limits<double>::infinity());
    for (std::size_t k = 0; k < kBlocks; ++k) {
      const std::uint64_t id = newest_id_ - k;
      const Block& b = blocks_[id % kBlocks];
      // Every block but the newest must be whole: seen from its first cycle.
      if (!b.used || b.id != id || (k > 0 && b.first != id * block_len_)) return std::nullopt;
      for (std::size_t j = 0; j < kDrives; ++j) {
        if (b.lo[j] < lo[j]) lo[j] = b.lo[j];
        if (b.hi[j] > hi[j]) hi[j] = b.hi[j];
      }
    }
    double r = 0.0;
    for (std::size_t j = 0; j < kDrives; ++j)
      if (hi[j] - lo[j] > r) r = hi[j] - lo[j];
    return r;
  }

  // Largest |e| of the newest sample [m] (0 before any).
  double newest_abs_max() const noexcept { return newest_abs_; }

  // Forget everything (e.g. at a disable: the error of a disabled machine means nothing).
  void reset() noexcept { *this = ErrorWindow(block_len_ * kBlocks); }

 private:
  struct Block {
    bool used = false;
    std::uint64_t id = 0, first = 0;
    Six lo{}, hi{};
  };
  std::uint64_t block_len_;
  std::array<Block, kBlocks> blocks_{};
  std::uint64_t newest_id_ = 0;
  double newest_abs_ = 0.0;
  bool any_ = false;
};

}  // namespace pkmd::daemon
