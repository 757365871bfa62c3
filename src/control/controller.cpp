// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "pkmd/dynamics/inverse_dynamics.hpp"

namespace pkmd {

Controller::Controller(const Model& model, ControlMode mode, const ControllerGains& gains,
                       const ControllerLimits& limits, double period)
    : model_(model), mode_(mode), gains_(gains), limits_(limits), period_(period) {
  update_filter();
}

void Controller::update_filter() noexcept {
  filter_alpha_ = 1.0 - std::exp(-2.0 * std::numbers::pi * gains_.velocity_filter_hz * period_);
}

namespace {
// The inertia the correction is scaled by, and its inverse: a constant m_nom or M_q.
struct ScalarInertia {
  double m;
  StrutVec apply(const StrutVec& a) const noexcept { return m * a; }
  StrutVec solve(const StrutVec& f) const noexcept { return f / m; }
};
struct MatrixInertia {
  const Mat6& M;
  const Eigen::LDLT<Mat6>& ldlt;
  StrutVec apply(const StrutVec& a) const noexcept { return M * a; }
  StrutVec solve(const StrutVec& f) const noexcept { return ldlt.solve(f); }
};

StrutVec counts_to_q(const EncoderCounts& c, double res) {
  StrutVec q;
  for (int j = 0; j < kNumStruts; ++j) q(j) = static_cast<double>(c[j]) * res;
  return q;
}
}  // namespace

void Controller::set_mode(ControlMode m) noexcept {
  if (m == mode_) return;
  mode_ = m;
  integral_.setZero();
  preload_pending_ = have_last_;  // the next step takes over the last force (bumpless)
}

void Controller::set_model(const Model& m) noexcept {
  model_ = m;
  integral_.setZero();
  preload_pending_ = false;
}

void Controller::set_gains(const ControllerGains& g) noexcept {
  gains_ = g;
  update_filter();
  preload_pending_ = have_last_;  // new gains, the same force in the next step (bumpless)
}

// |ki int e| <= integral_acceleration_limit per drive: the bound on int e [m s] for gains g.
StrutVec Controller::integral_bound(const PidGains& g) const noexcept {
  const double b = g.ki > 0 ? gains_.integral_acceleration_limit / g.ki : 0.0;
  return StrutVec::Constant(b);
}

ControllerStatus Controller::reset(const EncoderCounts& counts, const Pose& pose_guess) {
  const StrutVec q = counts_to_q(counts, model_.machine.drives.encoder_resolution);
  pose_ = pose_guess;
  const FkResult fk = forward_kinematics(model_, q, pose_, ik_meas_);
  q_fresh_ = q;
  since_fresh_.setZero();
  q_dot_.setZero();
  e_rate_.setZero();
  e_started_ = 0;
  ff_prev_valid_ = false;
  integral_.setZero();
  have_last_ = preload_pending_ = false;
  last_saturated_ = 0;
  last_force_.setZero();
  if (fk.status != KinStatus::ok) {
    // Not the diverged iterate: the next reset starts from the guess, not from nonsense.
    pose_ = pose_guess;
    initialised_ = false;
    fault_ = ControllerStatus::fk_failed;
    return fault_;
  }
  initialised_ = true;
  fault_ = ControllerStatus::ok;
  return fault_;
}

ControllerStatus Controller::trip(ControllerStatus s, int drive, ControllerOutput& out) noexcept {
  fault_ = s;
  out.status = s;
  out.fault_drive = drive;
  out.current.setZero();
  out.saturated = 0;
  return s;
}

StrutVec Controller::friction_estimate(const StrutVec& v) const noexcept {
  // Coulomb ramped linearly through zero speed: a sign() would chatter at standstill.
  StrutVec f;
  for (int j = 0; j < kNumStruts; ++j) {
    const double ramp = std::clamp(v(j) / gains_.friction_velocity, -1.0, 1.0);
    f(j) = gains_.friction_coulomb[j] * ramp + gains_.friction_viscous[j] * v(j);
  }
  return f;
}

// H(e) per drive: the error's change since the drive's last measurement, over the time since
// that one, through the velocity filter. An estimated count (missed TPDO) is no measurement:
// the rate is held, as q_dot_ is.
void Controller::update_error_rate(const StrutVec& e, const StrutVec& span, std::uint8_t fresh) noexcept {
  for (int j = 0; j < kNumStruts; ++j) {
    const auto bit = static_cast<std::uint8_t>(1u << j);
    if ((fresh & bit) == 0) continue;
    if ((e_started_ & bit) == 0) {
      // A drive's first measurement since the reset has no previous one: its rate starts at 0.
      e_fresh_(j) = e(j);
      e_started_ = static_cast<std::uint8_t>(e_started_ | bit);
      continue;
    }
    e_rate_(j) += filter_alpha_ * ((e(j) - e_fresh_(j)) / (period_ * span(j)) - e_rate_(j));
    e_fresh_(j) = e(j);
  }
}

// The rate of the error the law's kd acts on. pid: always the measured estimate (the paper's
// single-joint baseline). No default: a VelocityEstimate added without its case does not
// compile; false for a value outside the enum (no estimate is guessed).
bool Controller::error_rate(const TrajectorySample& d, StrutVec& rate) const noexcept {
  rate = d.q_dot - q_dot_;
  if (mode_ == ControlMode::pid) return true;
  switch (gains_.velocity_estimate) {
    case VelocityEstimate::measured: return true;
    case VelocityEstimate::matched: rate = e_rate_; return true;
  }
  return false;
}

// f_ff for when its current acts: the rigid-body part extrapolated linearly from the last
// cycle's by feedforward_lead periods (exact for a force changing at a constant rate; a step
// in it, e.g. a trajectory file's acceleration step, gives the impulse the delay withholds),
// and the friction estimate at the desired velocity of that instant. The friction is not
// extrapolated: its Coulomb part steps where q_d' changes sign.
StrutVec Controller::lead_feedforward(const StrutVec& rigid, const TrajectorySample& d, double periods) noexcept {
  const double lead = gains_.feedforward_lead;
  StrutVec ahead = rigid;
  if (ff_prev_valid_) ahead += (lead / periods) * (rigid - ff_rigid_prev_);
  ff_rigid_prev_ = rigid;
  ff_prev_valid_ = true;
  // Not clamped at the velocity's zero: at a reversal it does change sign within the lead.
  // Where a jerk-limited stop ends within the lead the extrapolation overshoots by at most
  // j tau^2 / 2 (56 um/s at 200 m/s^3), a quarter of the ramp: a few N for 1.5 ms. Clamped,
  // the benchmark's largest error with exact parameters rose from 2.0 to 3.5 um.
  return ahead + friction_estimate(d.q_dot + (lead * period_) * d.q_ddot);
}

ControllerStatus Controller::step(const EncoderCounts& counts, const TrajectorySample& d, ControllerOutput& out,
                                  double periods, std::uint8_t fresh, const StrutVec* exact_q_dot) noexcept {
  out.fault_drive = -1;
  if (!initialised_) return trip(ControllerStatus::not_initialised, -1, out);
  if (fault_ != ControllerStatus::ok) return trip(fault_, out.fault_drive, out);
  const Machine& m = model_.machine;
  if (!(periods >= 1.0 && periods <= 1e6)) periods = 1.0;
  const double dt = period_ * periods;  // [s] since the last step

  // Measurement and the checks that need nothing but the measurement.
  const StrutVec q = counts_to_q(counts, m.drives.encoder_resolution);
  out.q = q;
  // The jump and the speed of a measured strut are judged against its last measurement, over
  // the time since that one: an estimate in between (a missed TPDO, extrapolated) is off by
  // whatever the strut's acceleration did meanwhile, and that is no jump.
  const StrutVec span = since_fresh_ + StrutVec::Constant(periods);  // [periods] since the last measurement
  for (int j = 0; j < kNumStruts; ++j) {
    const bool measured = (fresh & (1u << j)) != 0;
    if (!std::isfinite(q(j))) return trip(ControllerStatus::encoder_invalid, j, out);
    if (measured && std::abs(q(j) - q_fresh_(j)) > limits_.encoder_jump * span(j))
      return trip(ControllerStatus::encoder_jump, j, out);
    if (q(j) < m.stroke_min - limits_.stroke_margin || q(j) > m.stroke_max + limits_.stroke_margin)
      return trip(ControllerStatus::stroke_limit, j, out);
  }
  for (int j = 0; j < kNumStruts; ++j) {
    if ((fresh & (1u << j)) == 0) {
      since_fresh_(j) = std::min(span(j), 1e6);  // bounded, as periods is
      continue;
    }
    q_dot_(j) += filter_alpha_ * ((q(j) - q_fresh_(j)) / (period_ * span(j)) - q_dot_(j));
    q_fresh_(j) = q(j);
    since_fresh_(j) = 0.0;
  }
  out.q_dot = q_dot_;
  for (int j = 0; j < kNumStruts; ++j)
    if (std::abs(q_dot_(j)) > limits_.strut_velocity) return trip(ControllerStatus::velocity_limit, j, out);

  // A non-finite desired motion would pass std::clamp as a NaN current (sent as 0 A, with
  // the drive counted as saturated): a trajectory bug, stopped here.
  if (!d.q.allFinite() || !d.q_dot.allFinite() || !d.q_ddot.allFinite() || !d.pose.allFinite() ||
      !d.twist.allFinite() || !d.accel.allFinite())
    return trip(ControllerStatus::desired_invalid, -1, out);
  out.error = d.q - q;
  for (int j = 0; j < kNumStruts; ++j)
    if (!(std::abs(out.error(j)) <= limits_.following_error)) return trip(ControllerStatus::following_error, j, out);
  update_error_rate(out.error, span, fresh);
  StrutVec e_dot;
  if (!error_rate(d, e_dot)) return trip(ControllerStatus::mode_invalid, -1, out);
  if (exact_q_dot != nullptr) e_dot = d.q_dot - *exact_q_dot;
  out.error_rate = e_dot;

  // Measured pose (warm start: last cycle's), its M and M_q. A failed solve keeps the last
  // good pose: it is what the telemetry shows and where the next enable starts from.
  const Pose last_pose = pose_;
  const FkResult fk = forward_kinematics(model_, q, pose_, ik_meas_);
  out.fk_iterations = fk.iterations;
  if (fk.status != KinStatus::ok) {
    pose_ = last_pose;
    return trip(ControllerStatus::fk_failed, -1, out);
  }
  out.pose = pose_;
  if (as_meas_.compute(actuator_jacobian(ik_meas_), m.min_jacobian_rcond) != KinStatus::ok) {
    pose_ = last_pose;  // a singular pose is no start for the next enable either
    return trip(ControllerStatus::fk_failed, -1, out);
  }
  mass_matrix(model_, ik_meas_, mm_data_, M_);
  const Mat6 Mq = as_meas_.mass_matrix(M_);
  out.effective_inertia = Mq.diagonal();

  // The mode's law. No default: a mode added without its law is a compile error (-Wswitch,
  // -Werror); a value outside the enum runs no law at all.
  const PidGains* g = gains_.of(mode_);
  if (g == nullptr) return trip(ControllerStatus::mode_invalid, -1, out);
  // f_ff of the model modes, at the desired motion; false: the desired pose is unreachable or
  // singular there.
  const auto model_force = [&]() noexcept {
    if (inverse_kinematics_checked(model_, d.pose, ik_des_) != KinStatus::ok ||
        as_des_.compute(actuator_jacobian(ik_des_), m.min_jacobian_rcond) != KinStatus::ok)
      return false;
    out.feedforward =
        lead_feedforward(as_des_.strut_forces(inverse_dynamics(model_, ik_des_, d.twist, d.accel)), d, periods);
    return true;
  };
  // The integral, drive by drive. Mode pid integrates always: the integral is all it has
  // against gravity. The model modes integrate a drive fully while its desired motion moves
  // (faster than the friction ramp). Standing (or creeping), static friction holds the drive
  // anywhere within its deadband, |e| < F_c / (w kp) (w: the drive's inertia, m_nom or
  // (M_q)_jj), and an integrator winding against that breaks it loose in steps of several
  // counts, one after another (hunting): there only the error beyond the deadband is
  // integrated, so the integral keeps the force the motion ended with and takes away what
  // friction cannot explain (a controlled stop's transient left in it), without hunting. No
  // drive integrates while its current was clipped last cycle (anti-windup), and
  // |ki int e| stays within integral_acceleration_limit.
  const StrutVec bound = integral_bound(*g);
  for (int j = 0; j < kNumStruts; ++j) {
    if ((last_saturated_ & (1u << j)) != 0) continue;
    double e = out.error(j);
    if (mode_ != ControlMode::pid && std::abs(d.q_dot(j)) <= gains_.friction_velocity) {
      const double w = mode_ == ControlMode::decoupled ? Mq(j, j) : gains_.nominal_inertia;
      const double band = g->kp > 0 && w > 0 ? gains_.friction_coulomb[j] / (w * g->kp) : 0.0;  // [m]
      e -= std::clamp(e, -band, band);
    }
    integral_(j) += e * dt;
  }
  integral_ = integral_.cwiseMax(-bound).cwiseMin(bound);
  // The mode's inertia W (m_nom, or M_q) and f_ff: f = f_ff + W (kp e + ki int e + kd e').
  StrutVec f;
  const auto law = [&](const auto& W) noexcept {
    if (preload_pending_ && g->ki > 0) {
      // Bumpless (a mode or gains changed): the integral that makes this force the last one.
      const StrutVec a_last = W.solve(last_force_ - out.feedforward);
      integral_ = ((a_last - g->kp * out.error - g->kd * e_dot) / g->ki).cwiseMax(-bound).cwiseMin(bound);
    }
    preload_pending_ = false;
    return StrutVec(W.apply(g->kp * out.error + g->ki * integral_ + g->kd * e_dot));
  };
  switch (mode_) {
    case ControlMode::pid:
      out.feedforward.setZero();
      ff_prev_valid_ = false;  // a model mode entered later starts its extrapolation afresh
      f = law(ScalarInertia{gains_.nominal_inertia});
      break;
    case ControlMode::feedforward:
      if (!model_force()) return trip(ControllerStatus::desired_invalid, -1, out);
      f = out.feedforward + law(ScalarInertia{gains_.nominal_inertia});
      break;
    case ControlMode::decoupled:
      if (!model_force()) return trip(ControllerStatus::desired_invalid, -1, out);
      mq_ldlt_.compute(Mq);
      f = out.feedforward + law(MatrixInertia{Mq, mq_ldlt_});
      break;
  }

  if (!f.allFinite()) return trip(ControllerStatus::desired_invalid, -1, out);
  out.force = f;
  last_force_ = f;
  have_last_ = true;
  out.saturated = 0;
  const double kF = m.drives.force_constant;
  for (int j = 0; j < kNumStruts; ++j) {
    const double i = f(j) / kF;
    out.current(j) = std::clamp(i, -limits_.current, limits_.current);
    if (out.current(j) != i) out.saturated = static_cast<std::uint8_t>(out.saturated | (1u << j));
  }
  last_saturated_ = out.saturated;
  out.status = ControllerStatus::ok;
  return ControllerStatus::ok;
}

}  // namespace pkmd
