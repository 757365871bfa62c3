// SPDX-License-Identifier: Apache-2.0
#pragma once
// The zero-phase low-pass of identification's data preparation: a 4th-order Butterworth as
// two biquads (bilinear transform, pre-warped at the cut-off), run forward and then backward
// over the whole record (filtfilt). Zero phase: positions, their derivatives and the forces
// filtered alike stay aligned in time ("parallel filtering"), which a causal filter's lag
// (~10 ms at 30 Hz) would not allow. The magnitude is squared: |H(f)|^2 = 1 / (1 + (f/fc)^8),
// -6 dB at the cut-off, 1.5e-4 down from 1 at fc / 3.
#include <array>
#include <span>

namespace pkmd::ident {

struct Biquad {  // y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) x, unity DC gain
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
};

class ZeroPhaseLowPass {
 public:
  // cutoff_hz in (0, 0.45 rate_hz), both finite: throws std::invalid_argument otherwise.
  ZeroPhaseLowPass(double cutoff_hz, double rate_hz);

  // Filters x in place (forward, then backward). The ends are extended by odd reflection
  // (2 x_0 - x_k) over pad_samples() and each pass starts in the steady state of its first
  // value, so that a constant passes unchanged, a straight line to 1e-4 of one sample's step
  // at the very ends (exactly in the interior), and the edge transient is small; the caller still drops edge_samples()
  // at each end. Allocates the padded copy.
  void apply(std::span<double> x) const;

  // Samples at each end whose value still carries the edge's transient: 4 cut-off periods
  // (4th-order Butterworth: the impulse response has decayed below 1e-3 of its peak).
  int edge_samples() const { return edge_; }
  int pad_samples() const { return pad_; }
  const std::array<Biquad, 2>& sections() const { return sections_; }
  double cutoff_hz() const { return cutoff_; }
  double rate_hz() const { return rate_; }

 private:
  std::array<Biquad, 2> sections_{};
  double cutoff_ = 0, rate_ = 0;
  int edge_ = 0, pad_ = 0;
};

}  // namespace pkmd::ident
