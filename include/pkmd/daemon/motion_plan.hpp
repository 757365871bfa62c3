// SPDX-License-Identifier: Apache-2.0
#pragma once
// The motion requests (home, move, run) turned into a checked trajectory, or refused with the
// reason, on the supervisor thread: the target pose's checks, the point-to-point or benchmark
// planning, a trajectory file's loading, then the whole motion's strut-space check
// (check_motion with motion_limits_for the model). Sending and booking the motion is the
// daemon's; nothing here touches the RT side.
#include <functional>
#include <memory>
#include <string>

#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/control/motion_check.hpp"
#include "pkmd/control/trajectory.hpp"
#include "pkmd/daemon/protocol.hpp"

namespace pkmd::daemon {

struct MotionPlanContext {
  const Model& model;
  const BenchmarkCircleConfig& benchmark;  // motion.benchmark of the config
  Pose here;                               // pose the motion starts from: the one held [m, rad]
  bool service = false;                    // running as pkmd.service (a file it cannot open gets a hint)
  KeepAlive keep_alive;                    // called during the long checks (watchdog, telemetry, stop)
  // True once a stop or disable was answered during the checks (empty: never): the rest of
  // them is skipped (the file loaded, its motion not checked) and the request refused.
  std::function<bool()> cancelled;
};

struct PlannedMotion {
  std::unique_ptr<const Trajectory> trajectory;  // checked, from `here`
  std::string name;                              // "home", "move", "benchmark" or the file's path
};

struct MotionRefusal {
  std::string message;  // the refused reply's message
  std::string log;      // the warning to log (client text escaped); empty: not logged
};

using MotionPlan = Result<PlannedMotion, MotionRefusal>;

MotionPlan plan_motion(const MotionPlanContext& ctx, const cmd::Home& c);
// The pose's limits scaled by speed_scale.
MotionPlan plan_motion(const MotionPlanContext& ctx, const cmd::Move& c);
// The benchmark (approach, circle), or the file behind an approach to its first pose.
MotionPlan plan_motion(const MotionPlanContext& ctx, const cmd::Run& c);

}  // namespace pkmd::daemon
