// SPDX-License-Identifier: Apache-2.0
#pragma once
// Jerk-limited point-to-point move in pose space: a straight line in lambda
// = [x, y, z, alpha, beta, gamma] from `from` to `to`, all six coordinates synchronised
// by one path parameter s in [0, 1] with lambda(t) = from + s(t) (to - from), so they start
// and stop together. s(t) is a JerkLimitedProfile whose limits are the tightest of
// the translation limits over |Delta r| and the rotation limits over |Delta o|:
// the TCP path speed |v_E| and the norm of the Euler-angle rates |o'| each stay within
// their own limit, and so do their accelerations and jerks. Starts and ends at rest.
//
// Angles are interpolated as they are (no wrapping to [-pi, pi]), with one exception: a
// start whose angles are the other cardan set of its rotation, (a + pi, pi - b, g + pi) or a
// turn away (forward kinematics follows a pose continuously past 90 deg of pitch and may come
// back on that set), starts from the set of the same rotation nearest `to`. Interpolated
// as given, home from (pi, pi, pi) = the identity was a half turn about every axis. The start
// is the same orientation either way: the same strut lengths, so the hold it leaves is met.
#include "pkmd/control/jerk_limited.hpp"
#include "pkmd/control/trajectory.hpp"

namespace pkmd {

struct PtpLimits {
  // Defaults: a positioning move (approach, parking), well inside the machine's dynamics
  // so that it is never the motion that trips a limit; the benchmark circle is the
  // demanding one.
  double linear_velocity = 0.25;      // |v_E| [m/s]
  double linear_acceleration = 2.5;   // |a_E| [m/s^2]
  double linear_jerk = 50.0;          // |j_E| [m/s^3]
  double angular_velocity = 0.5;      // |o'| of the Euler angles [rad/s]
  double angular_acceleration = 5.0;  // |o''| [rad/s^2]
  double angular_jerk = 100.0;        // |o'''| [rad/s^3]
};

class PointToPoint final : public Trajectory {
 public:
  // Errors: non-finite poses, limits not finite and > 0. Reachability is the motion
  // check's job (motion_check.hpp): a straight line between reachable poses may leave
  // the workspace.
  static Expected<PointToPoint> create(const Model& model, const Pose& from, const Pose& to,
                                       const PtpLimits& limits = {});

  double duration() const override { return profile_.duration(); }
  void sample(double t, TrajectorySample& out) const noexcept override;

  const Pose& from() const noexcept { return from_; }
  const Pose& to() const noexcept { return to_; }
  // s(t) in [0, 1] (unit-free).
  const JerkLimitedProfile& profile() const noexcept { return profile_; }

 private:
  PointToPoint(const Model& model, const Pose& from, const Pose& to, const JerkLimitedProfile& p)
      : model_(model), from_(from), to_(to), delta_(to - from), profile_(p) {}

  Model model_;  // a copy: the trajectory outlives no one's model
  Pose from_, to_;
  Vec6 delta_;  // to - from [m, rad]
  JerkLimitedProfile profile_;
};

}  // namespace pkmd
