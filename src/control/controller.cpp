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
  if (m != ControlMode::pid) return;
  const PidGains& g = gains_.pid;
  if (!(g.ki > 0) || !(gains_.nominal_inertia > 0)) return;
  const StrutVec pd = gains_.nominal_inertia * (g.kp * last_error_ + g.kd * last_e_dot_);
  integral_ = ((last_force_ - pd) / (gains_.nominal_inertia * g.ki))
                  .cwiseMax(-gains_.integral_limit)
                  .cwiseMin(gains_.integral_limit);
}

ControllerStatus Controller::reset(const EncoderCounts& counts, const Pose& pose_guess) {
  const StrutVec q = counts_to_q(counts, model_.machine.drives.encoder_resolution);
  pose_ = pose_guess;
  const FkResult fk = forward_kinematics(model_, q, pose_, ik_meas_);
  q_fresh_ = q;
  since_fresh_.setZero();
  q_dot_.setZero();
  e_rate_.setZero();
  e_rate_started_ = false;
  ff_prev_valid_ = false;
  integral_.setZero();
  last_error_.setZero();
  last_e_dot_.setZero();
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
    f(j) = gains_.friction_coulomb * ramp + gains_.friction_viscous * v(j);
  }
  return f;
}

// H(e) per drive: the error's change since the drive's last measurement, over the time since
// that one, through the velocity filter. An estimated count (missed TPDO) is no measurement:
// the rate is held, as q_dot_ is.
void Controller::update_error_rate(const StrutVec& e, const StrutVec& span, std::uint8_t fresh) noexcept {
  if (!e_rate_started_) {
    e_fresh_ = e;  // the first error after a reset has no previous one: its rate starts at 0
    e_rate_started_ = true;
    return;
  }
  for (int j = 0; j < kNumStruts; ++j) {
    if ((fresh & (1u << j)) == 0) continue;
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
  if (!d.q.allFinite() || !d.q_dot.allFinite() || !d.pose.allFinite() || !d.twist.allFinite() || !d.accel.allFinite())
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
  // The model modes integrate only while the desired motion moves. At standstill static
  // friction holds the drives, and an integrator winding against it breaks them loose in
  // steps of several counts, one after another (hunting); held, it keeps the force the motion
  // ended with. Mode pid integrates always: the integral is all it has against gravity.
  const bool integrate = mode_ == ControlMode::pid || !d.q_dot.isZero(0.0) || !d.q_ddot.isZero(0.0);
  if (integrate)
    integral_ = (integral_ + out.error * dt).cwiseMax(-gains_.integral_limit).cwiseMin(gains_.integral_limit);
  const StrutVec a_pid = g->kp * out.error + g->ki * integral_ + g->kd * e_dot;  // [m/s^2]
  StrutVec f;
  switch (mode_) {
    case ControlMode::pid:
      f = gains_.nominal_inertia * a_pid;
      out.feedforward.setZero();
      ff_prev_valid_ = false;  // a model mode entered later starts its extrapolation afresh
      break;
    case ControlMode::feedforward:
      if (!model_force()) return trip(ControllerStatus::desired_invalid, -1, out);
      f = out.feedforward + gains_.nominal_inertia * a_pid;  // a [m/s^2] * m_nom
      break;
    case ControlMode::decoupled:
      if (!model_force()) return trip(ControllerStatus::desired_invalid, -1, out);
      f = out.feedforward + StrutVec(Mq * a_pid);  // M_q * a
      break;
  }

  if (!f.allFinite()) return trip(ControllerStatus::desired_invalid, -1, out);
  out.force = f;
  last_error_ = out.error;
  last_e_dot_ = e_dot;
  last_force_ = f;
  out.saturated = 0;
  const double kF = m.drives.force_constant;
  for (int j = 0; j < kNumStruts; ++j) {
    const double i = f(j) / kF;
    out.current(j) = std::clamp(i, -limits_.current, limits_.current);
    if (out.current(j) != i) out.saturated = static_cast<std::uint8_t>(out.saturated | (1u << j));
  }
  out.status = ControllerStatus::ok;
  return ControllerStatus::ok;
}

}  // namespace pkmd
