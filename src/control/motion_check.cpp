// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/motion_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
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
  // The limit itself where `limit` is the allowance of a motion that started beyond it; NaN: none.
  double configured = std::numeric_limits<double>::quiet_NaN();
  const char* quantity = nullptr;  // what `value` is, where the fault's name does not say it
  std::string note = {};           // appended in parentheses
};

// A limit a motion may start beyond: where a fault, a payload's sag or a hand left the machine,
// a move home must be possible. Beyond it, the motion is allowed as far as it started and, from
// then on, as far as it has come back; never further (a value may not grow past the limit
// again). `sense` +1: the value must stay at most the limit; -1: at least the limit.
class Allowance {
 public:
  Allowance() = default;
  Allowance(double limit, double sense) : limit_(limit), sense_(sense) {}
  // Whether v keeps within the allowance at this sample; the allowance follows it back in.
  bool admits(double v) {
    const double x = sense_ * v, lim = sense_ * limit_;
    if (first_) allowed_ = std::max(lim, x);
    first_ = false;
    // Rounding of a value that stays put is no growth (1e-12 relative).
    if (x > allowed_ + 1e-12 * std::max(1.0, std::abs(allowed_))) return false;
    allowed_ = std::max(lim, std::min(allowed_, x));
    return true;
  }
  // The bound in force: the limit, or where the motion has been beyond it.
  double allowed() const { return first_ ? limit_ : sense_ * allowed_; }
  double limit() const { return limit_; }

 private:
  double limit_ = 0.0, sense_ = 1.0, allowed_ = 0.0;
  bool first_ = true;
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
    s += std::string(": ") + (v.quantity != nullptr ? v.quantity : "") + (v.quantity != nullptr ? " " : "") + value +
         " " + v.unit + ", limit " + limit + " " + v.unit;
    if (!std::isnan(v.configured) && v.configured != v.limit) {
      // Started beyond the limit: the motion may come back, not go further than it has been.
      const auto [at, configured] = format_apart(v.limit, v.configured, 6);
      s += " (the motion started beyond the limit " + configured + " " + v.unit +
           ": it may come back, not go further than " + at + " " + v.unit + ")";
    }
  }
  if (!v.note.empty()) s += " (" + v.note + ")";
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
  // Every limit on where the machine is (pitch, stroke, cardan joints, conditioning) and on what
  // holding it there takes (drive force) as an Allowance: a motion that starts beyond one (a
  // fault or a hand left the machine there, PID's sag put it microns past the margin) can come
  // back, not go further. Speed, acceleration and continuity are not: the machine stands at
  // the start of every motion (it starts at the held pose, at rest).
  Allowance pitch_ok(kMaxPitch, +1.0), rcond_ok(rcond_min, -1.0), force_ok[kNumStruts], q_lo_ok[kNumStruts],
      q_hi_ok[kNumStruts], sigma_ok[kNumStruts];
  for (int j = 0; j < kNumStruts; ++j) {
    force_ok[j] = Allowance(lim.max_strut_force, +1.0);
    q_lo_ok[j] = Allowance(q_lo, -1.0);
    q_hi_ok[j] = Allowance(q_hi, +1.0);
    sigma_ok[j] = Allowance(sigma_min, -1.0);
  }
  // A refusal by an Allowance: the bound it broke, and the limit when that was farther out.
  const auto beyond = [](MotionFault f, int j, double v, const Allowance& a, const char* unit, double scale = 1.0) {
    return Violation{f, j, v * scale, a.allowed() * scale, unit, a.limit() * scale};
  };
  // The drive force is a budget, not a place: moving at all takes more than standing (friction
  // breaks away, the masses accelerate), so a motion that starts where holding the machine
  // already takes more than the budget could never start under it. For such a strut the force
  // holding the machine (gravity, at rest) is the Allowance, and the total is judged against
  // the drive's peak force, the budget's 1 / kForceBudget (what the drive has at all).
  bool held_beyond[kNumStruts] = {};
  const double peak_force = lim.max_strut_force / kForceBudget;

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
    if (!pitch_ok.admits(pitch))
      return refuse(beyond(MotionFault::pitch, -1, pitch, pitch_ok, "deg", 180.0 / std::numbers::pi));
    inverse_kinematics(model, s.pose, ik);
    for (int j = 0; j < kNumStruts; ++j) {
      const double q = ik.q(j);
      if (std::abs(q - s.q(j)) > 1e-9) return refuse({MotionFault::inconsistent, j, s.q(j), q, "m"});
      fig.q_min(j) = std::min(fig.q_min(j), q);
      fig.q_max(j) = std::max(fig.q_max(j), q);
      if (!q_lo_ok[j].admits(q)) return refuse(beyond(MotionFault::stroke_below_min, j, q, q_lo_ok[j], "m"));
      if (!q_hi_ok[j].admits(q)) return refuse(beyond(MotionFault::stroke_above_max, j, q, q_hi_ok[j], "m"));
      const double sigma = ik.u[j].cross(m.first_axes[j]).norm();
      fig.min_sigma = std::min(fig.min_sigma, sigma);
      if (!sigma_ok[j].admits(sigma))
        return refuse(beyond(MotionFault::cardan_singular, j, sigma, sigma_ok[j], "(sigma)"));
    }
    const Mat6 Jq = actuator_jacobian(ik);
    // Factorised whatever its conditioning (the forces below need it), judged by the allowance;
    // an exactly singular J_q has rcond 0, which no allowance admits (rcond_min > 0).
    const KinStatus js = as.compute(Jq, 0.0);
    fig.min_rcond = std::min(fig.min_rcond, as.rcond());
    if (js != KinStatus::ok || !std::isfinite(as.rcond()) || !(as.rcond() > 0.0) || !rcond_ok.admits(as.rcond()))
      return refuse(beyond(MotionFault::jacobian_singular, -1, as.rcond(), rcond_ok, "(rcond)"));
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
      // Holding the machine where it is (gravity, at rest): at the start, and then only for a
      // motion that started beyond the budget.
      StrutVec holding = StrutVec::Zero();
      bool have_holding = false;
      for (int j = 0; j < kNumStruts; ++j) {
        const double qd = s.q_dot(j);
        // Coulomb friction only while moving: at rest it is whatever holds the strut.
        const double coulomb = qd > 0.0 ? fr.coulomb : (qd < 0.0 ? -fr.coulomb : 0.0);
        const double force = std::abs(f(j) + coulomb + fr.viscous * qd);
        fig.force_max(j) = std::max(fig.force_max(j), force);
        if (!have_holding && (k == 0 || held_beyond[j])) {
          holding = as.strut_forces(gravity_force(model, ik)).cwiseAbs();
          have_holding = true;
        }
        if (k == 0) held_beyond[j] = holding(j) > lim.max_strut_force;
        if (!held_beyond[j]) {
          if (force > lim.max_strut_force)
            return refuse({MotionFault::strut_force, j, force, lim.max_strut_force, "N"});
          continue;
        }
        if (!force_ok[j].admits(holding(j))) {
          Violation v = beyond(MotionFault::strut_force, j, holding(j), force_ok[j], "N");
          v.quantity = "holding the machine takes";
          return refuse(v);
        }
        if (force > peak_force) {
          Violation v{MotionFault::strut_force, j, force, peak_force, "N"};
          v.note = "the drive's peak force: the motion started where holding the machine takes more than the " +
                   format_apart(lim.max_strut_force, 0.0, 6).first + " N budget";
          return refuse(v);
        }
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
