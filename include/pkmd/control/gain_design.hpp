// SPDX-License-Identifier: Apache-2.0
#pragma once
// The one tuning rule for every mode (issue: "the same design bandwidth and phase margin for
// both PD modes at their least favourable pose"): the loop of one drive is
//
//   L(jw) = (m_ctrl / m_eff) C(jw) e^(-jw tau) / (jw)^2,   C = kp + kd jw H_v(jw) [+ ki / jw]
//
// with tau = delay_periods T (1.5 T: one cycle of command delay of synchronous drives plus
// the zero-order hold) and H_v the velocity estimate as the controller computes it (the
// backward difference through the discrete first-order filter, evaluated at z = e^(jwT);
// the PD modes pass the desired motion through the same H_v, so it is the error's rate that
// H_v delays). kp, kd (and ki = kp w_c / integral_ratio) are
// solved so that at the
// design crossover w_c the loop has magnitude 1 and the stated phase margin, for
// m_ctrl = m_eff. In mode decoupled m_ctrl = M_q is exact at every pose; in modes pid and
// feedforward m_ctrl = m_nom is a constant, and the least favourable pose is where m_eff is
// smallest (the loop gain, hence the crossover, is highest there and the delay eats the
// margin), so m_nom is set to the smallest effective inertia of the workspace in use.
#include <complex>
#include <limits>
#include <string>

#include "pkmd/control/gains.hpp"

namespace pkmd {

struct LoopDesign {
  double bandwidth_hz = 40.0;       // crossover w_c / 2 pi [Hz]
  double phase_margin_deg = 50.0;   // at w_c [deg]
  double period = 5e-4;             // control period T [s]
  double velocity_filter_hz = 500;  // corner of the velocity filter [Hz]
  double delay_periods = 1.5;       // tau / T: encoder sample to the middle of the period the current acts [-]
  // false: the filter taken as a continuous first order (the rule before the sampled-loop
  // model, which the error budget's previous controller is designed by).
  bool discrete_filter = true;
};

// The gains meeting the design exactly at w_c: a PD for integral_ratio 0, else a PID whose
// integral corner ki / kp sits integral_ratio below w_c.
PidGains design_gains(const LoopDesign& d, double integral_ratio);

// Open-loop response L(jw) for gains g and inertia ratio m_ctrl/m_eff (1 = exact).
std::complex<double> open_loop(const LoopDesign& d, const PidGains& g, double inertia_ratio, double w);

struct LoopMargins {
  double crossover_hz = 0;      // first |L| = 1 crossing going up in frequency [Hz]
  double phase_margin_deg = 0;  // 180 + arg L there [deg]
  // -20 log10 |L| at the first -180 deg crossing [dB]; +infinity when the phase never gets
  // there below the Nyquist frequency (a loop without delay).
  double gain_margin_db = std::numeric_limits<double>::infinity();
};

// Margins by a dense frequency sweep (1 Hz .. Nyquist).
LoopMargins loop_margins(const LoopDesign& d, const PidGains& g, double inertia_ratio);

// Empty when the loop with gains g is stable at this inertia ratio: its gain falls below 1
// before the Nyquist frequency, with positive phase and gain margins (a loop softer than
// the sweep's 0.5 Hz passes: soft, not unstable). Otherwise why not, for an error message.
std::string instability(const LoopDesign& d, const PidGains& g, double inertia_ratio);

}  // namespace pkmd
