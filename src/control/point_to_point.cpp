// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/point_to_point.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pkmd/kinematics/rotation.hpp"

namespace pkmd {

namespace {
bool positive_finite(double x) { return std::isfinite(x) && x > 0.0; }
}  // namespace

Expected<PointToPoint> PointToPoint::create(const Model& model, const Pose& from, const Pose& to,
                                            const PtpLimits& lim) {
  using R = Expected<PointToPoint>;
  if (!from.allFinite()) return R::failure("point-to-point: start pose is not finite");
  if (!to.allFinite()) return R::failure("point-to-point: target pose is not finite");
  const struct {
    double v;
    const char* name;
  } checks[] = {{lim.linear_velocity, "linear_velocity"},
                {lim.linear_acceleration, "linear_acceleration"},
                {lim.linear_jerk, "linear_jerk"},
                {lim.angular_velocity, "angular_velocity"},
                {lim.angular_acceleration, "angular_acceleration"},
                {lim.angular_jerk, "angular_jerk"}};
  for (const auto& c : checks)
    if (!positive_finite(c.v))
      return R::failure(std::string("point-to-point: limit ") + c.name + " must be finite and > 0");

  // The start's orientation in the cardan set nearest the target's (see the header); kept
  // bit for bit when it already is that set, so that a hold from a pose to itself stays a hold.
  Pose start = from;
  const Vec3 nearest = cardan_angles(rotation_matrix(from), to.tail<3>());
  if ((nearest - from.tail<3>()).cwiseAbs().maxCoeff() > 1e-9) start.tail<3>() = nearest;

  const Vec6 delta = to - start;
  const double d_lin = delta.head<3>().norm();  // [m]
  const double d_ang = delta.tail<3>().norm();  // [rad]
  // s' = v_s means |v_E| = v_s d_lin: the tightest of the two sets of limits governs s.
  constexpr double inf = std::numeric_limits<double>::infinity();
  JerkLimits s_lim{inf, inf, inf};
  if (d_lin > 0.0) {
    s_lim.velocity = lim.linear_velocity / d_lin;
    s_lim.acceleration = lim.linear_acceleration / d_lin;
    s_lim.jerk = lim.linear_jerk / d_lin;
  }
  if (d_ang > 0.0) {
    s_lim.velocity = std::min(s_lim.velocity, lim.angular_velocity / d_ang);
    s_lim.acceleration = std::min(s_lim.acceleration, lim.angular_acceleration / d_ang);
    s_lim.jerk = std::min(s_lim.jerk, lim.angular_jerk / d_ang);
  }
  if (d_lin == 0.0 && d_ang == 0.0)  // no move: a zero-length profile holds `to`
    return PointToPoint(model, start, to, JerkLimitedProfile());
  auto prof = JerkLimitedProfile::create(1.0, s_lim);
  if (!prof) return R::failure("point-to-point: " + prof.error());
  return PointToPoint(model, start, to, *prof);
}

void PointToPoint::sample(double t, TrajectorySample& out) const noexcept {
  // The ends exactly, not from + 1.0 * (to - from): a following segment must start where
  // this one holds.
  if (t >= profile_.duration()) {
    set_at_rest(model_, to_, out);
    return;
  }
  if (!(t > 0.0)) {
    set_at_rest(model_, from_, out);
    return;
  }
  const ProfilePoint s = profile_.at(t);
  set_from_pose_rates(model_, Pose(from_ + s.position * delta_), s.velocity * delta_, s.acceleration * delta_, out);
}

}  // namespace pkmd
