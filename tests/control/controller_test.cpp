// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "alloc_counter.hpp"
#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/control/gain_design.hpp"
#include "pkmd/sim/plant.hpp"

using namespace pkmd;

namespace {

const Model& model() {
  static const Model k = make_model(default_machine());
  return k;
}

ControllerGains default_gains() {
  LoopDesign d;
  ControllerGains g;
  g.pid = design_gains(d, 40.0);
  g.feedforward = g.decoupled = design_gains(d, 0.0);  // PDs: the law's parts one at a time
  g.nominal_inertia = 5.0;
  return g;
}

EncoderCounts counts_of(const StrutVec& q) {
  EncoderCounts c;
  for (int j = 0; j < kNumStruts; ++j)
    c[j] = static_cast<std::int32_t>(std::lround(q(j) / model().machine.drives.encoder_resolution));
  return c;
}

struct Fixture : ::testing::Test {
  Controller ctrl{model(), ControlMode::decoupled, default_gains(), ControllerLimits{}, 5e-4};
  TrajectorySample rest;
  EncoderCounts home;
  void SetUp() override {
    set_at_rest(model(), model().machine.home_pose, rest);
    home = counts_of(rest.q);
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
  }
};

}  // namespace

// At rest on target, every model mode commands exactly the gravity-holding currents
// J_q^-T g / k_F: checked against the plant's own holding currents for an ideal plant.
TEST_F(Fixture, AtRestModelModesCommandGravityCompensation) {
  sim::Plant plant(model().machine, sim::PlantConfig::ideal(), model().machine.home_pose);
  const StrutVec hold = plant.holding_currents();
  for (ControlMode m : {ControlMode::feedforward, ControlMode::decoupled}) {
    ctrl.set_mode(m);
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    ControllerOutput out;
    ASSERT_EQ(ctrl.step(home, rest, out), ControllerStatus::ok);
    // Quantisation of q to 1 um leaves a residual PD term of at most kp * 0.5 um * M_q.
    EXPECT_LT((out.current - hold).cwiseAbs().maxCoeff(), 0.02) << to_string(m);
  }
}

// The PD correction: in mode decoupled it is M_q times the acceleration correction, in
// mode feedforward m_nom times it. A pure position error isolates it.
TEST_F(Fixture, CorrectionIsScaledByTheModesInertia) {
  TrajectorySample off = rest;
  off.q(2) += 100e-6;  // desired 100 um longer than measured on drive 3
  ControllerOutput base, out;
  for (ControlMode m : {ControlMode::feedforward, ControlMode::decoupled}) {
    ctrl.set_mode(m);
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    ctrl.step(home, rest, base);
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    ctrl.step(home, off, out);
    const StrutVec df = out.force - base.force;
    const double kp = default_gains().decoupled.kp;
    if (m == ControlMode::feedforward) {
      StrutVec expect = StrutVec::Zero();
      expect(2) = 5.0 * kp * 100e-6;
      EXPECT_LT((df - expect).norm(), 1e-9 * kp);
    } else {
      // Column 3 of M_q: decoupling couples every drive.
      IkData<double> ik;
      inverse_kinematics(model(), model().machine.home_pose, ik);
      Mat6 M;
      mass_matrix(model(), ik, M);
      ActuatorSpace as;
      as.compute(actuator_jacobian(ik), 1e-3);
      const StrutVec expect = as.mass_matrix(M).col(2) * (kp * 100e-6);
      // M_q is taken at the measured pose (FK of 1 um counts): 1e-4 covers that difference.
      EXPECT_LT((df - expect).norm(), 1e-4 * expect.norm());
      EXPECT_GT(std::abs(df(0)), 1e-3);  // off-diagonal coupling is real
    }
  }
}

TEST_F(Fixture, CurrentsSaturateAtTheLimit) {
  ControllerLimits lim;
  lim.current = 5.0;  // [A]
  ctrl.set_limits(lim);
  TrajectorySample far = rest;
  far.q(0) += 2e-3;  // 2 mm x kp x (M_q)_11 is about 900 N: 9 A
  ControllerOutput out;
  ASSERT_EQ(ctrl.step(home, far, out), ControllerStatus::ok);
  EXPECT_EQ(out.saturated & 1u, 1u);
  EXPECT_DOUBLE_EQ(std::abs(out.current(0)), 5.0);
  EXPECT_GT(std::abs(out.force(0)), 5.0 * model().machine.drives.force_constant);
}

TEST_F(Fixture, SupervisionTripsAndLatches) {
  ControllerOutput out;
  TrajectorySample far = rest;
  far.q(4) += ControllerLimits{}.following_error * 1.01;
  EXPECT_EQ(ctrl.step(home, far, out), ControllerStatus::following_error);
  EXPECT_EQ(out.fault_drive, 4);
  EXPECT_TRUE(out.current.isZero());
  // Latched: a good cycle afterwards still reports the fault and commands nothing.
  EXPECT_EQ(ctrl.step(home, rest, out), ControllerStatus::following_error);
  EXPECT_TRUE(out.current.isZero());
  ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
  EXPECT_EQ(ctrl.step(home, rest, out), ControllerStatus::ok);

  EncoderCounts jump = home;
  jump[1] += 3000;  // 3 mm in one cycle
  EXPECT_EQ(ctrl.step(jump, rest, out), ControllerStatus::encoder_jump);
  EXPECT_EQ(out.fault_drive, 1);

  ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
  ControllerLimits tight;
  tight.strut_velocity = 0.1;
  ctrl.set_limits(tight);
  EncoderCounts moved = home;
  moved[3] += 1500;  // 1.5 mm in 0.5 ms: 3 m/s raw, filtered well above 0.1 m/s
  TrajectorySample follow = rest;
  follow.q(3) += 1.5e-3;
  EXPECT_EQ(ctrl.step(moved, follow, out), ControllerStatus::velocity_limit);
}

// After skipped slots the measurement spans several periods: the velocity estimate divides by
// the real interval, so a strut at 0.4 m/s over 4 periods is not taken for 1.6 m/s (over the
// 1.5 m/s limit), and the jump check allows four periods' travel.
TEST_F(Fixture, ALateCycleIsNotMistakenForAFastStrut) {
  ControllerOutput out;
  ControllerLimits lim;
  ctrl.set_limits(lim);
  TrajectorySample d = rest;
  EncoderCounts c = home;
  const int step_counts = 800;  // 0.8 mm per 4 periods (2 ms) = 0.4 m/s
  double v_one = 0, v_four = 0;
  for (int k = 1; k <= 40; ++k) {  // a steady 0.4 m/s, one measurement every 4 periods
    c[2] += step_counts;
    d.q(2) += step_counts * model().machine.drives.encoder_resolution;
    d.q_dot(2) = 0.4;
    ASSERT_EQ(ctrl.step(c, d, out, 4.0), ControllerStatus::ok) << k;
    v_four = out.q_dot(2);
  }
  EXPECT_NEAR(v_four, 0.4, 0.01);
  // The same measurements taken as one period apart would be 1.6 m/s: the limit.
  ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
  c = home;
  d = rest;
  ControllerStatus st = ControllerStatus::ok;
  for (int k = 1; k <= 40 && st == ControllerStatus::ok; ++k) {
    c[2] += step_counts;
    d.q(2) += step_counts * model().machine.drives.encoder_resolution;
    st = ctrl.step(c, d, out);
    v_one = out.q_dot(2);
  }
  EXPECT_EQ(st, ControllerStatus::velocity_limit);
  EXPECT_GT(v_one, lim.strut_velocity);
  // The jump check: 3 mm over 2 periods is 1.5 mm per period, under the 2 mm limit.
  ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
  EncoderCounts far = home;
  far[1] += 3000;
  EXPECT_NE(ctrl.step(far, rest, out, 2.0), ControllerStatus::encoder_jump);
}

// Counts marked as estimates (a missed TPDO, extrapolated) are no evidence of a jump: strut 2
// stands still, the estimates drift 1 mm per period away from it (a rate corrupted by an
// earlier estimate), and the next measurement finds it where it was: 0 m moved, no jump, no
// speed. (Judged against the last estimate, that measurement was a 3 mm step in one period.)
TEST_F(Fixture, AnEstimateOffTheStandingStrutIsNoJumpWhenTheMeasurementReturns) {
  ControllerLimits lim;
  lim.strut_velocity = 100.0;  // the jump check alone
  ctrl.set_limits(lim);
  ControllerOutput out;
  constexpr std::uint8_t estimate_2 = kAllFresh & ~(1u << 2);
  EncoderCounts c = home;
  for (int k = 1; k <= 3; ++k) {
    c[2] = home[2] + 1000 * k;  // [counts] 1 mm per period: within the 2 mm step the check allows
    ASSERT_EQ(ctrl.step(c, rest, out, 1.0, estimate_2), ControllerStatus::ok) << k;
  }
  EXPECT_EQ(ctrl.step(home, rest, out), ControllerStatus::ok) << "drive " << out.fault_drive;
  EXPECT_NEAR(out.q_dot(2), 0.0, 1e-9) << "nothing moved between the two measurements";
}

// The speed of a measurement is taken over the time since the last one: a strut at a steady
// 0.4 m/s whose positions were estimates for 3 periods (held at the last measurement, as a
// strut known to stand) is still at 0.4 m/s when the next measurement comes, not 1.6 m/s
// (the 4 periods' travel in one period).
TEST_F(Fixture, TheSpeedOfAMeasurementIsTakenSinceTheLastMeasurement) {
  ControllerLimits lim;
  lim.strut_velocity = 100.0;  // to read the estimate, not the trip
  ctrl.set_limits(lim);
  ControllerOutput out;
  constexpr std::uint8_t estimate_2 = kAllFresh & ~(1u << 2);
  constexpr int step_counts = 200;  // 0.2 mm per period (0.5 ms) = 0.4 m/s
  TrajectorySample d = rest;
  d.q_dot(2) = 0.4;
  EncoderCounts c = home;
  int true_counts = home[2];
  for (int k = 1; k <= 40; ++k) {
    true_counts += step_counts;
    c[2] = true_counts;
    d.q(2) = true_counts * model().machine.drives.encoder_resolution;
    ASSERT_EQ(ctrl.step(c, d, out), ControllerStatus::ok) << k;
  }
  ASSERT_NEAR(out.q_dot(2), 0.4, 1e-3);
  for (int k = 1; k <= 3; ++k) {  // c[2] held at the last measurement
    true_counts += step_counts;
    d.q(2) = true_counts * model().machine.drives.encoder_resolution;
    ASSERT_EQ(ctrl.step(c, d, out, 1.0, estimate_2), ControllerStatus::ok) << k;
  }
  true_counts += step_counts;
  c[2] = true_counts;
  d.q(2) = true_counts * model().machine.drives.encoder_resolution;
  ASSERT_EQ(ctrl.step(c, d, out), ControllerStatus::ok);
  EXPECT_NEAR(out.q_dot(2), 0.4, 1e-3);
}

// A real jump hidden behind estimates still trips when it is measured: after 3 estimates the
// measurement may have moved 4 periods' worth (8 mm); 9 mm is a jump, in that cycle.
TEST_F(Fixture, AJumpMeasuredAfterEstimatesStillTrips) {
  ControllerOutput out;
  constexpr std::uint8_t estimate_2 = kAllFresh & ~(1u << 2);
  for (int k = 1; k <= 3; ++k) ASSERT_EQ(ctrl.step(home, rest, out, 1.0, estimate_2), ControllerStatus::ok) << k;
  EncoderCounts jump = home;
  jump[2] += 9000;  // 9 mm
  EXPECT_EQ(ctrl.step(jump, rest, out), ControllerStatus::encoder_jump);
  EXPECT_EQ(out.fault_drive, 2);
}

// A mode change at rest is bumpless. Before, decoupled -> pid dropped every current from
// the gravity-holding 0.52 A to 0 in one cycle (the integrator was zeroed and pid has no
// feedforward) and the platform sagged 390 um; pid -> pid did the same to a settled PID.
TEST_F(Fixture, ModeChangeAtRestKeepsTheForce) {
  ControllerOutput out;
  for (int i = 0; i < 10; ++i) ASSERT_EQ(ctrl.step(home, rest, out), ControllerStatus::ok);
  const StrutVec holding = out.current;
  ASSERT_GT(holding.cwiseAbs().minCoeff(), 0.3);  // gravity, from the feedforward
  for (ControlMode m :
       {ControlMode::pid, ControlMode::pid, ControlMode::feedforward, ControlMode::pid, ControlMode::decoupled}) {
    ctrl.set_mode(m);
    ASSERT_EQ(ctrl.step(home, rest, out), ControllerStatus::ok);
    // The PD terms and quantisation differ by a few mA; the load stays carried.
    EXPECT_LT((out.current - holding).cwiseAbs().maxCoeff(), 0.01) << to_string(m) << "\n" << out.current.transpose();
    for (int i = 0; i < 200; ++i) ASSERT_EQ(ctrl.step(home, rest, out), ControllerStatus::ok);
    EXPECT_LT((out.current - holding).cwiseAbs().maxCoeff(), 0.01) << to_string(m) << " settled";
  }
}

// Inconsistent counts at enable (one drive off by 30 %) fail forward kinematics. The pose
// left behind is the guess, not the diverged iterate: the next reset with good counts from
// measured_pose() succeeds (before, it kept failing until the daemon was restarted).
TEST_F(Fixture, AFailedResetLeavesTheGuessNotTheDivergedPose) {
  EncoderCounts bad = home;
  bad[2] = static_cast<std::int32_t>(1.3 * bad[2]);
  const Pose guess = ctrl.measured_pose();
  EXPECT_EQ(ctrl.reset(bad, guess), ControllerStatus::fk_failed);
  EXPECT_EQ(ctrl.measured_pose(), guess);
  EXPECT_EQ(ctrl.reset(home, ctrl.measured_pose()), ControllerStatus::ok);
  EXPECT_LT((ctrl.measured_pose() - model().machine.home_pose).norm(), 1e-5);
}

// A non-finite desired motion (a trajectory bug) is a fault with zero currents, not a NaN
// current that the drive link would send as 0 A while the controller reports ok.
TEST_F(Fixture, ANonFiniteDesiredMotionIsAFault) {
  for (int what = 0; what < 3; ++what) {
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    TrajectorySample d = rest;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (what == 0) d.accel(2) = nan;
    if (what == 1) d.twist(4) = std::numeric_limits<double>::infinity();
    if (what == 2) d.q_dot(1) = nan;
    ControllerOutput out;
    EXPECT_EQ(ctrl.step(home, d, out), ControllerStatus::desired_invalid) << what;
    EXPECT_TRUE(out.current.isZero()) << what;
  }
}

TEST(Controller, RefusesToRunBeforeReset) {
  Controller c(model(), ControlMode::pid, default_gains(), ControllerLimits{}, 5e-4);
  TrajectorySample rest;
  set_at_rest(model(), model().machine.home_pose, rest);
  ControllerOutput out;
  EXPECT_EQ(c.step(counts_of(rest.q), rest, out), ControllerStatus::not_initialised);
  EXPECT_TRUE(out.current.isZero());
}

// A mode outside the enum (corrupted memory) runs no law: the controller faults with zero
// currents instead of running another mode's law with another mode's gains.
TEST(Controller, AModeOutsideTheEnumFaultsInsteadOfRunningAnotherModesLaw) {
  Controller c(model(), static_cast<ControlMode>(3), default_gains(), ControllerLimits{}, 5e-4);
  TrajectorySample rest;
  set_at_rest(model(), model().machine.home_pose, rest);
  const EncoderCounts home = counts_of(rest.q);
  ASSERT_EQ(c.reset(home, model().machine.home_pose), ControllerStatus::ok);
  ControllerOutput out;
  EXPECT_EQ(c.step(home, rest, out), ControllerStatus::mode_invalid);
  EXPECT_TRUE(out.current.isZero());
  EXPECT_EQ(c.fault(), ControllerStatus::mode_invalid);  // latched like every fault
  EXPECT_EQ(c.step(home, rest, out), ControllerStatus::mode_invalid);
}

TEST_F(Fixture, StepAllocatesNothing) {
  ControllerOutput out;
  TrajectorySample d = rest;
  test::AllocationScope scope;
  for (int mode = 0; mode < 3; ++mode) {
    ctrl.set_mode(static_cast<ControlMode>(mode));
    for (int i = 0; i < 2000; ++i) {
      d.q(0) = rest.q(0) + 1e-6 * (i % 50);
      ctrl.step(home, d, out);
    }
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(out.status, ControllerStatus::ok);
}

namespace {
// A drive moving as q_j(t) = q_rest,j + A sin(w t), sampled every period and quantised to the
// encoder's 1 um: the analytic motion the estimators are judged against.
struct Sine {
  double A = 2e-3, w = 2 * std::numbers::pi * 10.0;  // [m], [rad/s]: 0.13 m/s, 7.9 m/s^2
  double q(double t) const { return A * std::sin(w * t); }
  double v(double t) const { return A * w * std::cos(w * t); }
  double a(double t) const { return -A * w * w * std::sin(w * t); }
};

// Least-squares slope of y on x (both zero-mean over whole periods).
double slope(const std::vector<double>& x, const std::vector<double>& y) {
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += x[i] * y[i];
    sxx += x[i] * x[i];
  }
  return sxy / sxx;
}

// Steps `c` over `periods` of the sine on every drive, the desired motion 50 um ahead of the
// measured one (a constant error: its true rate is 0); calls f(t, out) after the settling
// of the filter (the first 0.05 s are skipped).
template <class F>
void run_sine(Controller& c, const TrajectorySample& rest, double seconds, F f) {
  const Sine s;
  const double T = c.period();
  ControllerOutput out;
  for (int k = 0; k * T < seconds; ++k) {
    const double t = k * T;
    StrutVec q = rest.q.array() + s.q(t);
    TrajectorySample d = rest;
    d.q = q.array() + 50e-6;
    d.q_dot.setConstant(s.v(t));
    d.q_ddot.setConstant(s.a(t));
    ASSERT_EQ(c.step(counts_of(q), d, out), ControllerStatus::ok) << "t " << t;
    if (t >= 0.05) f(t, out);
  }
}
}  // namespace

// The velocity estimators against the analytic motion. The measured estimate is the true
// velocity delayed by the backward difference's T/2 and the discrete filter's T (1 - a) / a
// (a = 1 - exp(-2 pi f_c T)): 0.38 ms at 2 kHz and 500 Hz, so q_d' - that reads the error's
// rate high by 0.38 ms x q''. Matched, the desired positions
// pass the same difference and filter and the lag cancels: what is left is the encoder's
// quantisation, uncorrelated with the acceleration. Judged by the regression slope of the
// error rate on q'' over 1 s (50 periods of the sine).
TEST_F(Fixture, TheMatchedErrorRateHasNoLagTermTheMeasuredOneHasTheFiltersLag) {
  const double T = ctrl.period();
  const double a = 1 - std::exp(-2 * std::numbers::pi * default_gains().velocity_filter_hz * T);
  const double tau = T / 2 + T * (1 - a) / a;  // [s]
  const Sine s;
  for (VelocityEstimate ve : {VelocityEstimate::measured, VelocityEstimate::matched}) {
    ControllerGains g = default_gains();
    g.velocity_estimate = ve;
    ctrl.set_gains(g);
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    std::vector<double> acc, rate, lag_err;
    run_sine(ctrl, rest, 1.05, [&](double t, const ControllerOutput& out) {
      acc.push_back(s.a(t));
      rate.push_back(out.error_rate(2));
      lag_err.push_back(out.q_dot(2) - s.v(t - tau));  // the measured estimate vs the delayed truth
    });
    const double k = slope(acc, rate);  // [s]: the error rate per unit acceleration
    if (ve == VelocityEstimate::measured) {
      EXPECT_NEAR(k, tau, 0.05 * tau) << "measured: the lag term";
      // The delayed truth within the quantisation's noise: 1 um per 0.5 ms, filtered.
      double rms = 0;
      for (double x : lag_err) rms += x * x;
      rms = std::sqrt(rms / static_cast<double>(lag_err.size()));
      EXPECT_LT(rms, 2e-3) << "measured estimate vs v(t - tau) [m/s]";
      EXPECT_LT(rms, 0.05 * s.A * s.w);
    } else {
      EXPECT_LT(std::abs(k), 0.03 * tau) << "matched: no lag term, slope " << k;
    }
  }
}

// The feedforward lead: f_ff for when the current acts. Oracle: a second controller with
// lead 0, stepped with the desired motion 1.5 periods later, computes f_ff at that instant
// directly.
TEST(Controller, TheFeedforwardLeadGivesTheForceOfTheInstantTheCurrentActs) {
  const double T = 5e-4;
  auto motion = make_benchmark_motion(model(), model().machine.home_pose);
  ASSERT_TRUE(motion);
  ControllerGains lead = default_gains(), none = default_gains();
  lead.feedforward_lead = 1.5;
  none.feedforward_lead = 0.0;
  lead.friction_coulomb.fill(0.0);  // the rigid-body part; friction steps at reversals
  none.friction_coulomb.fill(0.0);
  Controller a(model(), ControlMode::feedforward, lead, ControllerLimits{}, T);
  Controller late(model(), ControlMode::feedforward, none, ControllerLimits{}, T);
  Controller now(model(), ControlMode::feedforward, none, ControllerLimits{}, T);
  TrajectorySample d, d_late;
  motion->sample(0.0, d);
  const EncoderCounts c = counts_of(d.q);
  for (Controller* x : {&a, &late, &now}) ASSERT_EQ(x->reset(c, d.pose), ControllerStatus::ok);
  ControllerOutput oa, ol, on;
  double err_lead = 0, err_none = 0;
  int outliers = 0, cycles = 0;
  for (int k = 0; (k + 2) * T < motion->duration(); ++k) {
    motion->sample(k * T, d);
    motion->sample((k + 1.5) * T, d_late);
    // The counts follow the desired motion so that no limit trips; the PD terms are the same.
    const EncoderCounts ck = counts_of(d.q);
    ASSERT_EQ(a.step(ck, d, oa), ControllerStatus::ok);
    ASSERT_EQ(now.step(ck, d, on), ControllerStatus::ok);
    ASSERT_EQ(late.step(ck, d_late, ol), ControllerStatus::ok);
    if (k == 0) continue;  // the lead has no previous cycle yet
    const double e_lead = (oa.feedforward - ol.feedforward).cwiseAbs().maxCoeff();
    const double e_none = (on.feedforward - ol.feedforward).cwiseAbs().maxCoeff();
    if (e_lead > 0.05 * e_none) ++outliers;
    ++cycles;
    err_lead += e_lead * e_lead;
    err_none += e_none * e_none;
  }
  // Measured: RMS 10 %, all of it in the two cycles at each of the profiles' jerk steps
  // (0.7 % of the cycles), which no extrapolation sees coming; elsewhere below 1 %.
  EXPECT_LT(std::sqrt(err_lead), 0.15 * std::sqrt(err_none));
  EXPECT_LT(outliers, cycles / 100) << "cycles where the lead leaves more than 5 % of the delay's error";
}

// The model modes' integral acts on a drive while its desired motion moves faster than the
// friction ramp. Standing or creeping, it takes only the error beyond the drive's friction
// deadband F_c / (w kp): within it static friction holds the drive, and an integrator winding
// against that breaks it loose in steps (the settle test of the process suite saw 16 um of
// ripple that way); beyond it the error is one friction cannot explain (a stop's transient
// left in the integral: the hostile test found a machine standing 230 um off home for ever).
// Mode pid integrates at standstill too: it has nothing else against gravity.
TEST_F(Fixture, TheModelModesIntegrateWhileMovingAndBeyondTheFrictionDeadbandWhileStanding) {
  ControllerGains g = default_gains();
  g.decoupled = g.feedforward = g.pid;  // with integral action
  ctrl.set_gains(g);
  // Force change over 400 steps (0.2 s) towards d, from the first of them.
  const auto growth = [&](const TrajectorySample& d) {
    ControllerOutput first, out;
    EXPECT_EQ(ctrl.step(home, d, first), ControllerStatus::ok);
    for (int i = 0; i < 400; ++i) EXPECT_EQ(ctrl.step(home, d, out), ControllerStatus::ok);
    return std::abs(out.force(1) - first.force(1));
  };
  for (ControlMode m : {ControlMode::feedforward, ControlMode::decoupled, ControlMode::pid}) {
    ctrl.set_mode(m);
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    // The deadband of drive 2: 15 N over m_nom kp (117 um) or (M_q)_22 kp (about 30 um).
    TrajectorySample in_band = rest, beyond = rest;
    in_band.q(1) += 15e-6;
    beyond.q(1) += 400e-6;
    if (m == ControlMode::pid) {
      EXPECT_GT(growth(in_band), 1.0) << "pid integrates at standstill [N]";
      continue;
    }
    EXPECT_LT(growth(in_band), 1e-9) << to_string(m) << ": held within the deadband [N]";
    TrajectorySample creeping = in_band;
    creeping.q_dot(1) = 0.5 * g.friction_velocity;  // below the friction ramp: standing still
    EXPECT_LT(growth(creeping), 1e-9) << to_string(m) << ": a creeping drive is held [N]";
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    EXPECT_GT(growth(beyond), 1.0) << to_string(m) << ": beyond the deadband it integrates [N]";
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    TrajectorySample moving = in_band;
    moving.q_dot(1) = 2.0 * g.friction_velocity;  // the drive's desired motion moves
    EXPECT_GT(growth(moving), 1.0) << to_string(m) << ": integrates while moving [N]";
  }
}

// The matched estimate against an error with a known rate: desired = measured + B sin(w2 t),
// so e' = B w2 cos(w2 t) exactly, with the measured motion the sine of 10 Hz above. The
// estimate is H(e'): the regression slope of it on e'(t - tau) is 1 within 5 %, on q'' 0.
// Also with every other sample missing (periods = 2: a late cycle each time), where the
// difference spans two periods.
TEST_F(Fixture, TheMatchedErrorRateIsTheErrorsOwnRateDelayedByTheEstimate) {
  const Sine s;
  const double B = 30e-6, w2 = 2 * std::numbers::pi * 7.0;  // [m], [rad/s]
  for (int stride : {1, 2}) {
    ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
    const double T = ctrl.period(), Ts = stride * T;
    const double a = 1 - std::exp(-2 * std::numbers::pi * default_gains().velocity_filter_hz * T);
    const double tau = Ts / 2 + Ts * (1 - a) / a;  // the difference over Ts, the filter per step
    std::vector<double> rate, truth, acc;
    ControllerOutput out;
    for (int k = 0; k * T < 1.05; k += stride) {
      const double t = k * T;
      const StrutVec q = rest.q.array() + s.q(t);
      TrajectorySample d = rest;
      d.q = q.array() + B * std::sin(w2 * t);
      ASSERT_EQ(ctrl.step(counts_of(q), d, out, stride), ControllerStatus::ok);
      if (t < 0.05) continue;
      rate.push_back(out.error_rate(4));
      truth.push_back(B * w2 * std::cos(w2 * (t - tau)));
      acc.push_back(s.a(t));
    }
    EXPECT_NEAR(slope(truth, rate), 1.0, 0.05) << "stride " << stride;
    EXPECT_LT(std::abs(slope(acc, rate)), 0.03 * tau) << "stride " << stride;
  }
}

// After a reset, a drive whose position is an estimate (its TPDO missed) has no measured
// error to take a rate from: its first measurement starts its rate at 0. Before, the
// estimate's error was taken as the last measurement, and the measurement 20 cycles later,
// 40 um off it, read as a rate of 3.0 mm/s.
TEST_F(Fixture, AfterAResetADrivesFirstMeasurementStartsItsErrorRate) {
  EncoderCounts stale = home;
  stale[3] += 40;  // an estimate 40 um off the drive's true position
  ControllerOutput out;
  const std::uint8_t without_3 = kAllFresh & ~(1u << 3);
  for (int i = 0; i < 20; ++i) ASSERT_EQ(ctrl.step(stale, rest, out, 1.0, without_3), ControllerStatus::ok);
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(ctrl.step(home, rest, out), ControllerStatus::ok);
    EXPECT_LT(std::abs(out.error_rate(3)), 1e-9) << "cycle " << i;
  }
}

// A mode change or new gains at standstill keep the force: the first step in the new mode
// commands the last step's force, its integral taking up the difference. Measured before
// (the integral zeroed at every change): after a feedforward motion with a standing error,
// feedforward -> decoupled stepped the force by 19 N, decoupled -> pid by 75 N.
TEST_F(Fixture, AModeOrGainsChangeAtStandstillTakesOverTheLastForce) {
  ControllerGains g = default_gains();
  g.decoupled = g.feedforward = g.pid;  // with integral action
  ctrl.set_gains(g);
  ctrl.set_mode(ControlMode::feedforward);
  ASSERT_EQ(ctrl.reset(home, model().machine.home_pose), ControllerStatus::ok);
  TrajectorySample d = rest;
  d.q(1) += 50e-6;  // a standing error of 50 um on drive 2, integrated while "moving"
  d.q_dot(1) = 1e-3;
  ControllerOutput out;
  for (int i = 0; i < 200; ++i) ASSERT_EQ(ctrl.step(home, d, out), ControllerStatus::ok);
  d.q_dot(1) = 0.0;  // standing: the integral holds
  ASSERT_EQ(ctrl.step(home, d, out), ControllerStatus::ok);
  for (ControlMode m : {ControlMode::decoupled, ControlMode::pid, ControlMode::feedforward, ControlMode::decoupled}) {
    const StrutVec before = out.force;
    ctrl.set_mode(m);
    ASSERT_EQ(ctrl.step(home, d, out), ControllerStatus::ok);
    EXPECT_LT((out.force - before).cwiseAbs().maxCoeff(), 1e-6) << "into " << to_string(m);
  }
  ControllerGains softer = g;
  softer.decoupled.ki *= 0.5;
  softer.decoupled.kp *= 0.8;
  const StrutVec before = out.force;
  ctrl.set_gains(softer);
  ASSERT_EQ(ctrl.step(home, d, out), ControllerStatus::ok);
  EXPECT_LT((out.force - before).cwiseAbs().maxCoeff(), 1e-6) << "new gains";
}

// The friction estimate is per drive (identified drive by drive): drive j's Coulomb and viscous
// values act on drive j alone, f_j = F_c,j ramp(v_j) + b_j v_j.
TEST_F(Fixture, TheFrictionEstimateIsEachDrivesOwn) {
  ControllerGains uniform = default_gains(), per_drive = default_gains();
  for (std::size_t j = 0; j < kNumStruts; ++j) {
    per_drive.friction_coulomb[j] = uniform.friction_coulomb[j] + 5.0 * static_cast<double>(j);   // [N]
    per_drive.friction_viscous[j] = uniform.friction_viscous[j] + 10.0 * static_cast<double>(j);  // [N s/m]
  }
  Controller a(model(), ControlMode::feedforward, uniform, ControllerLimits{}, 5e-4);
  Controller b(model(), ControlMode::feedforward, per_drive, ControllerLimits{}, 5e-4);
  ASSERT_EQ(a.reset(home, model().machine.home_pose), ControllerStatus::ok);
  ASSERT_EQ(b.reset(home, model().machine.home_pose), ControllerStatus::ok);
  TrajectorySample d = rest;
  const double v = 0.01;  // [m/s], far beyond the Coulomb ramp (2e-4 m/s)
  d.q_dot.setConstant(v);
  ControllerOutput oa, ob;
  ASSERT_EQ(a.step(home, d, oa), ControllerStatus::ok);
  ASSERT_EQ(b.step(home, d, ob), ControllerStatus::ok);
  for (int j = 0; j < kNumStruts; ++j)
    EXPECT_NEAR(ob.feedforward(j) - oa.feedforward(j), 5.0 * j + 10.0 * j * v, 1e-9) << "drive " << j + 1;
}
