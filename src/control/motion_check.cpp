// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/motion_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd {

const char* to_string(MotionFault f) {
  switch (f) {
    case MotionFault::none: return "ok";
    case MotionFault::bad_trajectory: return "bad trajectory";
    case MotionFault::non_finite: return "non-finite value";
    case MotionFault::inconsistent: return "strut length inconsistent with the pose";
    case MotionFault::too_long: return "motion longer than a motion may last";
    case MotionFault::stroke_below_min: return "strut shorter than its stroke limit";
    case MotionFault::stroke_above_max: return "strut longer than its stroke limit";
    case MotionFault::cardan_singular: return "strut too close to its first cardan axis";
    case MotionFault::jacobian_singular: return "too close to a singularity (rcond of J_q)";
    case MotionFault::strut_velocity: return "strut velocity too high";
    case MotionFault::strut_acceleration: return "strut acceleration too high";
    case MotionFault::strut_force: return "drive force too high";
    case MotionFault::discontinuity: return "desired strut motion jumps";
    case MotionFault::pitch: return "pitch |b| too close to 90 deg (a and c undefined there)";
  }
  return "unknown";
}

MotionLimits motion_limits_for(const Model& model) {
  const Machine& m = model.machine;
  MotionLimits lim;
  const double peak_force = m.drives.force_constant * m.drives.current_limit;  // [N]
  lim.max_strut_force = kForceBudget * peak_force;
  IkData<double> ik;
  inverse_kinematics(model, m.home_pose, ik);
  MassMatrixData<double> md;
  Mat6 M;
  mass_matrix(model, ik, md, M);
  ActuatorSpace as;
  as.compute(actuator_jacobian(ik), 0.0);
  const double m_eff = as.mass_matrix(M).diagonal().maxCoeff();  // [kg]
  if (std::isfinite(m_eff) && m_eff > 0.0) lim.max_strut_acceleration = lim.max_strut_force / m_eff;
  lim.min_cardan_sigma = 2.0 * m.min_cardan_sigma;
  lim.min_jacobian_rcond = 2.0 * m.min_jacobian_rcond;
  return lim;
}

namespace {

struct Violation {
  MotionFault fault;
  int strut;
  double value, limit;
  const char* unit;
};

std::string describe(const Violation& v, double t, const Pose& p) {
  char buf[512];
  int n = std::snprintf(buf, sizeof buf,
                        "motion refused at t = %.4f s, pose [%.4f, %.4f, %.4f m, %.4f, %.4f, %.4f rad]: %s", t, p(0),
                        p(1), p(2), p(3), p(4), p(5), to_string(v.fault));
  if (n < 0) return "motion refused";
  std::string s(buf);
  if (v.strut >= 0) s += ", strut " + std::to_string(v.strut + 1);  // 1..6, as drives are named
  if (v.unit != nullptr) {
    const auto [value, limit] = format_apart(v.value, v.limit, 6);
    s += ": " + value + " " + v.unit + ", limit " + limit + " " + v.unit;
  }
  return s;
}

}  // namespace

MotionCheckResult check_motion(const Model& model, const Trajectory& traj, const MotionLimits& lim,
                               const KeepAlive& keep_alive) {
  MotionCheckResult res;
  const Machine& m = model.machine;
  const double T = traj.duration();
  const double dt = lim.sample_period;
  if (!std::isfinite(T) || T < 0.0 || !std::isfinite(dt) || dt <= 0.0) {
    res.fault = MotionFault::bad_trajectory;
    res.message = "motion refused: duration must be finite and >= 0 s, sample period finite and > 0 s";
    return res;
  }
  if (!(T <= lim.max_duration)) {
    res.fault = MotionFault::too_long;
    res.value = T;
    res.limit = lim.max_duration;
    const auto [value, limit] = format_apart(T, lim.max_duration);
    res.message = "motion refused: " + value + " s long, more than the " + limit + " s a motion may last (split it)";
    return res;
  }
  // Bounded before the first sample, whatever the limits: the supervisor answers no one
  // while it checks.
  if (!(T / dt < static_cast<double>(kMaxCheckSamples))) {
    res.fault = MotionFault::bad_trajectory;
    res.message = "motion refused: checking " + format_apart(T, 0.0).first + " s every " + format_apart(dt, 0.0).first +
                  " s would take " + format_apart(std::ceil(T / dt) + 1.0, 0.0, 10).first + " samples, more than the " +
                  std::to_string(kMaxCheckSamples) + " a check may take";
    return res;
  }
  const double q_lo = m.stroke_min + lim.stroke_margin;
  const double q_hi = m.stroke_max - lim.stroke_margin;
  const double sigma_min = std::max(lim.min_cardan_sigma, m.min_cardan_sigma);
  const double rcond_min = std::max(lim.min_jacobian_rcond, m.min_jacobian_rcond);
  const Friction& fr = m.drives.friction;
  // Continuity tolerances: one encoder count in position (a smaller jump is invisible to
  // the loop); in velocity one cycle of full acceleration.
  const double tol_q = std::max(m.drives.encoder_resolution, 1e-9);
  const double tol_v = lim.max_strut_acceleration * dt;

  const long n = static_cast<long>(std::ceil(T / dt));  // samples at 0, dt, ..., then T
  TrajectorySample s, prev;
  IkData<double> ik;
  ActuatorSpace as;
  MotionFigures& fig = res.figures;
  double t_prev = 0.0;
  // |beta| allowed: kMaxPitch, or where a motion from beyond it (a fault or a hand left the
  // machine there) has been since it started, so that it can come back but not go further.
  double pitch_allowed = -1.0;

  for (long k = 0; k <= n; ++k) {
    const double t = std::min(static_cast<double>(k) * dt, T);
    traj.sample(t, s);
    ++fig.samples;
    if (keep_alive && k % kKeepAliveSamples == kKeepAliveSamples - 1) keep_alive();
    auto refuse = [&](const Violation& v) {
      res.fault = v.fault;
      res.strut = v.strut;
      res.time = t;
      res.pose = s.pose;
      res.value = v.value;
      res.limit = v.limit;
      res.message = describe(v, t, s.pose);
      return res;
    };
    if (!s.pose.allFinite() || !s.twist.allFinite() || !s.accel.allFinite() || !s.q.allFinite() ||
        !s.q_dot.allFinite() || !s.q_ddot.allFinite())
      return refuse({MotionFault::non_finite, -1, 0.0, 0.0, nullptr});
    const double pitch = std::abs(s.pose(4));
    if (pitch_allowed < 0.0) pitch_allowed = std::max(kMaxPitch, pitch);
    if (pitch > pitch_allowed) {
      constexpr double deg = 180.0 / std::numbers::pi;
      return refuse({MotionFault::pitch, -1, pitch * deg, pitch_allowed * deg, "deg"});
    }
    pitch_allowed = std::max(kMaxPitch, std::min(pitch_allowed, pitch));
    inverse_kinematics(model, s.pose, ik);
    for (int j = 0; j < kNumStruts; ++j) {
      const double q = ik.q(j);
      if (std::abs(q - s.q(j)) > 1e-9) return refuse({MotionFault::inconsistent, j, s.q(j), q, "m"});
      fig.q_min(j) = std::min(fig.q_min(j), q);
      fig.q_max(j) = std::max(fig.q_max(j), q);
      if (q < q_lo) return refuse({MotionFault::stroke_below_min, j, q, q_lo, "m"});
      if (q > q_hi) return refuse({MotionFault::stroke_above_max, j, q, q_hi, "m"});
      const double sigma = ik.u[j].cross(m.first_axes[j]).norm();
      fig.min_sigma = std::min(fig.min_sigma, sigma);
      if (sigma < sigma_min) return refuse({MotionFault::cardan_singular, j, sigma, sigma_min, "(sigma)"});
    }
    const Mat6 Jq = actuator_jacobian(ik);
    const KinStatus js = as.compute(Jq, rcond_min);
    fig.min_rcond = std::min(fig.min_rcond, as.rcond());
    if (js != KinStatus::ok) return refuse({MotionFault::jacobian_singular, -1, as.rcond(), rcond_min, "(rcond)"});
    for (int j = 0; j < kNumStruts; ++j) {
      const double v = std::abs(s.q_dot(j)), a = std::abs(s.q_ddot(j));
      fig.q_dot_max(j) = std::max(fig.q_dot_max(j), v);
      fig.q_ddot_max(j) = std::max(fig.q_ddot_max(j), a);
      if (v > lim.max_strut_velocity) return refuse({MotionFault::strut_velocity, j, v, lim.max_strut_velocity, "m/s"});
      if (a > lim.max_strut_acceleration)
        return refuse({MotionFault::strut_acceleration, j, a, lim.max_strut_acceleration, "m/s^2"});
    }
    if (lim.max_strut_force > 0.0) {
      const StrutVec f = as.strut_forces(inverse_dynamics(model, ik, s.twist, s.accel));
      for (int j = 0; j < kNumStruts; ++j) {
        const double qd = s.q_dot(j);
        // Coulomb friction only while moving: at rest it is whatever holds the strut.
        const double coulomb = qd > 0.0 ? fr.coulomb : (qd < 0.0 ? -fr.coulomb : 0.0);
        const double force = std::abs(f(j) + coulomb + fr.viscous * qd);
        fig.force_max(j) = std::max(fig.force_max(j), force);
        if (force > lim.max_strut_force) return refuse({MotionFault::strut_force, j, force, lim.max_strut_force, "N"});
      }
    }
    if (k > 0) {
      const double h = t - t_prev;
      for (int j = 0; j < kNumStruts; ++j) {
        const double dq = s.q(j) - prev.q(j) - 0.5 * h * (s.q_dot(j) + prev.q_dot(j));
        if (std::abs(dq) > tol_q) return refuse({MotionFault::discontinuity, j, std::abs(dq), tol_q, "m"});
        const double dv = s.q_dot(j) - prev.q_dot(j) - 0.5 * h * (s.q_ddot(j) + prev.q_ddot(j));
        if (std::abs(dv) > tol_v) return refuse({MotionFault::discontinuity, j, std::abs(dv), tol_v, "m/s"});
      }
    }
    prev = s;
    t_prev = t;
  }
  return res;
}

}  // namespace pkmd
