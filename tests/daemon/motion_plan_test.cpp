// SPDX-License-Identifier: Apache-2.0
// The motion requests planned and checked without a daemon: what is refused before anything
// is sent (a target outside the workspace or beyond the pitch bound, a file that cannot be
// read, a motion the strut-space check refuses), with which words and which of them are
// logged; and that what is accepted starts at the measured pose and ends where it was asked.
#include "pkmd/daemon/motion_plan.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>

#include "pkmd/model/machine.hpp"
#include "pkmd/model/model.hpp"
#include "server_fixture.hpp"

using namespace pkmd;
using namespace pkmd::daemon;
using pkmd::daemon::test::TempDir;

namespace {

const Model& model() {
  static const Model m = make_model(default_machine());
  return m;
}

const BenchmarkCircleConfig& benchmark() {
  static const BenchmarkCircleConfig b{};
  return b;
}

MotionPlanContext at_home() {
  return MotionPlanContext{model(), benchmark(), model().machine.home_pose, false, {}, {}};
}

cmd::Move move_to(double x, double y, double z, double a, double b, double c, double scale = 1.0) {
  cmd::Move m;
  m.pose = {x, y, z, a, b, c};
  m.speed_scale = scale;
  return m;
}

cmd::Run run_file(const std::string& path) {
  cmd::Run r;
  r.source = cmd::Run::Source::file;
  r.file = path;
  return r;
}

Pose pose_at(const Trajectory& t, double time) {
  TrajectorySample s;
  t.sample(time, s);
  return s.pose;
}

void spit(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

bool starts_with(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

}  // namespace

TEST(MotionPlan, AMoveStartsHereAndEndsAtTheTarget) {
  const MotionPlan p = plan_motion(at_home(), move_to(0.02, -0.01, 0.82, 0.05, 0, 0));
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_EQ(p.value().name, "move");
  const Trajectory& t = *p.value().trajectory;
  EXPECT_LT((pose_at(t, 0.0) - model().machine.home_pose).norm(), 1e-9);
  Pose target;
  target << 0.02, -0.01, 0.82, 0.05, 0, 0;
  EXPECT_LT((pose_at(t, t.duration()) - target).norm(), 1e-9);
}

TEST(MotionPlan, ASlowerMoveTakesLonger) {
  const MotionPlan full = plan_motion(at_home(), move_to(0.05, 0, 0.8, 0, 0, 0));
  const MotionPlan half = plan_motion(at_home(), move_to(0.05, 0, 0.8, 0, 0, 0, 0.5));
  ASSERT_TRUE(full && half);
  EXPECT_GT(half.value().trajectory->duration(), 1.2 * full.value().trajectory->duration());
}

TEST(MotionPlan, HomeGoesToTheMachinesHomePose) {
  MotionPlanContext ctx = at_home();
  ctx.here(2) += 0.03;  // 30 mm above home
  const MotionPlan p = plan_motion(ctx, cmd::Home{});
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_EQ(p.value().name, "home");
  const Trajectory& t = *p.value().trajectory;
  EXPECT_LT((pose_at(t, 0.0) - ctx.here).norm(), 1e-9);
  EXPECT_LT((pose_at(t, t.duration()) - model().machine.home_pose).norm(), 1e-9);
}

TEST(MotionPlan, TheBenchmarkIsPlannedFromHere) {
  const MotionPlan p = plan_motion(at_home(), cmd::Run{});
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_EQ(p.value().name, "benchmark");
  EXPECT_GT(p.value().trajectory->duration(), 0.0);
  EXPECT_LT((pose_at(*p.value().trajectory, 0.0) - model().machine.home_pose).norm(), 1e-9);
}

TEST(MotionPlan, ATargetOutsideTheWorkspaceIsRefusedUnlogged) {
  // 1.2 m above home: past every stroke.
  const MotionPlan p = plan_motion(at_home(), move_to(0, 0, 2.0, 0, 0, 0));
  ASSERT_FALSE(p);
  EXPECT_TRUE(starts_with(p.error().message, "target pose refused: ")) << p.error().message;
  EXPECT_TRUE(p.error().log.empty()) << "the client's own input is answered, not logged: " << p.error().log;
}

// Tilted 86 deg: the path passes the 80 deg pitch bound, which the strut-space check of the
// whole motion refuses (a refusal of the motion check is logged, naming the motion).
TEST(MotionPlan, APathBeyondThePitchBoundIsRefusedByTheMotionCheckAndLogged) {
  const MotionPlan p = plan_motion(at_home(), move_to(0, 0, 0.8, 0, 86 * std::numbers::pi / 180, 0));
  ASSERT_FALSE(p);
  EXPECT_TRUE(starts_with(p.error().message, "move refused: ")) << p.error().message;
  EXPECT_NE(p.error().message.find("pitch"), std::string::npos) << p.error().message;
  EXPECT_TRUE(starts_with(p.error().log, "motion 'move' refused: ")) << p.error().log;
}

TEST(MotionPlan, AFileThatCannotBeReadIsRefusedNamingIt) {
  TempDir dir;
  const std::string path = dir.file("absent.csv");
  const MotionPlan p = plan_motion(at_home(), run_file(path));
  ASSERT_FALSE(p);
  EXPECT_NE(p.error().message.find("cannot open"), std::string::npos) << p.error().message;
  EXPECT_NE(p.error().message.find(path), std::string::npos) << p.error().message;
  EXPECT_TRUE(p.error().log.empty());
}

TEST(MotionPlan, AFileWithABadRowIsRefusedAtItsLine) {
  TempDir dir;
  const std::string path = dir.file("bad.csv");
  spit(path, "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n0.5,0.01,0,0.8,0,0,zero\n1.0,0.02,0,0.8,0,0,0\n");
  const MotionPlan p = plan_motion(at_home(), run_file(path));
  ASSERT_FALSE(p);
  EXPECT_NE(p.error().message.find("bad.csv:3:"), std::string::npos) << p.error().message;
}

// Rows the file's own check accepts (every strut inside its stroke) whose motion the strut
// check refuses (closer to the stroke end than its 10 mm margin): refused by name, and logged
// with the file's name escaped, so that a name with a newline cannot forge a log line.
TEST(MotionPlan, AMotionTheStrutCheckRefusesIsLoggedWithItsNameEscaped) {
  TempDir dir;
  const std::string path = dir.file("up\nFAULT: forged.csv");
  spit(path,
       "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n1,0,0,0.85,0,0,0\n2,0,0,0.9,0,0,0\n3,0,0,0.95,0,0,0\n"
       "4,0,0,1.0,0,0,0\n5,0,0,1.05,0,0,0\n");
  const MotionPlan p = plan_motion(at_home(), run_file(path));
  ASSERT_FALSE(p);
  // The reply names it escaped too (pkmctl prints the message to a terminal).
  EXPECT_TRUE(starts_with(p.error().message, dir.path() + "/up\\x0AFAULT: forged.csv refused: ")) << p.error().message;
  EXPECT_NE(p.error().message.find("strut longer than its stroke limit"), std::string::npos) << p.error().message;
  ASSERT_FALSE(p.error().log.empty()) << "a refusal by the motion check is logged";
  EXPECT_EQ(p.error().log.find('\n'), std::string::npos) << p.error().log;
  EXPECT_NE(p.error().log.find("strut longer than its stroke limit"), std::string::npos) << p.error().log;
}

TEST(MotionPlan, TheLongChecksKeepTheSupervisorAlive) {
  // A file long enough for several keep-alive calls (kKeepAliveSamples samples each).
  TempDir dir;
  const std::string path = dir.file("slow.csv");
  spit(path, "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n20,0.05,0,0.8,0,0,0\n");
  int calls = 0;
  MotionPlanContext ctx = at_home();
  ctx.keep_alive = [&] { ++calls; };
  const MotionPlan p = plan_motion(ctx, run_file(path));
  ASSERT_TRUE(p) << p.error().message;
  // 20 s at the 0.5 ms check period is 40,000 samples: at least 4 calls from check_motion.
  EXPECT_GE(calls, 4);
}
