// SPDX-License-Identifier: Apache-2.0
// The strut-space check before a motion starts: accepts the default benchmark, refuses
// out-of-stroke, too-fast, too-hard, singular and discontinuous motions with the reason,
// the time and the pose of the first violation.
#include "pkmd/control/motion_check.hpp"

#include <gtest/gtest.h>

#include <iostream>

#include "independent.hpp"
#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/control/point_to_point.hpp"

namespace pkmd {

// Readable gtest messages.
inline void PrintTo(MotionFault f, std::ostream* os) { *os << to_string(f); }

namespace {

const Model& model() {
  static const Model m = make_model(default_machine());
  return m;
}

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

TEST(MotionCheck, DefaultsAreTheDefaultMachinesDerivedLimits) {
  const MotionLimits d;
  const MotionLimits m = motion_limits_for(model());
  EXPECT_DOUBLE_EQ(m.max_strut_force, 0.6 * 100.0 * 25.0);  // 60 % of k_F I_peak
  EXPECT_DOUBLE_EQ(d.max_strut_force, m.max_strut_force);
  // The default is the derived value rounded down to a round number.
  EXPECT_LE(d.max_strut_acceleration, m.max_strut_acceleration);
  EXPECT_GT(d.max_strut_acceleration, 0.99 * m.max_strut_acceleration);
  EXPECT_DOUBLE_EQ(d.min_cardan_sigma, m.min_cardan_sigma);
  EXPECT_DOUBLE_EQ(d.min_jacobian_rcond, m.min_jacobian_rcond);
  EXPECT_GE(d.min_jacobian_rcond, model().machine.min_jacobian_rcond);
  EXPECT_GE(d.min_cardan_sigma, model().machine.min_cardan_sigma);
}

// Accepts the paper's experiment from home, and reports its figures.
TEST(MotionCheck, AcceptsTheDefaultBenchmark) {
  auto seq = make_benchmark_motion(model(), model().machine.home_pose);
  ASSERT_TRUE(seq) << seq.error();
  const MotionCheckResult r = check_motion(model(), *seq);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_TRUE(r.message.empty());
  const MotionFigures& f = r.figures;
  EXPECT_EQ(f.samples, static_cast<int>(std::ceil(seq->duration() / 0.5e-3)) + 1);

  // The circle alone: its figures (config/palida.yaml: 0.777-1.062 m, cond 10-13).
  auto c = BenchmarkCircle::create(model());
  ASSERT_TRUE(c);
  const MotionCheckResult rc = check_motion(model(), *c);
  ASSERT_TRUE(rc.ok()) << rc.message;
  const MotionFigures& g = rc.figures;
  EXPECT_NEAR(g.q_min.minCoeff(), 0.777, 0.002);
  EXPECT_NEAR(g.q_max.maxCoeff(), 1.062, 0.002);
  EXPECT_GT(g.min_rcond, 0.03);
  EXPECT_LT(g.q_dot_max.maxCoeff(), 1.0);  // struts slower than the TCP on this circle
  EXPECT_LT(g.force_max.maxCoeff(), 0.5 * 2500.0);
  std::cout << "benchmark circle on the default machine: q " << g.q_min.minCoeff() << " .. " << g.q_max.maxCoeff()
            << " m, max |q_dot| " << g.q_dot_max.maxCoeff() << " m/s, max |q_ddot| " << g.q_ddot_max.maxCoeff()
            << " m/s^2, max |f| " << g.force_max.maxCoeff() << " N, min rcond(J_q) " << g.min_rcond << ", min sigma "
            << g.min_sigma << "\n";
  for (int j = 0; j < kNumStruts; ++j)
    std::cout << "  strut " << j << ": q " << g.q_min(j) << " .. " << g.q_max(j) << " m, |q_dot| <= " << g.q_dot_max(j)
              << " m/s, |q_ddot| <= " << g.q_ddot_max(j) << " m/s^2, |f| <= " << g.force_max(j) << " N\n";
}

TEST(MotionCheck, RefusesAnOutOfStrokeTargetAtTheFirstViolation) {
  Pose target = model().machine.home_pose;
  target(2) += 0.45;  // 1.25 m: struts beyond their 1.15 m limit
  auto m = PointToPoint::create(model(), model().machine.home_pose, target);
  ASSERT_TRUE(m);
  const MotionLimits lim;
  const MotionCheckResult r = check_motion(model(), *m, lim);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.fault, MotionFault::stroke_above_max);
  EXPECT_GE(r.strut, 0);
  EXPECT_GT(r.time, 0.0);
  EXPECT_LT(r.time, m->duration());
  EXPECT_DOUBLE_EQ(r.limit, model().machine.stroke_max - lim.stroke_margin);
  EXPECT_GT(r.value, r.limit);
  // The first violation: one period earlier every strut was inside.
  const StrutVec q_before = test::strut_lengths_ref(model(), test::pose_at(*m, r.time - lim.sample_period));
  EXPECT_LE(q_before.maxCoeff(), r.limit);
  EXPECT_LT((r.pose - test::pose_at(*m, r.time)).norm(), 1e-15);
  EXPECT_CONTAINS(r.message, "strut longer than its stroke limit");
  EXPECT_CONTAINS(r.message, "strut " + std::to_string(r.strut + 1));  // named 1..6 like the drives
  EXPECT_CONTAINS(r.message, "limit 1.14 m");
  EXPECT_CONTAINS(r.message, "motion refused at t = ");
  // The margin alone refuses too: 5 mm inside the hard limit is not 10 mm.
  Pose shy = model().machine.home_pose;
  for (double z = shy(2);; z += 1e-4) {
    shy(2) = z;
    if (test::strut_lengths_ref(model(), shy).maxCoeff() > model().machine.stroke_max - 0.005) break;
  }
  auto m2 = PointToPoint::create(model(), model().machine.home_pose, shy);
  ASSERT_TRUE(m2);
  EXPECT_EQ(check_motion(model(), *m2).fault, MotionFault::stroke_above_max);
}

TEST(MotionCheck, RefusesATooFastMotion) {
  BenchmarkCircleConfig cfg;
  cfg.speed = 3.0;  // struts beyond 2 m/s
  cfg.acceleration = 30.0;
  cfg.jerk = 600.0;
  auto c = BenchmarkCircle::create(model(), cfg);
  ASSERT_TRUE(c);
  const MotionCheckResult r = check_motion(model(), *c);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.fault, MotionFault::strut_velocity);
  EXPECT_DOUBLE_EQ(r.limit, 2.0);
  EXPECT_GT(r.value, 2.0);
  EXPECT_GT(r.time, c->cruise_begin() * 0.5);
  EXPECT_CONTAINS(r.message, "strut velocity too high");
  EXPECT_CONTAINS(r.message, "m/s, limit 2 m/s");
}

TEST(MotionCheck, RefusesTooHardAccelerationAndForce) {
  // Vertical: the struts are steep (u_z ~ 0.87), so they take most of the TCP's 150 m/s^2.
  Pose target = model().machine.home_pose;
  target(2) += 0.05;
  PtpLimits hard;
  hard.linear_velocity = 1.5;
  hard.linear_acceleration = 150.0;  // beyond what 65 m/s^2 struts allow
  hard.linear_jerk = 1e5;
  auto m = PointToPoint::create(model(), model().machine.home_pose, target, hard);
  ASSERT_TRUE(m);
  MotionCheckResult r = check_motion(model(), *m);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.fault, MotionFault::strut_acceleration);
  EXPECT_CONTAINS(r.message, "strut acceleration too high");
  EXPECT_CONTAINS(r.message, "m/s^2, limit 65 m/s^2");
  // The benchmark with a force budget below what it needs (~300 N).
  auto c = BenchmarkCircle::create(model());
  ASSERT_TRUE(c);
  MotionLimits lim;
  lim.max_strut_force = 200.0;  // [N]
  r = check_motion(model(), *c, lim);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.fault, MotionFault::strut_force);
  EXPECT_CONTAINS(r.message, "drive force too high");
  lim.max_strut_force = 0.0;  // disabled
  EXPECT_TRUE(check_motion(model(), *c, lim).ok());
}

TEST(MotionCheck, RefusesNearSingularities) {
  auto c = BenchmarkCircle::create(model());
  ASSERT_TRUE(c);
  MotionLimits lim;
  lim.min_jacobian_rcond = 0.05;  // the circle's rcond(J_q) dips to 0.036
  MotionCheckResult r = check_motion(model(), *c, lim);
  EXPECT_EQ(r.fault, MotionFault::jacobian_singular);
  EXPECT_EQ(r.strut, -1);
  EXPECT_LT(r.value, 0.05);
  lim = MotionLimits{};
  lim.min_cardan_sigma = 0.999;  // the circle's struts keep sigma >= 0.987
  r = check_motion(model(), *c, lim);
  EXPECT_EQ(r.fault, MotionFault::cardan_singular);
  EXPECT_GE(r.strut, 0);
  // A looser limit than the machine's is not taken: the machine's threshold still holds.
  lim = MotionLimits{};
  lim.min_jacobian_rcond = 0.0;
  Model strict = model();
  strict.machine.min_jacobian_rcond = 0.05;
  EXPECT_EQ(check_motion(strict, *c, lim).fault, MotionFault::jacobian_singular);
}

// Trajectories that break the contract: a jump in q_d, a q that is not IK(pose), NaN.
class Faulty final : public Trajectory {
 public:
  enum Kind { jump, wrong_q, nan_twist, bad_duration, hour_long, just_too_long, absurdly_long, three_seconds };
  explicit Faulty(Kind k) : kind_(k) {}
  double duration() const override {
    switch (kind_) {
      case bad_duration: return -1.0;
      case hour_long: return 3600.0;
      case just_too_long: return 120.04;
      case absurdly_long: return 1e300;
      case three_seconds: return 3.0;
      default: return 1.0;
    }
  }
  void sample(double t, TrajectorySample& out) const noexcept override {
    Pose p = model().machine.home_pose;
    if (kind_ == jump && t >= 0.5) p(0) += 0.01;  // 10 mm step
    set_at_rest(model(), p, out);
    if (kind_ == wrong_q && t > 0.25) out.q(2) += 1e-6;
    if (kind_ == nan_twist && t > 0.75) out.twist(4) = std::numeric_limits<double>::quiet_NaN();
  }

 private:
  Kind kind_;
};

TEST(MotionCheck, RefusesBrokenTrajectories) {
  MotionCheckResult r = check_motion(model(), Faulty(Faulty::jump));
  EXPECT_EQ(r.fault, MotionFault::discontinuity);
  EXPECT_NEAR(r.time, 0.5, 1e-12);
  EXPECT_CONTAINS(r.message, "desired strut motion jumps");
  r = check_motion(model(), Faulty(Faulty::wrong_q));
  EXPECT_EQ(r.fault, MotionFault::inconsistent);
  EXPECT_EQ(r.strut, 2);
  r = check_motion(model(), Faulty(Faulty::nan_twist));
  EXPECT_EQ(r.fault, MotionFault::non_finite);
  EXPECT_GT(r.time, 0.75);
  r = check_motion(model(), Faulty(Faulty::bad_duration));
  EXPECT_EQ(r.fault, MotionFault::bad_trajectory);
  MotionLimits lim;
  lim.sample_period = 0.0;
  EXPECT_EQ(check_motion(model(), Faulty(Faulty::jump), lim).fault, MotionFault::bad_trajectory);
  // An hour at rest is sound, but checking it in full would hold the supervisor for about
  // 15 s (4 ms per second of motion): refused from its duration alone, without sampling.
  r = check_motion(model(), Faulty(Faulty::hour_long));
  EXPECT_EQ(r.fault, MotionFault::too_long);
  EXPECT_EQ(r.figures.samples, 0);
  EXPECT_CONTAINS(r.message, "3600 s long, more than the 120 s a motion may last");
  // The duration and the limit never read the same, and a huge one is not 300 digits.
  EXPECT_CONTAINS(check_motion(model(), Faulty(Faulty::just_too_long)).message, "120.04 s long, more than the 120 s");
  EXPECT_CONTAINS(check_motion(model(), Faulty(Faulty::absurdly_long)).message, "1e+300 s long, more than the 120 s");
}

// The samples are bounded before the first one, whatever the limits say: 3 s sampled
// every microsecond would be 3 million samples (seconds of the supervisor).
TEST(MotionCheck, RefusesMoreSamplesThanACheckMayTakeBeforeSampling) {
  MotionLimits lim;
  lim.sample_period = 1e-6;
  const MotionCheckResult r = check_motion(model(), Faulty(Faulty::three_seconds), lim);
  EXPECT_EQ(r.fault, MotionFault::bad_trajectory);
  EXPECT_EQ(r.figures.samples, 0);
  EXPECT_CONTAINS(r.message, "3000001 samples, more than the 2000000 a check may take");
  // Absurd periods: no integer overflow on the way to the message.
  lim.sample_period = 1e-300;
  EXPECT_CONTAINS(check_motion(model(), Faulty(Faulty::three_seconds), lim).message, "3e+300 samples");
}

// The pitch b: at 90 deg the cardan angles a and c are not defined apart, and FK's angles
// lose precision as 1/cos(b). `move 0 0 0.8 0 1.5 0` (85.9 deg) was accepted (J_q is well
// conditioned there) and the old FK failed on the way; now refused where b passes the bound.
TEST(MotionCheck, RefusesAPitchBeyondTheBoundNamingTheAngle) {
  Pose tilted = model().machine.home_pose;
  tilted(4) = 1.5;
  auto p = PointToPoint::create(model(), model().machine.home_pose, tilted);
  ASSERT_TRUE(p) << p.error();
  MotionCheckResult r = check_motion(model(), *p);
  EXPECT_EQ(r.fault, MotionFault::pitch);
  EXPECT_GT(std::abs(r.pose(4)), kMaxPitch);
  EXPECT_LT(std::abs(r.pose(4)), kMaxPitch + 1e-3);  // at the first sample past it
  EXPECT_CONTAINS(r.message, "pitch |b| too close to 90 deg (a and c undefined there)");
  EXPECT_CONTAINS(r.message, "limit 80 deg");
  // Negative pitch the same (here J_q's conditioning ends the path before -80 deg).
  tilted(4) = -1.5;
  p = PointToPoint::create(model(), model().machine.home_pose, tilted);
  ASSERT_TRUE(p);
  EXPECT_FALSE(check_motion(model(), *p).ok());
}

// A machine beyond the bound (left there by a fault, moved by hand) must be able to come
// back: a path from there is accepted while |b| does not grow beyond where it has been.
TEST(MotionCheck, AcceptsAMoveBackFromBeyondThePitchBound) {
  Pose there = model().machine.home_pose;
  there(4) = 1.5;
  auto home = PointToPoint::create(model(), there, model().machine.home_pose);
  ASSERT_TRUE(home);
  const MotionCheckResult r = check_motion(model(), *home);
  EXPECT_TRUE(r.ok()) << r.message;
  // Further out, refused; and so is going out again after coming in.
  Pose further = there;
  further(4) = 1.52;
  auto out = PointToPoint::create(model(), there, further);
  ASSERT_TRUE(out);
  EXPECT_EQ(check_motion(model(), *out).fault, MotionFault::pitch);
  Pose less = there;
  less(4) = 1.45;
  Sequence in_and_out;
  ASSERT_TRUE(in_and_out.append(std::make_unique<PointToPoint>(*PointToPoint::create(model(), there, less))));
  ASSERT_TRUE(in_and_out.append(std::make_unique<PointToPoint>(*PointToPoint::create(model(), less, there))));
  EXPECT_EQ(check_motion(model(), in_and_out).fault, MotionFault::pitch);
}

// Every limit the check applies at a sample, from a machine left beyond it (PID's sag under a
// payload leaves the measured pose microns past the stroke margin; `pkmctl home` was refused
// at t = 0 and so was every move: a lockout): a move home is accepted, one further out is
// refused naming where it started, and so is coming back in and going out again.
class MotionCheckFromBeyond : public ::testing::Test {
 protected:
  static Pose home() { return model().machine.home_pose; }
  static std::unique_ptr<Trajectory> ptp(const Pose& a, const Pose& b) {
    auto p = PointToPoint::create(model(), a, b);
    EXPECT_TRUE(p) << p.error();
    return std::make_unique<PointToPoint>(std::move(*p));
  }
  static std::unique_ptr<Trajectory> in_and_out(const Pose& there, const Pose& in) {
    auto seq = std::make_unique<Sequence>();
    EXPECT_TRUE(seq->append(ptp(there, in)));
    EXPECT_TRUE(seq->append(ptp(in, there)));
    return seq;
  }
  // The figures at one pose (a motion that stands there).
  static MotionFigures at(const Pose& p, const MotionLimits& lim = {}) {
    MotionLimits open = lim;
    open.min_cardan_sigma = open.min_jacobian_rcond = 0.0;
    Model loose = model();
    loose.machine.min_cardan_sigma = loose.machine.min_jacobian_rcond = 0.0;
    open.max_strut_force = 1e9;
    const MotionCheckResult r = check_motion(loose, *ptp(p, p), open);
    EXPECT_TRUE(r.ok()) << r.message;
    return r.figures;
  }
  // `there` is beyond the limit `lim` sets, home inside it, `further` farther beyond it.
  static void expect_home_but_not_further(const Pose& there, const Pose& further, MotionFault fault,
                                          const MotionLimits& lim = {}) {
    const MotionCheckResult back = check_motion(model(), *ptp(there, home()), lim);
    EXPECT_TRUE(back.ok()) << to_string(fault) << ": " << back.message;
    const MotionCheckResult from_home = check_motion(model(), *ptp(home(), there), lim);
    EXPECT_EQ(from_home.fault, fault) << "going there from inside is refused: " << from_home.message;
    const MotionCheckResult out = check_motion(model(), *ptp(there, further), lim);
    EXPECT_EQ(out.fault, fault) << out.message;
    EXPECT_CONTAINS(out.message, "the motion started beyond the limit");
    EXPECT_CONTAINS(out.message, "it may come back, not go further than");
    const Pose in = there + 0.5 * (home() - there);
    const MotionCheckResult io = check_motion(model(), *in_and_out(there, in), lim);
    EXPECT_EQ(io.fault, fault) << "back in, then out again: " << io.message;
  }
};

TEST_F(MotionCheckFromBeyond, StrokeBelowTheMarginThePkmctlLockout) {
  // 7 um below the 0.71 m margin, as pkmctl left the machine (strut 4 at 0.709993 m), and
  // halfway between the margin and the hard limit (0.70 m).
  for (const double q_min : {0.709993, 0.705}) {
    Pose there = home();
    while (test::strut_lengths_ref(model(), there).minCoeff() > q_min) there(2) -= 1e-6;
    ASSERT_GT(test::strut_lengths_ref(model(), there).minCoeff(), 0.70);
    Pose further = there;
    further(2) -= 1e-4;
    expect_home_but_not_further(there, further, MotionFault::stroke_below_min);
  }
}

TEST_F(MotionCheckFromBeyond, StrokeAboveTheMargin) {
  Pose there = home();
  there(2) = 1.057;
  const StrutVec q = test::strut_lengths_ref(model(), there);
  ASSERT_GT(q.maxCoeff(), 1.14);
  ASSERT_LT(q.maxCoeff(), 1.15);
  Pose further = there;
  further(2) += 1e-3;
  expect_home_but_not_further(there, further, MotionFault::stroke_above_max);
}

TEST_F(MotionCheckFromBeyond, CardanJointsCloserThanTheMargin) {
  Pose there = home();
  there(0) = 0.12;
  there(4) = 0.3;
  const double s_there = at(there).min_sigma, s_home = at(home()).min_sigma;
  ASSERT_LT(s_there, s_home);
  MotionLimits lim;
  lim.min_cardan_sigma = 0.5 * (s_there + s_home);
  Pose further = there;
  further(0) += 0.01;
  ASSERT_LT(at(further).min_sigma, s_there);
  expect_home_but_not_further(there, further, MotionFault::cardan_singular, lim);
}

TEST_F(MotionCheckFromBeyond, JacobianWorseConditionedThanTheMargin) {
  Pose there = home();
  there(5) = 0.5;
  const double r_there = at(there).min_rcond, r_home = at(home()).min_rcond;
  ASSERT_LT(r_there, r_home);
  MotionLimits lim;
  lim.min_jacobian_rcond = 0.5 * (r_there + r_home);
  Pose further = there;
  further(5) += 0.02;
  ASSERT_LT(at(further).min_rcond, r_there);
  expect_home_but_not_further(there, further, MotionFault::jacobian_singular, lim);
}

TEST_F(MotionCheckFromBeyond, HoldingForceAboveTheBudget) {
  // A heavy platform: at the low pose holding it takes more than at home.
  Pose there = home();
  there(2) = 0.6;
  const double f_there = at(there).force_max.maxCoeff(), f_home = at(home()).force_max.maxCoeff();
  ASSERT_GT(f_there, f_home);
  MotionLimits lim;
  lim.max_strut_force = f_there - 0.02 * (f_there - f_home);
  Pose further = there;
  further(2) -= 0.01;
  ASSERT_GT(at(further).force_max.maxCoeff(), f_there);
  expect_home_but_not_further(there, further, MotionFault::strut_force, lim);
}

}  // namespace
}  // namespace pkmd
