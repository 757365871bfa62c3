// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/trajectory.hpp"

#include <cmath>
#include <cstdio>

#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/kinematics/rotation.hpp"

namespace pkmd {

Trajectory::~Trajectory() = default;

void compute_strut_motion(const Model& model, TrajectorySample& out) noexcept {
  IkData<double> ik;
  inverse_kinematics(model, out.pose, ik);
  const Vec3 v = out.twist.head<3>();
  const Vec3 w = out.twist.tail<3>();
  const Vec3 a = out.accel.head<3>();
  const Vec3 al = out.accel.tail<3>();
  for (int j = 0; j < kNumStruts; ++j) {
    const Vec3& b = ik.b[j];
    const Vec3& u = ik.u[j];
    const Vec3 wxb = w.cross(b);
    const Vec3 r_dot = v + wxb;
    const Vec3 r_ddot = a + al.cross(b) + w.cross(wxb);
    const double q_dot = u.dot(r_dot);
    const Vec3 perp = r_dot - q_dot * u;  // P r_j': the part that turns the strut
    out.q(j) = ik.q(j);
    out.q_dot(j) = q_dot;
    out.q_ddot(j) = u.dot(r_ddot) + perp.squaredNorm() * ik.inv_q(j);
  }
}

void set_from_pose_rates(const Model& model, const Pose& pose, const Vec6& pose_rate, const Vec6& pose_accel,
                         TrajectorySample& out) noexcept {
  out.pose = pose;
  const AngleTrig<double> t = angle_trig(pose);
  const Mat3 E = euler_rate_matrix(t);
  const Vec3 o_dot = pose_rate.tail<3>();
  const Vec3 o_ddot = pose_accel.tail<3>();
  // E depends on beta and gamma only: E' = dE/dbeta beta' + dE/dgamma gamma'.
  const double bd = o_dot(1), gd = o_dot(2);
  Mat3 E_dot;
  E_dot << -t.sb * t.cg * bd - t.cb * t.sg * gd, -t.cg * gd, 0.0, -t.sb * t.sg * bd + t.cb * t.cg * gd, -t.sg * gd, 0.0,
      -t.cb * bd, 0.0, 0.0;
  out.twist.head<3>() = pose_rate.head<3>();
  out.twist.tail<3>() = E * o_dot;
  out.accel.head<3>() = pose_accel.head<3>();
  out.accel.tail<3>() = E * o_ddot + E_dot * o_dot;
  compute_strut_motion(model, out);
}

void set_at_rest(const Model& model, const Pose& pose, TrajectorySample& out) noexcept {
  out.pose = pose;
  out.twist.setZero();
  out.accel.setZero();
  compute_strut_motion(model, out);
}

namespace {
std::string format_vec(const Vec6& v) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "[%.9g, %.9g, %.9g, %.9g, %.9g, %.9g]", v(0), v(1), v(2), v(3), v(4), v(5));
  return buf;
}
}  // namespace

Status Sequence::append(std::unique_ptr<const Trajectory> segment) {
  if (!segment) return Status::failure("sequence: null segment");
  if (count_ >= kMaxSegments) return Status::failure("sequence: full (" + std::to_string(kMaxSegments) + " segments)");
  const double d = segment->duration();
  if (!std::isfinite(d) || d < 0.0)
    return Status::failure("sequence: segment " + std::to_string(count_) + " has a non-finite or negative duration");
  if (count_ > 0) {
    TrajectorySample end, start;
    const Trajectory& last = *segments_[static_cast<std::size_t>(count_ - 1)];
    last.sample(last.duration(), end);
    segment->sample(0.0, start);
    const std::string where = "sequence: segment " + std::to_string(count_) + " ";
    if ((end.pose - start.pose).cwiseAbs().maxCoeff() > kJoinPoseTolerance || !start.pose.allFinite())
      return Status::failure(where + "starts at pose " + format_vec(start.pose) + ", the previous segment ends at " +
                             format_vec(end.pose));
    if ((end.twist - start.twist).cwiseAbs().maxCoeff() > kJoinTwistTolerance)
      return Status::failure(where + "starts with twist " + format_vec(start.twist) +
                             ", the previous segment ends with " + format_vec(end.twist));
    if ((end.accel - start.accel).cwiseAbs().maxCoeff() > kJoinAccelTolerance)
      return Status::failure(where + "starts with acceleration " + format_vec(start.accel) +
                             ", the previous segment ends with " + format_vec(end.accel));
  }
  start_[static_cast<std::size_t>(count_)] = total_;
  segments_[static_cast<std::size_t>(count_)] = std::move(segment);
  ++count_;
  total_ += d;
  return Status::success();
}

void Sequence::sample(double t, TrajectorySample& out) const noexcept {
  if (count_ == 0) return;
  // The last segment whose start is <= t; at a join the later segment plays (its t = 0).
  int k = 0;
  while (k + 1 < count_ && t >= start_[static_cast<std::size_t>(k + 1)]) ++k;
  segments_[static_cast<std::size_t>(k)]->sample(t - start_[static_cast<std::size_t>(k)], out);
}

}  // namespace pkmd
