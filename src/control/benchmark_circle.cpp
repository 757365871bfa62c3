// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/benchmark_circle.hpp"

#include <cmath>
#include <memory>

namespace pkmd {

namespace {
bool positive_finite(double x) { return std::isfinite(x) && x > 0.0; }
}  // namespace

Expected<BenchmarkCircle> BenchmarkCircle::create(const Model& model, const BenchmarkCircleConfig& cfg) {
  using R = Expected<BenchmarkCircle>;
  if (!positive_finite(cfg.diameter)) return R::failure("benchmark circle: diameter must be finite and > 0 m");
  if (!positive_finite(cfg.speed)) return R::failure("benchmark circle: speed must be finite and > 0 m/s");
  if (!positive_finite(cfg.acceleration))
    return R::failure("benchmark circle: acceleration must be finite and > 0 m/s^2");
  if (!positive_finite(cfg.jerk)) return R::failure("benchmark circle: jerk must be finite and > 0 m/s^3");
  if (!std::isfinite(cfg.full_speed_turns) || cfg.full_speed_turns < 0.0)
    return R::failure("benchmark circle: full_speed_turns must be finite and >= 0");
  if (!std::isfinite(cfg.incline) || !std::isfinite(cfg.start_angle))
    return R::failure("benchmark circle: incline and start_angle must be finite");
  if (!model.machine.home_pose.allFinite()) return R::failure("benchmark circle: home pose is not finite");

  BenchmarkCircle c;
  c.model_ = model;
  c.config_ = cfg;
  c.radius_ = 0.5 * cfg.diameter;
  c.centre_ = model.machine.home_pose.head<3>();
  c.orientation_ = model.machine.home_pose.tail<3>();
  c.e1_ = Vec3::UnitX();
  c.e2_ = Vec3(0.0, std::cos(cfg.incline), std::sin(cfg.incline));

  // Length of one speed ramp: the profile's accelerating half covers v Ta / 2, so the
  // total length v Ta + turns 2 pi R leaves exactly `turns` at full speed.
  const double v = cfg.speed, a = cfg.acceleration, j = cfg.jerk;
  const double ta = v * j >= a * a ? a / j + v / a : 2.0 * std::sqrt(v / j);
  const double length = v * ta + cfg.full_speed_turns * 2.0 * std::numbers::pi * c.radius_;
  auto prof = JerkLimitedProfile::create(length, JerkLimits{v, a, j});
  if (!prof) return R::failure("benchmark circle: " + prof.error());
  c.profile_ = *prof;
  return c;
}

Pose BenchmarkCircle::pose_at(double phi) const noexcept {
  Pose p;
  p.head<3>() = centre_ + radius_ * (std::cos(phi) * e1_ + std::sin(phi) * e2_);
  p.tail<3>() = orientation_;
  return p;
}

Pose BenchmarkCircle::end_pose() const noexcept { return pose_at(config_.start_angle + profile_.distance() / radius_); }

void BenchmarkCircle::sample(double t, TrajectorySample& out) const noexcept {
  const ProfilePoint s = profile_.at(t);
  const double phi = config_.start_angle + s.position / radius_;
  const double c = std::cos(phi), sn = std::sin(phi);
  const Vec3 radial = c * e1_ + sn * e2_;
  const Vec3 tangent = -sn * e1_ + c * e2_;
  Vec6 rate = Vec6::Zero(), acc = Vec6::Zero();  // orientation constant: angular parts zero
  rate.head<3>() = s.velocity * tangent;
  // Tangential s'' plus centripetal s'^2 / R towards the centre.
  acc.head<3>() = s.acceleration * tangent - (s.velocity * s.velocity / radius_) * radial;
  Pose pose;
  pose.head<3>() = centre_ + radius_ * radial;
  pose.tail<3>() = orientation_;
  set_from_pose_rates(model_, pose, rate, acc, out);
}

Expected<Sequence> make_benchmark_motion(const Model& model, const Pose& current,
                                         const BenchmarkCircleConfig& circle_cfg, const PtpLimits& approach_limits) {
  using R = Expected<Sequence>;
  auto circle = BenchmarkCircle::create(model, circle_cfg);
  if (!circle) return R::failure(circle.error());
  Sequence seq;
  const Pose start = circle->start_pose();
  if ((current - start).cwiseAbs().maxCoeff() > Sequence::kJoinPoseTolerance) {
    auto approach = PointToPoint::create(model, current, start, approach_limits);
    if (!approach) return R::failure("approach: " + approach.error());
    if (Status st = seq.append(std::make_unique<PointToPoint>(std::move(*approach))); !st)
      return R::failure("approach: " + st.error());
  } else {
    // Already there: start exactly where the circle starts. A zero move keeps the
    // sequence's first segment the approach, for callers that index segments.
    auto hold = PointToPoint::create(model, start, start, approach_limits);
    if (!hold) return R::failure("approach: " + hold.error());
    if (Status st = seq.append(std::make_unique<PointToPoint>(std::move(*hold))); !st)
      return R::failure("approach: " + st.error());
  }
  if (Status st = seq.append(std::make_unique<BenchmarkCircle>(std::move(*circle))); !st)
    return R::failure("benchmark circle: " + st.error());
  return R(std::move(seq));
}

}  // namespace pkmd
