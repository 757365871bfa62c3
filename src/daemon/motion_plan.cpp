// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/motion_plan.hpp"

#include "pkmd/common/escaped.hpp"
#include "pkmd/common/quoted_text.hpp"
#include "pkmd/control/point_to_point.hpp"
#include "pkmd/control/trajectory_file.hpp"
#include "pkmd/daemon/sandbox_hint.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd::daemon {
namespace {

MotionRefusal refusal(std::string message) { return MotionRefusal{std::move(message), {}}; }

// Every motion is checked in full in strut space before it starts; a refusal is logged (the
// other refusals are the client's own input, answered only).
MotionPlan checked(const MotionPlanContext& ctx, std::unique_ptr<const Trajectory> t, std::string name) {
  // Stopped while the file was read and parsed: the motion is not checked (the caller refuses it).
  if (ctx.cancelled && ctx.cancelled()) return refusal("not checked: a stop or disable came first");
  const MotionCheckResult chk = check_motion(ctx.model, *t, motion_limits_for(ctx.model), ctx.keep_alive);
  if (!chk.ok())
    return MotionRefusal{shown_path(name) + " refused: " + chk.message,
                         "motion '" + shown_path(name) + "' refused: " + escaped(chk.message)};
  return PlannedMotion{std::move(t), std::move(name)};
}

MotionPlan point_to_point(const MotionPlanContext& ctx, const Pose& to, const PtpLimits& lim, std::string name) {
  if (const std::string why = pose_refusal(ctx.model, to); !why.empty()) return refusal("target pose refused: " + why);
  auto p = PointToPoint::create(ctx.model, ctx.here, to, lim);
  if (!p) return refusal(p.error());
  return checked(ctx, std::make_unique<PointToPoint>(std::move(*p)), std::move(name));
}

MotionPlan file_motion(const MotionPlanContext& ctx, const std::string& path) {
  // The file's span bounded by what the motion may last, before anything is sampled.
  FileLimits file_limits;
  file_limits.max_duration = motion_limits_for(ctx.model).max_duration;
  auto f = TrajectoryFile::load(ctx.model, path, file_limits, ctx.keep_alive);
  if (!f) {
    const bool unopened = f.error().find("cannot open") != std::string::npos;
    const std::string hint =
        unopened ? sandbox_hint(shown_path(path), FileUse::read, ctx.service, "trajectory files", "/var/lib/pkmd") : "";
    return refusal(f.error() + hint);
  }
  // Approach from here to the file's first pose, then the file.
  TrajectorySample first;
  f->sample(0.0, first);
  auto seq = std::make_unique<Sequence>();
  auto approach = PointToPoint::create(ctx.model, ctx.here, first.pose);
  if (!approach) return refusal(approach.error());
  if (auto st = seq->append(std::make_unique<PointToPoint>(std::move(*approach))); !st) return refusal(st.error());
  if (auto st = seq->append(std::make_unique<TrajectoryFile>(std::move(*f))); !st) return refusal(st.error());
  return checked(ctx, std::move(seq), path);
}

}  // namespace

MotionPlan plan_motion(const MotionPlanContext& ctx, const cmd::Home&) {
  return point_to_point(ctx, ctx.model.machine.home_pose, PtpLimits{}, "home");
}

MotionPlan plan_motion(const MotionPlanContext& ctx, const cmd::Move& c) {
  Pose to;
  for (int i = 0; i < 6; ++i) to(i) = c.pose[static_cast<std::size_t>(i)];
  PtpLimits lim;
  lim.linear_velocity *= c.speed_scale;
  lim.linear_acceleration *= c.speed_scale;
  lim.linear_jerk *= c.speed_scale;
  lim.angular_velocity *= c.speed_scale;
  lim.angular_acceleration *= c.speed_scale;
  lim.angular_jerk *= c.speed_scale;
  return point_to_point(ctx, to, lim, "move");
}

MotionPlan plan_motion(const MotionPlanContext& ctx, const cmd::Run& c) {
  if (c.source == cmd::Run::Source::file) return file_motion(ctx, c.file);
  auto m = make_benchmark_motion(ctx.model, ctx.here, ctx.benchmark);
  if (!m) return refusal(m.error());
  return checked(ctx, std::make_unique<Sequence>(std::move(*m)), "benchmark");
}

}  // namespace pkmd::daemon
