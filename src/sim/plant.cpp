// SPDX-License-Identifier: Apache-2.0
#include "pkmd/sim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"

namespace pkmd::sim {

namespace {

using Mask = std::array<bool, kNumStruts>;

bool any(const Mask& m) {
  return std::any_of(m.begin(), m.end(), [](bool b) { return b; });
}

// Solves A_SS x_S = r_S for the drives in S, x_j = 0 outside S, without a dynamic-size
// block: the rows and columns outside S are replaced by the identity. A_SS is a principal
// submatrix of the SPD J_q M^-1 J_q^T, so LLT applies. False: A_SS not positive definite.
bool solve_subset(const Mat6& A, const Mask& S, const StrutVec& r, StrutVec& x) {
  Mat6 B = Mat6::Identity();
  StrutVec rs = StrutVec::Zero();
  for (int j = 0; j < kNumStruts; ++j) {
    if (!S[j]) continue;
    rs(j) = r(j);
    for (int k = 0; k < kNumStruts; ++k)
      if (S[k]) B(j, k) = A(j, k);
  }
  const Eigen::LLT<Mat6> llt(B);
  if (llt.info() != Eigen::Success) return false;
  x = llt.solve(rs);
  return true;
}

// lambda' from theta_dot: the inverse of E (model.md), valid for cos(beta) != 0.
Vec6 pose_rate(const AngleTrig<double>& t, const Twist& tw) {
  const Vec3 w = tw.tail<3>();
  const double a_dot = (t.cg * w.x() + t.sg * w.y()) / t.cb;
  Vec6 r;
  r.head<3>() = tw.head<3>();
  r(3) = a_dot;
  r(4) = -t.sg * w.x() + t.cg * w.y();
  r(5) = w.z() + t.sb * a_dot;
  return r;
}

int sign(double x) { return (x > 0) - (x < 0); }

}  // namespace

Plant::Plant(const Machine& nominal, const PlantConfig& config) : Plant(nominal, config, nominal.home_pose) {}

Plant::Plant(const Machine& nominal, const PlantConfig& config, const Pose& pose, const Twist& twist) {
  config_status_ = validate_plant_config(nominal, config);
  if (config_status_ != PlantStatus::ok) {
    model_ = make_model(nominal);  // accessors stay meaningful; advance() refuses
    status_ = config_status_;
    return;
  }
  model_ = make_model(truth_machine(nominal, config));
  drives_ = truth_drives(nominal, config);
  substeps_ = config.substeps;
  current_noise_ = config.current_noise;
  noise_seed_ = config.noise_seed;
  weight_moment_dir_ = -model_.machine.gravity;
  reset(pose, twist);
}

PlantStatus Plant::reset(const Pose& pose, const Twist& twist) {
  if (config_status_ != PlantStatus::ok) return config_status_;
  IkData<double> ik;
  const KinStatus k = inverse_kinematics_checked(model_, pose, ik);
  if (k != KinStatus::ok || !twist.allFinite()) {
    status_ = PlantStatus::bad_initial_state;
    kin_status_ = k != KinStatus::ok ? k : KinStatus::non_finite;
    return status_;
  }
  state_ = State{pose, blocked_ ? Twist::Zero() : twist, 0.0, 0.0};
  time_ = 0;
  constraint_loss_ = 0;
  // Every run from a reset draws the same noise: deterministic, whatever ran before.
  noise_rng_.seed(noise_seed_);
  noise_.reset();
  stuck_.fill(false);
  const StrutVec q_dot = actuator_jacobian(ik) * state_.twist;
  for (int j = 0; j < kNumStruts; ++j) slip_sign_[j] = sign(q_dot(j));
  status_ = PlantStatus::ok;
  kin_status_ = KinStatus::ok;
  update_outputs();
  if (status_ != PlantStatus::ok) return status_;
  for (int j = 0; j < kNumStruts; ++j) {
    const double c = std::round(out_.ik.q(j) / drives_.encoder_resolution);
    counts_[j] = static_cast<std::int32_t>(c);  // fits: validated against the end stops
  }
  return status_;
}

void Plant::set_pending_currents(const StrutVec& amps) {
  for (int j = 0; j < kNumStruts; ++j) pending_current_(j) = std::isfinite(amps(j)) ? amps(j) : 0.0;
}

void Plant::latch_and_apply() {
  for (int j = 0; j < kNumStruts; ++j) {
    if (!encoder_stuck_[j]) {
      // The state is inside the end stops, whose counts fit in int32 (validated).
      const double c = std::round(out_.ik.q(j) / drives_.encoder_resolution);
      counts_[j] = static_cast<std::int32_t>(c);
    }
    const double lim = drives_.current_limit(j);
    active_current_(j) = std::clamp(pending_current_(j), -lim, lim);
    // After saturation: the noise is the current loop's, not the command's.
    if (current_noise_ > 0) active_current_(j) += current_noise_ * lim * noise_(noise_rng_);
  }
  motor_force_ = drives_.force_constant.cwiseProduct(active_current_);
}

void Plant::block(bool on) {
  if (on && !blocked_) {
    constraint_loss_ += kinetic_;
    state_.twist.setZero();
  }
  blocked_ = on;
  // Clamped or just released: at rest, so every drive starts as a stick candidate.
  stuck_.fill(false);
  slip_sign_.fill(0);
  if (status_ == PlantStatus::ok) update_outputs();
}

void Plant::set_encoder_stuck(int drive, bool stuck) {
  if (drive >= 0 && drive < kNumStruts) encoder_stuck_[drive] = stuck;
}

bool Plant::prepare_pose(const Pose& pose, Eval& e) {
  inverse_kinematics(model_, pose, e.ik);
  e.Jq = actuator_jacobian(e.ik);
  mass_matrix(model_, e.ik, mm_data_, e.M);
  e.llt.compute(e.M);
  e.coupled = false;
  return e.llt.info() == Eigen::Success;
}

void Plant::prepare_coupling(Eval& e) {
  if (e.coupled) return;
  e.Y = e.llt.solve(e.Jq.transpose());
  e.A = e.Jq * e.Y;
  e.coupled = true;
}

void Plant::prepare_twist(const Twist& twist, Eval& e) {
  e.q_dot = e.Jq * twist;
  e.h = inverse_dynamics(model_, e.ik, twist, Vec6::Zero().eval());
}

bool Plant::solve_accel(const Twist& twist, Eval& e) {
  // Slipping drives: kinetic friction in the frozen direction plus viscous friction.
  for (int j = 0; j < kNumStruts; ++j)
    e.friction(j) = stuck_[j] ? 0.0 : drives_.coulomb(j) * slip_sign_[j] + drives_.viscous(j) * e.q_dot(j);
  StrutVec f = motor_force_ - e.friction;

  if (!any(stuck_)) {
    e.acc = e.llt.solve(e.Jq.transpose() * f - e.h);
  } else {
    // q'' = J_q theta'' + d = A f + e_, A = J_q M^-1 J_q^T, e_ = d - J_q M^-1 (c + g), with
    // d_j = u_j.(w x (w x b_j)) + (|r_j'|^2 - q_j'^2)/q_j (model.md's q'' = u.r'' + u'.r').
    // The stuck drives' forces solve (A f + e_)_S = 0.
    prepare_coupling(e);
    const Vec6 z = e.llt.solve(e.h);  // M^-1 (c + g)
    const Vec3 v = twist.head<3>(), w = twist.tail<3>();
    StrutVec rhs;
    for (int j = 0; j < kNumStruts; ++j) {
      const Vec3 wxb = w.cross(e.ik.b[j]);
      const Vec3 r_dot = v + wxb;
      const double d = e.ik.u[j].dot(w.cross(wxb)) + (r_dot.squaredNorm() - e.q_dot(j) * e.q_dot(j)) * e.ik.inv_q(j);
      rhs(j) = -(d - e.Jq.row(j).dot(z));
    }
    StrutVec f_free = f;
    for (int j = 0; j < kNumStruts; ++j)
      if (stuck_[j]) f_free(j) = 0.0;
    rhs -= e.A * f_free;  // only the rows in S are used
    StrutVec x;
    if (!solve_subset(e.A, stuck_, rhs, x)) return false;
    for (int j = 0; j < kNumStruts; ++j) {
      if (!stuck_[j]) continue;
      f(j) = x(j);
      e.friction(j) = motor_force_(j) - x(j);
    }
    e.acc = e.Y * f - z;
  }
  e.pose_rate = pose_rate(e.ik.trig, twist);
  e.motor_power = motor_force_.dot(e.q_dot);
  e.friction_power = e.friction.dot(e.q_dot);
  return true;
}

bool Plant::evaluate(const State& s, Eval& e) {
  if (!prepare_pose(s.pose, e)) return false;
  prepare_twist(s.twist, e);
  return solve_accel(s.twist, e);
}

bool Plant::begin_substep(double h) {
  Eval& e = stage_[0];
  if (!prepare_pose(state_.pose, e)) return false;
  e.q_dot = e.Jq * state_.twist;
  // Stick candidates: drives with static friction that were sticking (or at rest) or whose
  // velocity has reversed against the direction their kinetic friction was frozen in.
  Mask cand{};
  for (int j = 0; j < kNumStruts; ++j)
    cand[j] = drives_.breakaway(j) > 0 && (stuck_[j] || slip_sign_[j] == 0 || e.q_dot(j) * slip_sign_[j] <= 0);
  // Friction impulse: theta' += M^-1 J_q^T P with (J_q theta')_C = 0, the M-orthogonal
  // projection, which can only lower T; the loss is friction work. Static friction can
  // deliver at most |P_j| <= F_s,j h in a substep: a drive that would need more (its
  // reversal was driven by forces, not by friction) keeps slipping the way it now moves.
  StrutVec P = StrutVec::Zero();
  if (any(cand)) prepare_coupling(e);
  for (int it = 0; it <= kNumStruts && any(cand); ++it) {
    if (!solve_subset(e.A, cand, -e.q_dot, P)) return false;
    int worst = -1;
    double worst_ratio = 1.0;
    for (int j = 0; j < kNumStruts; ++j) {
      if (!cand[j]) continue;
      const double ratio = std::abs(P(j)) / (drives_.breakaway(j) * h);
      if (ratio > worst_ratio) {
        worst_ratio = ratio;
        worst = j;
      }
    }
    if (worst < 0) break;
    cand[worst] = false;
    slip_sign_[worst] = sign(e.q_dot(worst));
    P.setZero();
  }
  stuck_ = cand;
  if (any(cand)) {
    const double t_before = 0.5 * state_.twist.dot(e.M * state_.twist);
    state_.twist += e.Y * P;
    const double t_after = 0.5 * state_.twist.dot(e.M * state_.twist);
    state_.friction_work += t_before - t_after;
  }
  prepare_twist(state_.twist, e);
  // Active set: release the drive whose holding force exceeds its breakaway force most,
  // until every remaining stuck drive is held. At most one release per drive.
  for (int it = 0; it <= kNumStruts; ++it) {
    if (!solve_accel(state_.twist, e)) return false;
    int worst = -1;
    double worst_ratio = 1.0;
    for (int j = 0; j < kNumStruts; ++j) {
      if (!stuck_[j]) continue;
      const double ratio = std::abs(e.friction(j)) / drives_.breakaway(j);
      if (ratio > worst_ratio) {
        worst_ratio = ratio;
        worst = j;
      }
    }
    if (worst < 0) break;
    stuck_[worst] = false;
    // It breaks loose in the direction it is pushed; kinetic friction opposes that.
    slip_sign_[worst] = sign(e.friction(worst));
  }
  for (int j = 0; j < kNumStruts; ++j)
    if (stuck_[j]) slip_sign_[j] = 0;
  return true;  // stage_[0] holds k1 for the final stick set
}

PlantStatus Plant::stop(PlantStatus why, KinStatus kin) {
  status_ = why;
  kin_status_ = kin;
  if (state_.pose.allFinite() && evaluate(state_, out_)) {
    constraint_loss_ += 0.5 * state_.twist.dot(out_.M * state_.twist);
  }
  state_.twist.setZero();
  stuck_.fill(false);
  slip_sign_.fill(0);
  if (state_.pose.allFinite()) update_outputs();
  return why;
}

PlantStatus Plant::advance(double dt) {
  if (status_ != PlantStatus::ok) return status_;
  if (!(dt > 0) || !std::isfinite(dt)) return PlantStatus::bad_period;
  const double h = dt / substeps_;
  const double t0 = time_;
  auto step = [](const State& s, double a, const Eval& k) {
    State r;
    r.pose = s.pose + a * k.pose_rate;
    r.twist = s.twist + a * k.acc;
    r.motor_work = s.motor_work + a * k.motor_power;
    r.friction_work = s.friction_work + a * k.friction_power;
    return r;
  };
  for (int i = 0; i < substeps_; ++i) {
    time_ = t0 + (i + 1) * h;
    if (blocked_) continue;  // clamped: nothing moves, no work is done
    if (!begin_substep(h)) return stop(PlantStatus::numerical_failure, KinStatus::ok);
    const State s0 = state_;
    const Eval& k1 = stage_[0];
    if (!evaluate(step(s0, 0.5 * h, k1), stage_[1])) return stop(PlantStatus::numerical_failure, KinStatus::ok);
    if (!evaluate(step(s0, 0.5 * h, stage_[1]), stage_[2])) return stop(PlantStatus::numerical_failure, KinStatus::ok);
    if (!evaluate(step(s0, h, stage_[2]), stage_[3])) return stop(PlantStatus::numerical_failure, KinStatus::ok);
    const Eval& k2 = stage_[1];
    const Eval& k3 = stage_[2];
    const Eval& k4 = stage_[3];
    const double w = h / 6.0;
    State s1;
    s1.pose = s0.pose + w * (k1.pose_rate + 2.0 * (k2.pose_rate + k3.pose_rate) + k4.pose_rate);
    s1.twist = s0.twist + w * (k1.acc + 2.0 * (k2.acc + k3.acc) + k4.acc);
    s1.motor_work = s0.motor_work + w * (k1.motor_power + 2.0 * (k2.motor_power + k3.motor_power) + k4.motor_power);
    s1.friction_work =
        s0.friction_work + w * (k1.friction_power + 2.0 * (k2.friction_power + k3.friction_power) + k4.friction_power);
    if (!s1.pose.allFinite() || !s1.twist.allFinite())
      return stop(PlantStatus::numerical_failure, KinStatus::non_finite);
    // End stops (the truth model's stroke is the controller's widened by the margin) and the
    // cardan singularity: the machine stops at the last state inside them.
    IkData<double>& ik = stage_[3].ik;
    const KinStatus k = inverse_kinematics_checked(model_, s1.pose, ik);
    if (k != KinStatus::ok) return stop(PlantStatus::end_stop, k);
    state_ = s1;
  }
  update_outputs();
  return PlantStatus::ok;
}

void Plant::update_outputs() {
  if (!evaluate(state_, out_)) {
    status_ = PlantStatus::numerical_failure;
    return;
  }
  kinetic_ = 0.5 * state_.twist.dot(out_.M * state_.twist);
  // V = sum_k m_k (-g).x_k from the bodies' COMs, independent of inverse_dynamics' g(lambda):
  // platform r_E + R_E c_E, ring a_j (fixed), stator a_j + l_st u_j, slider a_j + (q_j - l_sl) u_j.
  const Machine& m = model_.machine;
  const IkData<double>& ik = out_.ik;
  const Vec3 r_e = state_.pose.head<3>();
  double v = m.platform.mass * weight_moment_dir_.dot(r_e + ik.R * m.platform.com);
  for (int j = 0; j < kNumStruts; ++j) {
    const Vec3& a = m.base_joints[j];
    v += m.ring.mass * weight_moment_dir_.dot(a);
    v += m.stator.mass * weight_moment_dir_.dot(a + m.stator.com_from_base_joint * ik.u[j]);
    v += m.slider.mass * weight_moment_dir_.dot(a + (ik.q(j) - m.slider.com_from_platform_joint) * ik.u[j]);
  }
  potential_ = v;
}

StrutVec Plant::holding_currents() const {
  ActuatorSpace as;
  if (as.compute(out_.Jq, 0.0) != KinStatus::ok) return StrutVec::Constant(std::numeric_limits<double>::quiet_NaN());
  const StrutVec f = as.strut_forces(gravity_force(model_, out_.ik));
  return f.cwiseQuotient(drives_.force_constant);
}

}  // namespace pkmd::sim
