// SPDX-License-Identifier: Apache-2.0
// Self-checks of the brute-force oracle. It is the reference the fast dynamics is judged by,
// so it is checked here against what can be derived by hand (a single rigid body, a point
// mass on a strut, the strut's angular velocity), against itself along independent paths
// (kinetic energy from M and from the body velocities; Q with no velocity against M), for
// convergence of its finite differences, and by the power balance theta_dot^T Q = d(T+V)/dt.
#include "oracle/brute_force.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <string>

namespace pkmd::oracle {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Measured figures go to the test report (--gtest_output=xml); nothing is printed.
void record(const std::string& key, double value) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", value);
  ::testing::Test::RecordProperty(key, buf);
}

double rel(const Mat6& a, const Mat6& b) { return (a - b).norm() / b.norm(); }

// The platform's tensor about its COM, platform frame, written out here from machine.hpp's
// definition (products = the off-diagonal tensor elements Ixy, Ixz, Iyz).
Mat3 platform_tensor(const PlatformBody& p) {
  Mat3 I;
  I << p.inertia.x(), p.products.x(), p.products.y(), p.products.x(), p.inertia.y(), p.products.z(), p.products.y(),
      p.products.z(), p.inertia.z();
  return I;
}

struct Fixture : ::testing::Test {
  Machine m = default_machine();
};

using Geometry = Fixture;
using MassMatrix = Fixture;
using Dynamics = Fixture;

TEST(Rotations, EulerRoundTripAndElementaryAxes) {
  PoseSampler rng(default_machine(), 11);
  for (int i = 0; i < 200; ++i) {
    const Pose p = rng.next();
    const Mat3 R = rotation_from_pose(p);
    EXPECT_LT((R.transpose() * R - Mat3::Identity()).norm(), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    EXPECT_LT((pose_from(p.head<3>(), R) - p).norm(), 1e-13);
  }
  // Rz(g) Ry(b) Rx(a): the third column of Rx(a) alone is (0, -sin a, cos a), and the order matters.
  const Mat3 Rx = rotation_from_euler(0.3, 0, 0);
  EXPECT_LT((Rx.col(2) - Vec3(0, -std::sin(0.3), std::cos(0.3))).norm(), 1e-15);
  const Mat3 R = rotation_from_euler(0.1, 0.2, 0.3);
  const Mat3 expected =
      rotation_from_euler(0, 0, 0.3) * rotation_from_euler(0, 0.2, 0) * rotation_from_euler(0.1, 0, 0);
  EXPECT_LT((R - expected).norm(), 1e-15);
  EXPECT_GT(
      (R - rotation_from_euler(0.1, 0, 0) * rotation_from_euler(0, 0.2, 0) * rotation_from_euler(0, 0, 0.3)).norm(),
      1e-3);
}

TEST(Rotations, ExponentialIsARotationAboutItsAxis) {
  for (double th : {0.0, 1e-9, 1e-5, 1e-4, 0.3, 2.0}) {
    const Vec3 phi = th * Vec3(1, -2, 0.5).normalized();
    const Mat3 R = rotation_exp(phi);
    EXPECT_LT((R.transpose() * R - Mat3::Identity()).norm(), 1e-15) << th;
    EXPECT_LT((R * phi - phi).norm(), 1e-15) << th;
    // Angle: trace = 1 + 2 cos(th).
    EXPECT_NEAR(R.trace(), 1.0 + 2.0 * std::cos(th), 1e-15) << th;
    // Sense: a vector perpendicular to the axis turns by +th (right hand).
    if (th > 0) {
      const Vec3 e = phi.unitOrthogonal();
      EXPECT_NEAR(phi.normalized().dot(e.cross(R * e)), std::sin(th), 1e-15) << th;
    }
  }
  // Both branches meet: the series and the closed form agree across the switch.
  const Vec3 ax = Vec3(0.2, 0.7, -0.1).normalized();
  EXPECT_LT((rotation_exp(ax * 0.99999e-4) - rotation_exp(ax * 1.00001e-4)).norm(), 1e-8);
}

TEST_F(Geometry, BodyFramesFollowTheConventions) {
  PoseSampler rng(m, 12);
  for (int i = 0; i < 100; ++i) {
    const Pose p = rng.next();
    const Vec3 rE = p.head<3>();
    const Mat3 RE = rotation_from_pose(p);
    const BodyPoses bp = body_poses(m, rE, RE);
    EXPECT_LT((bp.com[kPlatformBody] - (rE + RE * m.platform.com)).norm(), 1e-15);
    for (int b = 0; b < kNumBodies; ++b) {
      EXPECT_LT((bp.R[b].transpose() * bp.R[b] - Mat3::Identity()).norm(), 1e-14) << b;
      EXPECT_NEAR(bp.R[b].determinant(), 1.0, 1e-14) << b;
    }
    const auto geo = strut_geometry(m, rE, RE);
    for (int j = 0; j < kNumStruts; ++j) {
      const Vec3 r = rE + RE * m.platform_joints[j] - m.base_joints[j];
      const Vec3 u = r.normalized();
      const Vec3& n = m.first_axes[j];
      EXPECT_NEAR(geo[j].q, r.norm(), 1e-15);
      EXPECT_NEAR(geo[j].sigma, std::sqrt(1 - n.dot(u) * n.dot(u)), 1e-12);
      const Mat3& ring = bp.R[ring_body(j)];
      const Mat3& strut = bp.R[stator_body(j)];
      EXPECT_LT((ring.col(0) - n).norm(), 1e-15);
      EXPECT_LT((strut.col(2) - u).norm(), 1e-15);
      EXPECT_LT((strut.col(1) - ring.col(1)).norm(), 1e-15);  // the second cardan axis s is shared
      EXPECT_NEAR(strut.col(1).dot(u), 0.0, 1e-15);
      EXPECT_NEAR(strut.col(1).dot(n), 0.0, 1e-15);
      EXPECT_TRUE(bp.R[slider_body(j)] == strut);
      EXPECT_TRUE(bp.com[ring_body(j)] == m.base_joints[j]);
      EXPECT_LT((bp.com[stator_body(j)] - (m.base_joints[j] + m.stator.com_from_base_joint * u)).norm(), 1e-15);
      // The slider's COM is l_sl back from the platform joint.
      const Vec3 platform_joint = rE + RE * m.platform_joints[j];
      EXPECT_LT((bp.com[slider_body(j)] - (platform_joint - m.slider.com_from_platform_joint * u)).norm(), 1e-14);
    }
  }
}

TEST_F(Geometry, SamplerIsDeterministicAndStaysInTheBoxAndWorkspace) {
  PoseSampler a(m, 5), b(m, 5), c(m, 6);
  bool differs = false;
  for (int i = 0; i < 500; ++i) {
    const Pose p = a.next();
    const Pose q = b.next();
    differs = differs || (c.next() - p).norm() > 0;
    EXPECT_EQ(p, q);
    EXPECT_LE(std::abs(p(0)), 0.15);
    EXPECT_LE(std::abs(p(1)), 0.15);
    EXPECT_LE(std::abs(p(2) - m.home_pose(2)), 0.10);
    for (int k = 3; k < 6; ++k) EXPECT_LE(std::abs(p(k)), 15.0 * kPi / 180.0);
    EXPECT_TRUE(in_workspace(m, p.head<3>(), rotation_from_pose(p), 0.1));
    for (const auto& g : strut_geometry(m, p.head<3>(), rotation_from_pose(p))) {
      EXPECT_GE(g.q, m.stroke_min);
      EXPECT_LE(g.q, m.stroke_max);
    }
  }
  EXPECT_TRUE(differs);
  // The rejection is real: some of the box lies outside the strokes.
  Machine tight = m;
  tight.stroke_max = 0.95;
  PoseSampler t(tight, 5);
  for (int i = 0; i < 100; ++i) t.next();
  EXPECT_GT(t.rejected(), 0);
}

TEST_F(MassMatrix, IsSymmetricPositiveDefinite) {
  PoseSampler rng(m, 21);
  for (int i = 0; i < 200; ++i) {
    const Mat6 M = mass_matrix(m, rng.next());
    EXPECT_LT((M - M.transpose()).norm(), 1e-14 * M.norm());
    Eigen::SelfAdjointEigenSolver<Mat6> es(M);
    EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  }
}

// 1/2 theta^T M theta from the Jacobians against T from body velocities differenced along the
// twist itself: checks that the velocities are linear in the twist and that M assembles them.
TEST_F(MassMatrix, KineticEnergyFromMEqualsKineticEnergyOfTheBodies) {
  for (const Machine& mach : {m, asymmetric_machine()}) {
    PoseSampler rng(mach, 22);
    for (int i = 0; i < 200; ++i) {
      const Pose p = rng.next();
      const Twist tw = rng.random_twist(1.0, 2.0);
      const Mat6 M = mass_matrix(mach, p);
      const double T_M = 0.5 * tw.dot(M * tw);
      const double T = kinetic_energy(mach, p.head<3>(), rotation_from_pose(p), tw);
      EXPECT_NEAR(T_M, T, 1e-10 * T);
    }
  }
}

// 4th-order differences: halving h must shrink the truncation error 16-fold, and at the
// default h the error (estimated from h and h/2) is far below 1e-9.
TEST_F(MassMatrix, FiniteDifferencesConvergeAtFourthOrder) {
  PoseSampler rng(m, 23);
  double worst_default = 0;
  for (int i = 0; i < 20; ++i) {
    const Pose p = rng.next();
    const Mat6 Mh = mass_matrix(m, p, kPoseStep);
    const Mat6 Mh2 = mass_matrix(m, p, kPoseStep / 2);
    worst_default = std::max(worst_default, rel(Mh, Mh2));
    // Coarse steps where truncation dominates round-off: the error ratio shows the order.
    const Mat6 M1 = mass_matrix(m, p, 0.08), M2 = mass_matrix(m, p, 0.04), M3 = mass_matrix(m, p, 0.02);
    const double ratio = (M1 - M2).norm() / (M2 - M3).norm();
    EXPECT_GT(ratio, 12.0) << i;
    EXPECT_LT(ratio, 20.0) << i;
  }
  record("worst_rel_h_vs_h2", worst_default);
  EXPECT_LT(worst_default, 1e-10);
}

// A lone rigid body (the platform, with products of inertia; struts massless):
// T = 1/2 m |v + w x c|^2 + 1/2 w^T I0 w.
TEST_F(MassMatrix, PlatformAloneIsTheRigidBodyInertia) {
  Machine pl = inertia_products_machine();
  pl.ring = {0.0, Vec3::Zero()};
  pl.stator.mass = 0;
  pl.stator.inertia.setZero();
  pl.slider.mass = 0;
  pl.slider.inertia.setZero();
  PoseSampler rng(pl, 24);
  for (int i = 0; i < 50; ++i) {
    const Pose p = rng.next();
    const Mat3 R = rotation_from_pose(p);
    const Vec3 c = R * pl.platform.com;
    const Mat3 C = skew_matrix(c);
    const double mE = pl.platform.mass;
    Mat6 expected;
    expected << mE * Mat3::Identity(), -mE * C, mE * C, R * platform_tensor(pl.platform) * R.transpose() - mE * C * C;
    EXPECT_LT(rel(mass_matrix(pl, p), expected), 1e-11);
  }
}

// Only the sliders carry mass, as points: slider COM x = a + (q - l) u, so
// x' = (u u^T + (1 - l/q) P) r', P = I - u u^T, r' = v + w x b. Derived by hand here.
TEST_F(MassMatrix, PointMassSlidersMatchHandDerivation) {
  Machine pm = m;
  pm.platform.mass = 0;
  pm.platform.inertia.setZero();
  pm.ring = {0.0, Vec3::Zero()};
  pm.stator.mass = 0;
  pm.stator.inertia.setZero();
  pm.slider.inertia.setZero();
  PoseSampler rng(pm, 25);
  for (int i = 0; i < 50; ++i) {
    const Pose p = rng.next();
    const Mat3 R = rotation_from_pose(p);
    Mat6 expected = Mat6::Zero();
    for (int j = 0; j < kNumStruts; ++j) {
      const Vec3 b = R * pm.platform_joints[j];
      const Vec3 r = p.head<3>() + b - pm.base_joints[j];
      const double q = r.norm();
      const Vec3 u = r / q;
      const Mat3 P = Mat3::Identity() - u * u.transpose();
      Mat36 Jc;
      Jc << Mat3::Identity(), -skew_matrix(b);
      const Mat36 J = (u * u.transpose() + (1 - pm.slider.com_from_platform_joint / q) * P) * Jc;
      expected += pm.slider.mass * J.transpose() * J;
    }
    EXPECT_LT(rel(mass_matrix(pm, p), expected), 1e-11);
  }
}

// Angular velocities: the strut's component perpendicular to u is u x u' (any frame with u
// as an axis), u' = P r'/q; the ring turns about n only; the axial component of the strut's
// rate is the ring's (the stator turns relative to the ring about s, perpendicular to u).
TEST_F(Geometry, StrutAndRingAngularVelocities) {
  PoseSampler rng(m, 26);
  for (int i = 0; i < 50; ++i) {
    const Pose p = rng.next();
    const Vec3 rE = p.head<3>();
    const Mat3 RE = rotation_from_pose(p);
    const Twist tw = rng.random_twist(1.0, 2.0);
    const BodyVelocities bv = body_velocities(m, rE, RE, tw);
    EXPECT_LT((bv.v[kPlatformBody] - (tw.head<3>() + tw.tail<3>().cross(RE * m.platform.com))).norm(), 1e-9);
    EXPECT_LT((bv.w[kPlatformBody] - tw.tail<3>()).norm(), 1e-9);
    for (int j = 0; j < kNumStruts; ++j) {
      const Vec3 b = RE * m.platform_joints[j];
      const Vec3 r = rE + b - m.base_joints[j];
      const double q = r.norm();
      const Vec3 u = r / q;
      const Vec3 n = m.first_axes[j];
      const Vec3 rd = tw.head<3>() + tw.tail<3>().cross(b);
      const Vec3 ud = (rd - u * u.dot(rd)) / q;
      const Vec3& ws = bv.w[stator_body(j)];
      const Vec3& wr = bv.w[ring_body(j)];
      EXPECT_LT((ws - u * u.dot(ws) - u.cross(ud)).norm(), 1e-9);
      EXPECT_LT((bv.w[slider_body(j)] - ws).norm(), 1e-15);
      EXPECT_LT((wr - n * n.dot(wr)).norm(), 1e-9);      // ring: about n only
      EXPECT_LT(std::abs(u.dot(ws) - u.dot(wr)), 1e-9);  // no spin of the strut relative to the ring about u
      // ring rate from model.md: phi1' = -(s . r')/(sigma q)
      const Vec3 uxn = u.cross(n);
      const double sigma = uxn.norm();
      const Vec3 s = uxn / sigma;
      EXPECT_NEAR(n.dot(wr), -s.dot(rd) / (sigma * q), 1e-9);
      EXPECT_EQ(bv.v[ring_body(j)].norm(), 0.0);
      EXPECT_LT((bv.v[stator_body(j)] - m.stator.com_from_base_joint * ud).norm(), 1e-9);
    }
  }
}

// --- inverse dynamics oracle ---

// Static (theta_dot = 0, theta_ddot = 0): Q_i = dV/d eps along theta_dot = e_i.
TEST_F(Dynamics, StaticForceIsThePotentialGradient) {
  for (const Machine& mach : {m, asymmetric_machine()}) {
    PoseSampler rng(mach, 31);
    for (int i = 0; i < 20; ++i) {
      const Pose p = rng.next();
      const Vec3 rE = p.head<3>();
      const Mat3 RE = rotation_from_pose(p);
      const DynamicsSample s = inverse_dynamics(mach, constant_twist_trajectory(rE, RE, Twist::Zero()), 0.0);
      Vec6 grad;
      const double e = 1e-3;
      for (int k = 0; k < 6; ++k) {
        double d = 0;
        const double w[4] = {1.0 / 12, -8.0 / 12, 8.0 / 12, -1.0 / 12};
        const double st[4] = {-2, -1, 1, 2};
        for (int n = 0; n < 4; ++n) {
          const Twist tw = Twist::Unit(k);
          d +=
              w[n] * potential_energy(mach, rE + tw.head<3>() * st[n] * e, rotation_exp(tw.tail<3>() * st[n] * e) * RE);
        }
        grad(k) = d / e;
      }
      EXPECT_LT((s.Q - grad).norm(), 1e-9 * grad.norm()) << i;
      EXPECT_LT(s.theta_dot.norm(), 1e-12);
      EXPECT_LT(s.theta_ddot.norm(), 1e-8);
      EXPECT_LT((s.pose - p).norm(), 1e-14);
    }
  }
}

// theta_dot = 0 and theta_ddot = acc at t = 0: Q = M acc + Q_static. The accelerations from
// time differences must agree with the Jacobians from pose differences.
TEST_F(Dynamics, ForceAtRestIsMassMatrixTimesAcceleration) {
  for (const Machine& mach : {m, asymmetric_machine()}) {
    PoseSampler rng(mach, 32);
    for (int i = 0; i < 20; ++i) {
      const Pose p = rng.next();
      const Vec3 rE = p.head<3>();
      const Mat3 RE = rotation_from_pose(p);
      const Vec6 acc = rng.random_twist(10.0, 30.0);
      const DynamicsSample s0 = inverse_dynamics(mach, constant_twist_trajectory(rE, RE, Twist::Zero()), 0.0);
      const DynamicsSample s = inverse_dynamics(mach, constant_acceleration_trajectory(rE, RE, acc), 0.0);
      EXPECT_LT(s.theta_dot.norm(), 1e-10);
      EXPECT_LT((s.theta_ddot - acc).norm(), 1e-8 * acc.norm());
      const Vec6 inertial = s.Q - s0.Q;
      const Vec6 expected = mass_matrix(mach, p) * acc;
      EXPECT_LT((inertial - expected).norm(), 1e-8 * expected.norm()) << i;
    }
  }
}

// Constant twist: the differenced twist is the twist, theta_ddot = 0, and T along the
// trajectory equals 1/2 theta^T M theta.
TEST_F(Dynamics, ConstantTwistKinematics) {
  PoseSampler rng(m, 33);
  for (int i = 0; i < 20; ++i) {
    const Pose p = rng.next();
    const Mat3 RE = rotation_from_pose(p);
    const Twist tw = rng.random_twist(1.0, 2.0);
    const DynamicsSample s = inverse_dynamics(m, constant_twist_trajectory(p.head<3>(), RE, tw), 0.0);
    EXPECT_LT((s.theta_dot - tw).norm(), 1e-10 * tw.norm());
    EXPECT_LT(s.theta_ddot.norm(), 1e-7);
    EXPECT_NEAR(s.kinetic_energy, 0.5 * tw.dot(mass_matrix(m, p) * tw), 1e-9 * s.kinetic_energy);
  }
}

// Power balance along smooth trajectories: theta_dot^T Q = d(T + V)/dt, the derivative taken
// numerically (6th order) of T + V evaluated along the trajectory.
TEST_F(Dynamics, PowerBalanceAlongSmoothTrajectories) {
  const std::pair<const char*, Machine> machines[] = {{"default", m}, {"asymmetric", asymmetric_machine()}};
  for (const auto& [name, mach] : machines) {
    for (std::uint64_t seed : {41u, 42u}) {
      const SmoothTrajectory tr = smooth_trajectory(mach, seed);
      const Trajectory traj = tr;
      double worst = 0;
      for (int i = 0; i < 20; ++i) {
        const double t = 0.1 * i;
        const DynamicsSample s = inverse_dynamics(mach, traj, t);
        ASSERT_TRUE(in_workspace(mach, s.rE, s.RE));
        const double H = 2e-3;
        const double w[7] = {-1.0 / 60, 9.0 / 60, -45.0 / 60, 0, 45.0 / 60, -9.0 / 60, 1.0 / 60};
        double dE = 0;
        for (int k = 0; k < 7; ++k) {
          if (k == 3) continue;
          const DynamicsSample sk = inverse_dynamics(mach, traj, t + (k - 3) * H);
          dE += w[k] * (sk.kinetic_energy + sk.potential_energy);
        }
        dE /= H;
        const double power = s.theta_dot.dot(s.Q);
        // Scale: the largest power term, |theta_dot| |Q| (power itself passes through zero).
        const double scale = s.theta_dot.norm() * s.Q.norm();
        worst = std::max(worst, std::abs(power - dE) / scale);
      }
      record(std::string("worst_rel_power_") + name + "_seed_" + std::to_string(seed), worst);
      EXPECT_LT(worst, 1e-9) << name << " seed " << seed;
    }
  }
}

// The power balance is blind to the gyroscopic terms (w . (w x I w) = 0). Two checks that are
// not: Newton-Euler for a lone rigid body, and Lagrange's equations in the pose coordinates.

// The platform alone (struts massless), about the TCP: with the COM acceleration
// a_c = a_E + alpha x c + w x (w x c), Q = [m (a_c - g); c x m (a_c - g) + I0 alpha + w x I0 w].
TEST_F(Dynamics, LoneRigidBodyFollowsNewtonEuler) {
  Machine pl = inertia_products_machine();
  pl.ring = {0.0, Vec3::Zero()};
  pl.stator.mass = 0;
  pl.stator.inertia.setZero();
  pl.slider.mass = 0;
  pl.slider.inertia.setZero();
  const Trajectory traj = smooth_trajectory(pl, 44);
  double gyro = 0;
  for (int i = 0; i < 20; ++i) {
    const DynamicsSample s = inverse_dynamics(pl, traj, 0.1 * i);
    const Vec3 w = s.theta_dot.tail<3>(), al = s.theta_ddot.tail<3>();
    const Vec3 c = s.RE * pl.platform.com;
    const Mat3 I0 = s.RE * platform_tensor(pl.platform) * s.RE.transpose();
    const Vec3 F = pl.platform.mass * (s.theta_ddot.head<3>() + al.cross(c) + w.cross(w.cross(c)) - pl.gravity);
    Vec6 expected;
    expected << F, c.cross(F) + I0 * al + w.cross(I0 * w);
    EXPECT_LT((s.Q - expected).norm(), 1e-9 * expected.norm()) << i;
    gyro = std::max(gyro, w.cross(I0 * w).norm() / expected.tail<3>().norm());
  }
  // The gyroscopic term is not negligible along this motion, so the check can see it.
  EXPECT_GT(gyro, 1e-2);
}

// Lagrange's equations in the true coordinates lambda (the Euler angles are integrable, the
// twist is not): T = 1/2 lambda'^T M_l(lambda) lambda', M_l from the body poses differenced
// w.r.t. lambda; Q_l = d/dt (M_l lambda') - 1/2 [lambda'^T (dM_l/dlambda_i) lambda']_i + dV/dlambda,
// and Q_theta = G^-T Q_l with theta_dot = G lambda'. Entirely energy-based: a check of the
// virtual-power oracle (accelerations, gyroscopic terms, Jacobians) by another route.
namespace lagrange {
constexpr double kStep = 1e-3;
constexpr double kW4[4] = {1.0 / 12, -8.0 / 12, 8.0 / 12, -1.0 / 12};
constexpr double kN4[4] = {-2, -1, 1, 2};

BodyPoses poses_at(const Machine& m, const Pose& lam) { return body_poses(m, lam.head<3>(), rotation_from_pose(lam)); }

Mat6 mass_matrix_lambda(const Machine& m, const Pose& lam) {
  const auto params = body_params(m);
  const BodyPoses c = poses_at(m, lam);
  std::array<Mat36, kNumBodies> JT, JR;
  for (int i = 0; i < 6; ++i) {
    std::array<BodyPoses, 4> s;
    for (int k = 0; k < 4; ++k) s[k] = poses_at(m, lam + Pose::Unit(i) * kN4[k] * kStep);
    for (int b = 0; b < kNumBodies; ++b) {
      Vec3 v = Vec3::Zero();
      Mat3 Rd = Mat3::Zero();
      for (int k = 0; k < 4; ++k) {
        v += kW4[k] * (s[k].com[b] - c.com[b]);
        Rd += kW4[k] * (s[k].R[b] - c.R[b]);
      }
      JT[b].col(i) = v / kStep;
      JR[b].col(i) = vee_of_skew_part(Rd / kStep * c.R[b].transpose());
    }
  }
  Mat6 M = Mat6::Zero();
  for (int b = 0; b < kNumBodies; ++b) {
    const Mat3 I0 = c.R[b] * params[b].inertia * c.R[b].transpose();
    M += params[b].mass * JT[b].transpose() * JT[b] + JR[b].transpose() * I0 * JR[b];
  }
  return M;
}

// theta_dot = G lambda': columns are the platform twists for lambda' = e_i.
Mat6 twist_map(const Pose& lam) {
  Mat6 G;
  const Mat3 R = rotation_from_pose(lam);
  for (int i = 0; i < 6; ++i) {
    Mat3 Rd = Mat3::Zero();
    for (int k = 0; k < 4; ++k) Rd += kW4[k] * (rotation_from_pose(lam + Pose::Unit(i) * kN4[k] * kStep) - R);
    G.block<3, 1>(0, i) = Pose::Unit(i).head<3>();
    G.block<3, 1>(3, i) = vee_of_skew_part(Rd / kStep * R.transpose());
  }
  return G;
}

struct Along {
  const Trajectory& traj;
  Pose lambda(double t) const {
    const auto [r, R] = traj(t);
    return pose_from(r, R);
  }
  // 6th-order time derivative of lambda(t), step 1 ms.
  Vec6 lambda_dot(double t) const {
    constexpr double w[7] = {-1.0 / 60, 9.0 / 60, -45.0 / 60, 0, 45.0 / 60, -9.0 / 60, 1.0 / 60};
    const double dt = 1e-3;
    const Pose c = lambda(t);
    Vec6 d = Vec6::Zero();
    for (int k = 0; k < 7; ++k) d += w[k] * (lambda(t + (k - 3) * dt) - c);
    return d / dt;
  }
};
}  // namespace lagrange

TEST_F(Dynamics, VirtualPowerAgreesWithLagrangeInPoseCoordinates) {
  using namespace lagrange;
  const std::pair<const char*, Machine> machines[] = {{"default", m}, {"asymmetric", asymmetric_machine()}};
  for (const auto& [name, mach] : machines) {
    const Trajectory traj = smooth_trajectory(mach, 45);
    const Along along{traj};
    double worst = 0;
    for (int i = 0; i < 10; ++i) {
      const double t = 0.2 * i;
      const Pose lam = along.lambda(t);
      const Vec6 ld = along.lambda_dot(t);
      // d/dt (M_l lambda'), 6th order, step 2 ms.
      constexpr double w6[7] = {-1.0 / 60, 9.0 / 60, -45.0 / 60, 0, 45.0 / 60, -9.0 / 60, 1.0 / 60};
      const double H = 2e-3;
      Vec6 dp = Vec6::Zero();
      for (int k = 0; k < 7; ++k) {
        if (k == 3) continue;
        const double tk = t + (k - 3) * H;
        dp += w6[k] * (mass_matrix_lambda(mach, along.lambda(tk)) * along.lambda_dot(tk));
      }
      dp /= H;
      Vec6 dT, dV;
      for (int n = 0; n < 6; ++n) {
        Mat6 dM = Mat6::Zero();
        double dv = 0;
        for (int k = 0; k < 4; ++k) {
          const Pose lk = lam + Pose::Unit(n) * kN4[k] * kStep;
          dM += kW4[k] * mass_matrix_lambda(mach, lk);
          dv += kW4[k] * potential_energy(mach, lk.head<3>(), rotation_from_pose(lk));
        }
        dT(n) = 0.5 * ld.dot(dM * ld) / kStep;
        dV(n) = dv / kStep;
      }
      const Vec6 Q_lambda = dp - dT + dV;
      const Vec6 Q_theta = twist_map(lam).transpose().partialPivLu().solve(Q_lambda);
      const Vec6 Q = inverse_dynamics(mach, traj, t).Q;
      const double sf = Q.head<3>().norm(), sm = Q.tail<3>().norm();
      const Vec6 d = Q_theta - Q;
      worst = std::max({worst, d.head<3>().cwiseAbs().maxCoeff() / sf, d.tail<3>().cwiseAbs().maxCoeff() / sm});
    }
    record(std::string("worst_rel_lagrange_") + name, worst);
    EXPECT_LT(worst, 1e-8) << name;
  }
}

// Time-step convergence of the trajectory differences: dt and dt/2 agree.
TEST_F(Dynamics, TimeDifferencesConverge) {
  const Trajectory traj = smooth_trajectory(m, 43);
  for (int i = 0; i < 10; ++i) {
    const double t = 0.17 * i;
    const DynamicsSample a = inverse_dynamics(m, traj, t, kTimeStep);
    const DynamicsSample b = inverse_dynamics(m, traj, t, kTimeStep / 2);
    EXPECT_LT((a.Q - b.Q).norm(), 1e-9 * b.Q.norm());
    EXPECT_LT((a.theta_ddot - b.theta_ddot).norm(), 1e-8 * b.theta_ddot.norm());
    // A coarse step is visibly worse: the check can tell.
    const DynamicsSample c = inverse_dynamics(m, traj, t, 0.05);
    EXPECT_GT((c.Q - b.Q).norm(), 1e3 * (a.Q - b.Q).norm());
  }
}

// The test trajectories stay inside the workspace with a margin and are brisk: up to a few g.
TEST_F(Dynamics, SmoothTrajectoriesStayInWorkspace) {
  for (std::uint64_t seed = 40; seed < 50; ++seed) {
    const Trajectory traj = smooth_trajectory(m, seed);
    double amax = 0;
    for (int i = 0; i <= 200; ++i) {
      const auto [r, R] = traj(0.01 * i);
      ASSERT_TRUE(in_workspace(m, r, R, 0.1)) << seed << " t " << 0.01 * i;
      if (i % 20 == 0) amax = std::max(amax, inverse_dynamics(m, traj, 0.01 * i).theta_ddot.head<3>().norm());
    }
    EXPECT_GT(amax, 1.0);
  }
}

}  // namespace
}  // namespace pkmd::oracle
