// SPDX-License-Identifier: Apache-2.0
// The excitation trajectory (identification/excitation.hpp): what pkmd's `run --file` would do
// with the written file, the envelope's rest at both ends, periodicity between, the
// conditioning reached, and the refusals.
#include "pkmd/identification/excitation.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>

#include "pkmd/control/point_to_point.hpp"
#include "pkmd/control/trajectory_file.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd::ident {
namespace {

const Model& model() {
  static const Model m = make_model(default_machine());
  return m;
}

// The search of the tool, shortened (40 s, 8 periods; fewer candidates) so that the suite
// stays quick on two cores; figures of the full 60 s run are in docs/identification.md.
ExcitationOptions test_options() {
  ExcitationOptions o;
  o.duration = 40.0;
  o.starts = 8;
  o.restarts = 2;
  o.iterations = 300;
  o.seed = 7;
  return o;
}

const ExcitationResult& designed() {
  static const ExcitationResult r = [] {
    const auto t0 = std::chrono::steady_clock::now();
    auto d = design_excitation(model(), ParameterLayout{}, test_options());
    if (!d) {
      ADD_FAILURE() << d.error();
      std::abort();
    }
    std::printf("[ excite ] %d base parameters, condition %.4g (start %.4g, one random %.4g), %d candidates, %.1f s\n",
                d->base.rank, d->condition_number, d->initial_condition_number, d->first_random_condition_number,
                d->evaluations, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    return std::move(*d);
  }();
  return r;
}

// Coefficients with one harmonic per coordinate [m, rad].
FourierCoefficients one_harmonic(const Vec6& amplitude) {
  FourierCoefficients c;
  c.sin = Eigen::MatrixXd::Zero(6, 3);
  c.cos = Eigen::MatrixXd::Zero(6, 3);
  c.sin.col(0) = amplitude;
  return c;
}

TEST(Excitation, SeededSearchIsDeterministic) {
  ExcitationOptions o = test_options();
  o.duration = 20.0;
  o.starts = 2;
  o.iterations = 10;
  const auto a = design_excitation(model(), ParameterLayout{}, o);
  const auto b = design_excitation(model(), ParameterLayout{}, o);
  ASSERT_TRUE(a) << a.error();
  ASSERT_TRUE(b) << b.error();
  EXPECT_EQ(a->csv, b->csv);
  EXPECT_EQ(a->condition_number, b->condition_number);
  o.seed += 1;
  const auto c = design_excitation(model(), ParameterLayout{}, o);
  ASSERT_TRUE(c) << c.error();
  EXPECT_NE(a->csv, c->csv);
}

// As src/daemon/motion_plan.cpp does for `run --file`, written out here rather than called
// through check_excitation_file, so that the test does not trust the code it tests.
TEST(Excitation, FilePassesPkmdsRunFileCheck) {
  const ExcitationResult& r = designed();
  FileLimits fl;
  fl.max_duration = motion_limits_for(model()).max_duration;
  auto f = TrajectoryFile::parse(model(), r.csv, fl, "excitation.csv");
  ASSERT_TRUE(f) << f.error();
  TrajectorySample first;
  f->sample(0.0, first);
  auto approach = PointToPoint::create(model(), model().machine.home_pose, first.pose);
  ASSERT_TRUE(approach) << approach.error();
  Sequence seq;
  ASSERT_TRUE(seq.append(std::make_unique<PointToPoint>(std::move(*approach))));
  ASSERT_TRUE(seq.append(std::make_unique<TrajectoryFile>(std::move(*f))));
  const MotionCheckResult chk = check_motion(model(), seq, motion_limits_for(model()));
  EXPECT_TRUE(chk.ok()) << chk.message;
  EXPECT_NEAR(seq.duration(), 40.0, 1e-9);
  // The search's margins hold on the file: the current well below 70 % of the peak.
  const Machine& m = model().machine;
  EXPECT_LT(chk.figures.force_max.maxCoeff() / m.drives.force_constant, 0.7 * m.drives.current_limit);
  EXPECT_LT(chk.figures.q_dot_max.maxCoeff(), motion_limits_for(model()).max_strut_velocity);
}

TEST(Excitation, StartsAndEndsAtHomeAtRest) {
  const ExcitationResult& r = designed();
  const TrajectoryFile& f = *r.playback.file;
  const Pose& home = model().machine.home_pose;
  ASSERT_GE(f.rows(), 2u);
  EXPECT_EQ(f.row_pose(0), home);  // exactly: the approach from home is empty
  EXPECT_EQ(f.row_pose(f.rows() - 1), home);
  for (double t : {0.0, f.duration()}) {
    TrajectorySample s;
    f.sample(t, s);
    EXPECT_EQ(s.pose, home) << t;
    EXPECT_EQ(s.twist.norm(), 0.0) << t;
    EXPECT_EQ(s.accel.norm(), 0.0) << t;
  }
  // The series itself comes to rest smoothly (the envelope's S, S', S'' vanish): near the ends
  // position ~ t^3, velocity ~ t^2, acceleration ~ t.
  Pose p;
  Vec6 v, a;
  for (double t : {1e-3, r.excitation.duration() - 1e-3}) {
    r.excitation.pose_rates(t, p, v, a);
    EXPECT_LT((p - home).norm(), 1e-6) << t;
    EXPECT_LT(v.norm(), 1e-3) << t;
    EXPECT_LT(a.norm(), 0.5) << t;
  }
}

TEST(Excitation, PeriodicBetweenTheRamps) {
  const ExcitationResult& r = designed();
  const Excitation& e = r.excitation;
  const TrajectoryFile& f = *r.playback.file;
  const double T0 = e.period();
  ASSERT_EQ(e.periods(), 8);
  EXPECT_NEAR(e.fundamental_hz(), 0.2, 1e-12);
  for (double t = T0 + 0.011; t < e.duration() - 2 * T0; t += 0.37) {  // rows around t both steady
    Pose p0, p1;
    Vec6 v0, v1, a0, a1;
    e.pose_rates(t, p0, v0, a0);
    e.pose_rates(t + T0, p1, v1, a1);
    EXPECT_LT((p0 - p1).norm(), 1e-12) << t;
    EXPECT_LT((v0 - v1).norm(), 1e-11) << t;
    EXPECT_LT((a0 - a1).norm(), 1e-10) << t;
    TrajectorySample s0, s1;  // the file too: its rows fall on the same phases every period
    f.sample(t, s0);
    f.sample(t + T0, s1);
    EXPECT_LT((s0.pose - s1.pose).norm(), 1e-9) << t;
    EXPECT_LT((s0.q_dot - s1.q_dot).norm(), 1e-7) << t;
  }
}

TEST(Excitation, PlaybackMatchesTheSeries) {
  const ExcitationResult& r = designed();
  EXPECT_LT(r.playback.max_position_error, 1e-6);
  EXPECT_LT(r.playback.max_angle_error, 1e-6);
  // The condition number on pkmd's playback, recomputed here.
  const double c = regressor_condition(model(), ParameterLayout{}, r.base, *r.playback.file,
                                       condition_instants(r.excitation, 250), 2e-4);
  EXPECT_NEAR(c, r.condition_number, 1e-9 * c);
  EXPECT_NEAR(c, r.series_condition_number, 1e-3 * c);
}

TEST(Excitation, SearchImprovesTheConditioning) {
  const ExcitationResult& r = designed();
  EXPECT_GT(r.base.rank, 10);
  EXPECT_LT(r.condition_number, r.initial_condition_number);
  EXPECT_LE(r.initial_condition_number, r.first_random_condition_number);
  EXPECT_LT(r.condition_number, 100.0);  // measured 71.3 (seed 7, 300 steps); the tool's 2000: 48.4
}

TEST(Excitation, CoefficientsLeavingTheWorkspaceAreRefusedNamingTheLimit) {
  // 0.3 m along z about home at z = 0.8 m: the struts pass their 1.15 m end.
  auto e = make_excitation(model(), 20.0, 0.2, one_harmonic((Vec6() << 0, 0, 0.3, 0, 0, 0).finished()));
  ASSERT_TRUE(e) << e.error();
  const Status st = check_excitation(model(), *e, run_file_limits(model()));
  ASSERT_FALSE(st);
  std::printf("[ refused ] %s\n", st.error().c_str());
  EXPECT_NE(st.error().find("stroke limit"), std::string::npos) << st.error();
  EXPECT_NE(st.error().find("strut"), std::string::npos) << st.error();
  // One fast rather than far: 8 cm along z at 5 Hz (harmonic 5 of 1 Hz), 2.5 m/s, 79 m/s^2.
  FourierCoefficients fast;
  fast.sin = Eigen::MatrixXd::Zero(6, 5);
  fast.cos = Eigen::MatrixXd::Zero(6, 5);
  fast.sin(2, 4) = 0.08;
  auto f = make_excitation(model(), 10.0, 1.0, fast);
  ASSERT_TRUE(f) << f.error();
  const Status sf = check_excitation(model(), *f, run_file_limits(model()));
  ASSERT_FALSE(sf);
  std::printf("[ refused ] %s\n", sf.error().c_str());
  EXPECT_NE(sf.error().find("too high"), std::string::npos) << sf.error();
  // Small amplitudes pass.
  auto ok =
      make_excitation(model(), 20.0, 0.2, one_harmonic((Vec6() << 0.01, 0.01, 0.01, 0.02, 0.02, 0.02).finished()));
  ASSERT_TRUE(ok);
  EXPECT_TRUE(check_excitation(model(), *ok, run_file_limits(model())))
      << check_excitation(model(), *ok, run_file_limits(model())).error();
}

TEST(Excitation, DurationTooShortForTwoPeriodsIsRefused) {
  auto e = make_excitation(model(), 12.0, 0.1, one_harmonic(Vec6::Constant(0.01)));  // 1.2 periods of 10 s
  ASSERT_FALSE(e);
  std::printf("[ refused ] %s\n", e.error().c_str());
  EXPECT_NE(e.error().find("too short for two periods"), std::string::npos) << e.error();
  ExcitationOptions o;
  o.duration = 5.0;  // the CLI's shortest: one period of 5 s
  const auto d = design_excitation(model(), ParameterLayout{}, o);
  ASSERT_FALSE(d);
  EXPECT_NE(d.error().find("too short for two periods"), std::string::npos) << d.error();
  o.duration = 150.0;
  const auto l = design_excitation(model(), ParameterLayout{}, o);
  ASSERT_FALSE(l);
  EXPECT_NE(l.error().find("a motion may last"), std::string::npos) << l.error();
}

TEST(Excitation, WholePeriodsFillTheDuration) {
  auto e = make_excitation(model(), 47.0, 0.2, one_harmonic(Vec6::Constant(0.01)));  // 9.4 -> 9 periods
  ASSERT_TRUE(e);
  EXPECT_EQ(e->periods(), 9);
  EXPECT_NEAR(e->period() * 9, 47.0, 1e-12);
  const std::string csv = excitation_csv(*e, 0.005);
  auto f = TrajectoryFile::parse(model(), csv);
  ASSERT_TRUE(f) << f.error();
  EXPECT_EQ(f->duration(), 47.0);
}

}  // namespace
}  // namespace pkmd::ident
