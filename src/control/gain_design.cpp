// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/gain_design.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>

namespace pkmd {
namespace {
using cd = std::complex<double>;
constexpr double kPi = std::numbers::pi;

// Velocity estimate over jw: the backward difference (1 - z^-1) / T through the controller's
// discrete first-order filter a / (1 - (1 - a) z^-1), a = 1 - exp(-w_f T), at z = e^(jwT),
// exactly as the controller computes it (a continuous 1 / (1 + jw / w_f) would put 0.32 ms of
// lag where the discrete filter at 500 Hz and 2 kHz has 0.13 ms).
cd velocity_path(const LoopDesign& d, double w) {
  const double T = d.period;
  if (!d.discrete_filter) return std::exp(cd(0, -w * T / 2)) / cd(1, w / (2 * kPi * d.velocity_filter_hz));
  const double a = 1.0 - std::exp(-2 * kPi * d.velocity_filter_hz * T);
  const cd z1 = std::exp(cd(0, -w * T));  // z^-1
  return ((1.0 - z1) / T) * (a / (1.0 - (1.0 - a) * z1)) / cd(0, w);
}
}  // namespace

std::complex<double> open_loop(const LoopDesign& d, const PidGains& g, double ratio, double w) {
  const cd jw(0, w);
  const cd C = g.kp + g.kd * jw * velocity_path(d, w) + g.ki / jw;
  return ratio * C * std::exp(-jw * (d.delay_periods * d.period)) / (jw * jw);
}

PidGains design_gains(const LoopDesign& d, double integral_ratio) {
  const bool integral = integral_ratio > 0;
  const double wc = 2 * kPi * d.bandwidth_hz;
  // Required controller value at w_c: L(j w_c) = -1 rotated by the phase margin, so
  // C = -(j w_c)^2 e^(j w_c tau) e^(j (PM - 180 deg)) = w_c^2 e^(j (PM + w_c tau)).
  const double phase = d.phase_margin_deg * kPi / 180 + wc * d.delay_periods * d.period;
  const cd Z = wc * wc * std::exp(cd(0, phase));
  const cd G = cd(0, wc) * velocity_path(d, wc);  // kd's coefficient
  // kp's coefficient: 1, or 1 - j (w_i / w_c) with ki = kp w_i for the PID.
  const double wi_over_wc = integral ? 1.0 / integral_ratio : 0.0;
  const cd P(1.0, -wi_over_wc);
  // Solve kp P + kd G = Z for real kp, kd (two real equations).
  const double det = P.real() * G.imag() - P.imag() * G.real();
  PidGains g;
  g.kp = (Z.real() * G.imag() - Z.imag() * G.real()) / det;
  g.kd = (P.real() * Z.imag() - P.imag() * Z.real()) / det;
  g.ki = integral ? g.kp * wc * wi_over_wc : 0.0;
  return g;
}

LoopMargins loop_margins(const LoopDesign& d, const PidGains& g, double ratio) {
  // The phase is taken unwrapped from its parts: arg L = arg C - w tau - pi, where C's real
  // part (kp plus the filtered derivative's in-phase share) stays positive, so arg C is
  // its principal value. std::arg of L itself would wrap at -180 deg.
  LoopMargins m;
  const double w_nyq = kPi / d.period;
  bool have_crossover = false, have_gm = false;
  double prev_mag = std::abs(open_loop(d, g, ratio, 2 * kPi * 0.5));
  for (double f = 0.5; 2 * kPi * f < w_nyq; f += 0.05) {
    const double w = 2 * kPi * f;
    const cd jw(0, w);
    const cd C = g.kp + g.kd * jw * velocity_path(d, w) + g.ki / jw;
    const double phase = std::arg(C) - w * d.delay_periods * d.period - kPi;
    const double mag = ratio * std::abs(C) / (w * w);
    if (!have_crossover && prev_mag >= 1.0 && mag < 1.0) {
      m.crossover_hz = f;
      m.phase_margin_deg = 180.0 + phase * 180.0 / kPi;
      have_crossover = true;
    }
    if (have_crossover && !have_gm && phase <= -kPi) {
      m.gain_margin_db = -20.0 * std::log10(mag);
      have_gm = true;
    }
    prev_mag = mag;
  }
  return m;
}

std::string instability(const LoopDesign& d, const PidGains& g, double ratio) {
  char b[160];
  const double f_nyq = 0.5 / d.period;
  if (std::abs(open_loop(d, g, ratio, 2 * kPi * 0.999 * f_nyq)) >= 1.0) {
    std::snprintf(b, sizeof b, "unstable: the loop gain is still above 1 at the Nyquist frequency (%.0f Hz)", f_nyq);
    return b;
  }
  const LoopMargins m = loop_margins(d, g, ratio);
  if (m.crossover_hz > 0 && (m.phase_margin_deg <= 0 || m.gain_margin_db <= 0)) {
    std::snprintf(b, sizeof b, "unstable: phase margin %.1f deg at the %.1f Hz crossover, gain margin %.1f dB",
                  m.phase_margin_deg, m.crossover_hz, m.gain_margin_db);
    return b;
  }
  return {};
}

}  // namespace pkmd
