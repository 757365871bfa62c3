// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/gain_design.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

using namespace pkmd;

// The designed gains meet the stated crossover and phase margin, read back by an
// independent frequency sweep of the loop (not by the design's own algebra).
TEST(GainDesign, PdMeetsCrossoverAndPhaseMargin) {
  for (double bw : {20.0, 40.0, 60.0}) {
    for (double pm : {40.0, 50.0, 60.0}) {
      LoopDesign d;
      d.bandwidth_hz = bw;
      d.phase_margin_deg = pm;
      const PidGains g = design_gains(d, 0.0);
      EXPECT_GT(g.kp, 0);
      EXPECT_GT(g.kd, 0);
      const LoopMargins m = loop_margins(d, g, 1.0);
      EXPECT_NEAR(m.crossover_hz, bw, 0.1) << bw << " " << pm;
      EXPECT_NEAR(m.phase_margin_deg, pm, 0.5) << bw << " " << pm;
      EXPECT_GT(m.gain_margin_db, 3.0);
    }
  }
}

TEST(GainDesign, PidMeetsCrossoverAndPhaseMargin) {
  LoopDesign d;
  const double ratio = 40;
  const PidGains g = design_gains(d, ratio);
  EXPECT_NEAR(g.ki / g.kp, 2 * std::numbers::pi * d.bandwidth_hz / ratio, 1e-9);
  const LoopMargins m = loop_margins(d, g, 1.0);
  EXPECT_NEAR(m.crossover_hz, d.bandwidth_hz, 0.1);
  EXPECT_NEAR(m.phase_margin_deg, d.phase_margin_deg, 0.5);
}

// |L(j w_c)| = 1 and arg L = PM - 180 deg, evaluated at w_c directly.
TEST(GainDesign, OpenLoopAtCrossoverIsExact) {
  LoopDesign d;
  const PidGains g = design_gains(d, 0.0);
  const double wc = 2 * std::numbers::pi * d.bandwidth_hz;
  const auto L = open_loop(d, g, 1.0, wc);
  EXPECT_NEAR(std::abs(L), 1.0, 1e-9);
  EXPECT_NEAR(std::arg(L) * 180 / std::numbers::pi, d.phase_margin_deg - 180.0, 1e-6);
}

// More loop gain than designed (a nominal inertia above the true one) moves the crossover
// up and eats the margin: why m_nom must not exceed the lightest modal inertia.
TEST(GainDesign, ExcessLoopGainErodesMargins) {
  LoopDesign d;
  const PidGains g = design_gains(d, 0.0);
  const LoopMargins nominal = loop_margins(d, g, 1.0), heavy = loop_margins(d, g, 3.6);
  EXPECT_GT(heavy.crossover_hz, 2.5 * nominal.crossover_hz);
  EXPECT_LT(heavy.phase_margin_deg, nominal.phase_margin_deg - 15.0);
  EXPECT_LT(heavy.gain_margin_db, nominal.gain_margin_db - 10.0);
}

namespace {
// The loop of one drive stepped in the time domain, independently of the frequency sweep:
// a mass m_eff = m_ctrl / ratio driven by the force of the previous cycle (synchronous
// drives), held over the period (exact for a double integrator); the controller sees the
// position sampled each cycle and differentiates it through the first-order filter.
// Returns max |x| over the last 0.1 s after 1.5 s, from an initial offset of 1 mm.
double simulated_residual(const LoopDesign& d, const PidGains& g, double ratio) {
  const double T = d.period, m_ctrl = 1.0, m_eff = m_ctrl / ratio;
  const double alpha = 1.0 - std::exp(-2.0 * std::numbers::pi * d.velocity_filter_hz * T);
  double x = 1e-3, v = 0, x_prev = x, v_est = 0, integral = 0, force_pending = 0, residual = 0;
  const int n = static_cast<int>(1.6 / T);
  for (int k = 0; k < n; ++k) {
    const double force = force_pending;  // commanded last cycle, active now
    v_est += alpha * ((x - x_prev) / T - v_est);
    x_prev = x;
    const double e = -x;
    integral += e * T;
    force_pending = m_ctrl * (g.kp * e + g.ki * integral - g.kd * v_est);
    const double a = force / m_eff;
    x += v * T + 0.5 * a * T * T;
    v += a * T;
    if (k * T > 1.5) residual = std::max(residual, std::abs(x));
    if (!std::isfinite(x) || std::abs(x) > 1.0) return 1.0;  // diverged
  }
  return residual;
}
}  // namespace

// instability() says "stable" exactly where the time-domain loop settles: for PD and PID
// gains of the design, from a heavy mode (ratio 0.1) to 30 times the loop gain. Ratios near
// the stability limit (the 14 dB gain margin: 5x) are left out, where the sweep's
// continuous-delay model and the sampled loop may differ by a little.
TEST(GainDesign, InstabilityAgreesWithATimeDomainSimulationOfTheLoop) {
  for (double integral : {0.0, 40.0, 6.0}) {
    LoopDesign d;
    const PidGains g = design_gains(d, integral);
    for (double ratio : {0.1, 0.3, 1.0, 2.0, 3.0, 8.0, 15.0, 30.0}) {
      const double residual = simulated_residual(d, g, ratio);
      const bool settles = residual < 1e-6;  // 1 mm decayed below 1 um
      const bool diverges = residual > 1e-3;
      ASSERT_TRUE(settles || diverges) << "ratio " << ratio << ": residual " << residual;
      EXPECT_EQ(instability(d, g, ratio).empty(), settles)
          << "integral " << integral << ", ratio " << ratio << ": " << instability(d, g, ratio);
    }
  }
}

// The same agreement for the config's design (60 Hz, 50 deg at 2 kHz) and its integral
// ratios: the decoupled mode's 6 is stable from 0.18x to 3.8x the loop gain, the 40 of the
// constant-gain modes from 0.03x; ratios near those limits are left out.
TEST(GainDesign, TheConfiguredDesignIsStableWhereTheTimeDomainLoopSettles) {
  LoopDesign d;
  d.bandwidth_hz = 60.0;
  for (double integral : {0.0, 40.0, 6.0}) {
    const PidGains g = design_gains(d, integral);
    for (double ratio : {0.1, 0.5, 1.0, 2.0, 8.0, 30.0}) {
      if (integral == 0.0 && ratio == 0.1) continue;  // a PD settles at 0.1 but slower than the 1.5 s window
      const double residual = simulated_residual(d, g, ratio);
      const bool settles = residual<1e-6, diverges = residual> 1e-3;
      ASSERT_TRUE(settles || diverges) << "integral " << integral << ", ratio " << ratio << ": residual " << residual;
      EXPECT_EQ(instability(d, g, ratio).empty(), settles)
          << "integral " << integral << ", ratio " << ratio << ": " << instability(d, g, ratio);
    }
  }
}

TEST(GainDesign, InstabilitySaysWhy) {
  LoopDesign d;
  const PidGains g = design_gains(d, 0.0);
  EXPECT_EQ(instability(d, g, 1.0), "");
  EXPECT_NE(instability(d, g, 8.0).find("unstable: phase margin"), std::string::npos) << instability(d, g, 8.0);
  PidGains huge = g;
  huge.kp *= 1e4;
  EXPECT_NE(instability(d, huge, 1.0).find("Nyquist"), std::string::npos) << instability(d, huge, 1.0);
  // Soft is not unstable: a loop far below the design (crossover under the sweep's 0.5 Hz).
  PidGains soft = g;
  soft.kp = 1.0;
  soft.kd = 1.0;
  EXPECT_EQ(instability(d, soft, 1.0), "");
}

// Without delay (command_delay 0) a PD's phase never reaches -180 deg below Nyquist: its gain
// margin is infinite, and the loop stable. Before, the margin read 0 dB and instability()
// called the rule's own gains unstable.
TEST(GainDesign, ALoopWhosePhaseNeverReachesMinus180HasAnInfiniteGainMargin) {
  LoopDesign d;
  d.bandwidth_hz = 60.0;
  d.delay_periods = 0.0;
  const PidGains g = design_gains(d, 0.0);
  const LoopMargins m = loop_margins(d, g, 1.0);
  EXPECT_NEAR(m.crossover_hz, 60.0, 0.1);
  EXPECT_TRUE(std::isinf(m.gain_margin_db) && m.gain_margin_db > 0) << m.gain_margin_db;
  EXPECT_EQ(instability(d, g, 1.0), "");
}
