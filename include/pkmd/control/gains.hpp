// SPDX-License-Identifier: Apache-2.0
#pragma once
// Controller gains and limits: plain structs with defaults, filled once from YAML
// (control/controller_config.hpp) outside the cycle and swapped in whole.
//
// The PD/PID gains are acceleration-level: the correction they produce is an acceleration
// [m/s^2] per metre of error, turned into force by an inertia, a constant nominal one
// (pid, feedforward) or the pose-dependent M_q (decoupled). One set of numbers thus means
// the same loop for every mode when the inertia is right (control/gain_design.hpp).
#include <array>
#include <type_traits>
#include <utility>

#include "pkmd/common/types.hpp"
#include "pkmd/control/control_mode.hpp"

namespace pkmd {

struct PidGains {
  double kp = 0.0;  // [1/s^2]: acceleration per metre of position error
  double ki = 0.0;  // [1/s^3]: acceleration per metre-second of integrated error
  double kd = 0.0;  // [1/s]: acceleration per m/s of velocity error
};

// How the PD modes estimate the rate of the error e = q_d - q from the encoder.
enum class VelocityEstimate {
  // q_d' - H(q): the desired velocity as given against the measured one through H (backward
  // difference and first-order filter). H's lag (0.38 ms at 2 kHz, 500 Hz) makes the error's
  // rate read high by that lag times q'': a correction of kd x 0.38 ms x q'' that the PD must
  // fight with a position error (the mode pid always does this: the paper's baseline).
  measured,
  // H(q_d) - H(q) = H(e): the desired positions sampled with the encoders and passed through
  // the same H, so that the lags cancel and only the error's own rate remains.
  matched
};

struct ControllerGains {
  PidGains pid;                     // mode pid
  PidGains feedforward;             // mode feedforward (ki: integral action on the model's residual)
  PidGains decoupled;               // mode decoupled (likewise)
  double nominal_inertia = 20.0;    // m_nom [kg]: scales the pid and feedforward corrections
  double velocity_filter_hz = 500;  // corner of the first-order filter on the encoder difference [Hz]
  // Anti-windup: the integral's share of the correction, |ki int e|, is at most this [m/s^2]
  // on every drive (times the mode's inertia: the force it may carry).
  double integral_acceleration_limit = 60.0;
  // The controller's friction estimate, per drive (identified drive by drive; a plain array:
  // the gains travel in a wait-free ring, so they stay trivially copyable). Model modes.
  std::array<double, kNumStruts> friction_coulomb{15.0, 15.0, 15.0, 15.0, 15.0, 15.0};  // Coulomb [N]
  std::array<double, kNumStruts> friction_viscous{40.0, 40.0, 40.0, 40.0, 40.0, 40.0};  // viscous [N s/m]
  double friction_velocity = 2e-4;  // desired speed below which the Coulomb estimate is ramped [m/s]
  VelocityEstimate velocity_estimate = VelocityEstimate::matched;  // modes feedforward and decoupled
  // The model modes' f_ff is computed for the desired motion of the sample's instant and
  // extrapolated by this many periods, to the middle of the period in which its current acts
  // (1.5: synchronous drives apply it at the next SYNC and hold it for one period) [periods].
  // 0: f_ff of the sample's instant, acting 1.5 periods late.
  double feedforward_lead = 1.5;

  // The gains of mode m; null for a value outside the enum, never another mode's. No default:
  // a mode added without its gains is a compile error (-Wswitch, -Werror).
  const PidGains* of(ControlMode m) const noexcept {
    switch (m) {
      case ControlMode::pid: return &pid;
      case ControlMode::feedforward: return &feedforward;
      case ControlMode::decoupled: return &decoupled;
    }
    return nullptr;
  }
  PidGains* of(ControlMode m) noexcept { return const_cast<PidGains*>(std::as_const(*this).of(m)); }
};

static_assert(std::is_trivially_copyable_v<ControllerGains>, "the gains travel in a wait-free ring");

// Supervision thresholds: crossing one is a fault (the drives are disabled), never a clamp.
struct ControllerLimits {
  double following_error = 5e-3;  // max |q_d - q| per drive [m]
  double strut_velocity = 1.5;    // max |q'| measured [m/s]
  double stroke_margin = 0.0;     // measured q must stay in [min - margin, max + margin] [m]
  double encoder_jump = 2e-3;     // max |q_k - q_(k-1)| in one cycle [m] (4 m/s at 2 kHz)
  double current = 25.0;          // saturation of the command [A]
};

}  // namespace pkmd
