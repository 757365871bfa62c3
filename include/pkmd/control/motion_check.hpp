// SPDX-License-Identifier: Apache-2.0
#pragma once
// Strut-space validation of a whole trajectory before it starts (off the RT thread).
// The trajectory is sampled at a fixed period (the control period by default) plus its
// final instant. The first violation refuses the motion, with the reason, the time and
// the pose: a motion is refused up front, never clipped while it runs.
//
// Checked at every sample (strut index j = 0..5 as in model.md):
//   - finite values, and q equal to IK(pose) (a trajectory that is not self-consistent);
//   - stroke: stroke_min + margin <= q_j <= stroke_max - margin;
//   - cardan joints: sigma_j = |u_j x n_j| >= max(min_cardan_sigma, machine's);
//   - distance from singularity: rcond(J_q) >= max(min_jacobian_rcond, machine's), by
//     ActuatorSpace::compute, the factorisation the controller uses;
//   - |q_dot_j| and |q_ddot_j| within their limits;
//   - drive force: |J_q^-T Q(lambda, theta_dot, theta_ddot) + friction(q_dot)| within
//     max_strut_force (computed-force inverse dynamics with gravity, and the machine's
//     Coulomb + viscous friction), so the currents the motion needs exist;
//   - continuity between samples: q and q_dot must agree with the trapezoidal integral of
//     q_dot and q_ddot (a jump in q_d is a current spike, whatever its cause).
//
// A motion may start beyond a limit on where the machine is (a fault, a hand, or a payload's
// sag under PID left it there; a move home must be possible from any pose the machine can be
// enabled in): pitch, stroke, cardan sigma and rcond(J_q) are then allowed as far out as the
// first sample and, from then on, as far as the motion has come back, never further (a strut
// 7 um past the stroke margin may go home, not deeper; once back inside, the margin holds).
// The drive force likewise: for a strut that holding the machine at the start (gravity, at
// rest) already takes beyond max_strut_force, the holding force may not grow and the total is
// judged against the drive's peak (max_strut_force / kForceBudget), since moving at all takes
// more than standing. Speed, acceleration and continuity have no such allowance: every motion
// starts at rest.
#include <functional>
#include <string>

#include "pkmd/control/trajectory.hpp"

namespace pkmd {

// Defaults are those of the default machine: motion_limits_for(model) applies the same
// rules to any machine (drive peak force k_F I_peak = 100 N/A x 25 A = 2500 N).
struct MotionLimits {
  // [s]: every motion is checked in full before it starts, on the supervisor thread, at
  // about 4 ms of CPU per second of motion here (a trajectory file's own rate check as much
  // again): 120 s keeps both near half a second, inside the service's 2 s watchdog, pinged
  // every 0.5 s. Longer programs run as several motions.
  double max_duration = 120.0;
  // Kept from both stroke ends [m]: the controller's stroke fault sits at the hard limits,
  // so the plan keeps room for tracking error and for braking after a fault.
  double stroke_margin = 0.010;
  // [m/s]: the configuration has no bus voltage or back-EMF constant to derive it from;
  // 2 m/s is a conservative rating for a linear direct drive and twice the benchmark's
  // path speed (its struts reach 0.95 m/s).
  double max_strut_velocity = 2.0;
  // [m/s^2]: the force budget below spent on the largest effective drive inertia at
  // home, max_j (M_q)_jj = 23.0 kg: 1500 N / 23.0 kg = 65 m/s^2 (benchmark: 8.7 m/s^2).
  double max_strut_acceleration = 65.0;
  // [N]: 60 % of the peak force (kForceBudget), gravity and friction included, leaves
  // 40 % of the current for feedback against disturbances and model error (e.g. +20 %
  // payload). 0 or less disables the force check.
  double max_strut_force = 1500.0;
  // [-] sin of the angle between strut and first cardan axis; twice the machine's own
  // refusal threshold (0.05), so tracking error near it cannot trip the controller.
  double min_cardan_sigma = 0.10;
  // [-] reciprocal condition estimate of J_q (1-norm, as ActuatorSpace); twice the
  // machine's (1e-3), the same margin rule. Benchmark circle: >= 0.036.
  double min_jacobian_rcond = 2.0e-3;
  // Sampling period of the check [s]: the control period at 2 kHz.
  double sample_period = 0.5e-3;
};

// Most samples one check of a request may take (check_motion, a trajectory file's rate
// check), refused from the durations and periods before the first sample: at about 2 us a
// sample, a second of the supervisor. The defaults need 240,001 (120 s at 2 kHz) and at
// most 1,440,000 for a file (rows a check period apart).
inline constexpr long kMaxCheckSamples = 2'000'000;

// Called by a long check every kKeepAliveSamples samples (and rows): the daemon's supervisor
// checks a request on its own thread and uses it to ping systemd's watchdog and drain the
// RT side's telemetry, so that the longest check the limits allow (about 1.3 s of CPU here)
// never stalls either. Never called from the RT thread.
using KeepAlive = std::function<void()>;
inline constexpr long kKeepAliveSamples = 8192;

// Fraction of the drive's peak force k_F I_peak a planned motion may use.
inline constexpr double kForceBudget = 0.6;

// The limits above derived for `model` by the rules stated with each member (stroke
// margin, velocity and sample period are not machine-derived and keep their defaults).
MotionLimits motion_limits_for(const Model& model);

enum class MotionFault {
  none = 0,
  bad_trajectory,      // non-finite or negative duration, or a bad sample period
  non_finite,          // NaN/inf in a sample
  inconsistent,        // sample q differs from IK(sample pose)
  stroke_below_min,    // q_j < stroke_min + margin (and below where the motion started)
  stroke_above_max,    // q_j > stroke_max - margin (and above where the motion started)
  cardan_singular,     // sigma_j below its limit
  jacobian_singular,   // rcond(J_q) below its limit
  strut_velocity,      // |q_dot_j| too high
  strut_acceleration,  // |q_ddot_j| too high
  strut_force,         // |f_j| too high
  discontinuity,       // q_d or q_dot_d jumps between samples
  too_long,            // longer than MotionLimits::max_duration
  pitch                // |beta| beyond kMaxPitch (and beyond where the motion started)
};

const char* to_string(MotionFault f);

// Extremes over the samples checked (all of them when the motion is accepted).
struct MotionFigures {
  int samples = 0;
  StrutVec q_min = StrutVec::Constant(1e300);   // [m]
  StrutVec q_max = StrutVec::Constant(-1e300);  // [m]
  StrutVec q_dot_max = StrutVec::Zero();        // max |q_dot_j| [m/s]
  StrutVec q_ddot_max = StrutVec::Zero();       // max |q_ddot_j| [m/s^2]
  StrutVec force_max = StrutVec::Zero();        // max |f_j| incl. gravity, friction [N]
  double min_rcond = 1e300;                     // min rcond(J_q) [-]
  double min_sigma = 1e300;                     // min sigma over struts [-]
};

struct MotionCheckResult {
  MotionFault fault = MotionFault::none;
  int strut = -1;            // 0..5, or -1 when the fault is not a strut's (the message says 1..6)
  double time = 0.0;         // of the first violation [s]
  Pose pose = Pose::Zero();  // desired pose then [m, rad]
  double value = 0.0;        // the offending value, in the limit's unit
  double limit = 0.0;        // the limit it broke (the allowance, for a motion that started beyond it)
  std::string message;       // one line, with all of the above; empty when ok
  MotionFigures figures;

  bool ok() const noexcept { return fault == MotionFault::none; }
};

MotionCheckResult check_motion(const Model& model, const Trajectory& trajectory, const MotionLimits& limits = {},
                               const KeepAlive& keep_alive = {});

}  // namespace pkmd
