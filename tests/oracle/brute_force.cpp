// SPDX-License-Identifier: Apache-2.0
#include "oracle/brute_force.hpp"

#include <cmath>

namespace pkmd::oracle {

namespace {

// Central-difference stencils. First derivative, 4th order, nodes -2..2:
//   f'(0) ~ [f(-2h) - 8 f(-h) + 8 f(h) - f(2h)] / (12 h)
constexpr std::array<double, 5> kD1o4{1.0 / 12.0, -8.0 / 12.0, 0.0, 8.0 / 12.0, -1.0 / 12.0};
// 6th order, nodes -3..3:
//   f'(0)  ~ [-f(-3) + 9 f(-2) - 45 f(-1) + 45 f(1) - 9 f(2) + f(3)] / (60 h)
//   f''(0) ~ [2 f(-3) - 27 f(-2) + 270 f(-1) - 490 f(0) + 270 f(1) - 27 f(2) + 2 f(3)] / (180 h^2)
constexpr std::array<double, 7> kD1o6{-1.0 / 60.0, 9.0 / 60.0, -45.0 / 60.0, 0.0, 45.0 / 60.0, -9.0 / 60.0, 1.0 / 60.0};
constexpr std::array<double, 7> kD2o6{2.0 / 180.0,   -27.0 / 180.0, 270.0 / 180.0, -490.0 / 180.0,
                                      270.0 / 180.0, -27.0 / 180.0, 2.0 / 180.0};

// The platform moved along a constant twist for a time s.
void pose_along_twist(const Vec3& rE, const Mat3& RE, const Twist& tw, double s, Vec3& r, Mat3& R) {
  r = rE + tw.head<3>() * s;
  R = rotation_exp(tw.tail<3>() * s) * RE;
}

Mat3 world_inertia(const Mat3& R, const Mat3& body) { return R * body * R.transpose(); }

// A tensor about the COM in the body frame from its principal-frame diagonal and, for the
// platform, the off-diagonal tensor elements (Ixy, Ixz, Iyz) as machine.hpp defines them.
Mat3 tensor(const Vec3& diag, const Vec3& off = Vec3::Zero()) {
  Mat3 I;
  I << diag.x(), off.x(), off.y(), off.x(), diag.y(), off.z(), off.y(), off.z(), diag.z();
  return I;
}

}  // namespace

// ---------------------------------------------------------------- rotations

Mat3 skew_matrix(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

Vec3 vee_of_skew_part(const Mat3& W) { return 0.5 * Vec3(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1)); }

Mat3 rotation_exp(const Vec3& phi) {
  const double th2 = phi.squaredNorm();
  const Mat3 K = skew_matrix(phi);
  double a, b;  // sin(th)/th, (1 - cos th)/th^2
  if (th2 < 1e-8) {
    a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0;
    b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0;
  } else {
    const double th = std::sqrt(th2);
    a = std::sin(th) / th;
    b = (1.0 - std::cos(th)) / th2;
  }
  return Mat3::Identity() + a * K + b * (K * K);
}

Mat3 rotation_from_euler(double alpha, double beta, double gamma) {
  const double ca = std::cos(alpha), sa = std::sin(alpha);
  const double cb = std::cos(beta), sb = std::sin(beta);
  const double cg = std::cos(gamma), sg = std::sin(gamma);
  Mat3 Rx, Ry, Rz;
  Rx << 1, 0, 0, 0, ca, -sa, 0, sa, ca;
  Ry << cb, 0, sb, 0, 1, 0, -sb, 0, cb;
  Rz << cg, -sg, 0, sg, cg, 0, 0, 0, 1;
  return Rz * Ry * Rx;
}

Mat3 rotation_from_pose(const Pose& lambda) { return rotation_from_euler(lambda(3), lambda(4), lambda(5)); }

Pose pose_from(const Vec3& rE, const Mat3& RE) {
  // R = Rz Ry Rx: R(2,0) = -sin b, R(2,1) = cb sa, R(2,2) = cb ca, R(1,0) = sg cb, R(0,0) = cg cb.
  Pose p;
  p.head<3>() = rE;
  p(3) = std::atan2(RE(2, 1), RE(2, 2));
  p(4) = std::atan2(-RE(2, 0), std::hypot(RE(0, 0), RE(1, 0)));
  p(5) = std::atan2(RE(1, 0), RE(0, 0));
  return p;
}

// ---------------------------------------------------------------- bodies

std::array<BodyParams, kNumBodies> body_params(const Machine& m) {
  std::array<BodyParams, kNumBodies> b;
  b[kPlatformBody] = {m.platform.mass, tensor(m.platform.inertia, m.platform.products)};
  for (int j = 0; j < kNumStruts; ++j) {
    b[ring_body(j)] = {m.ring.mass, tensor(m.ring.inertia)};
    b[stator_body(j)] = {m.stator.mass, tensor(m.stator.inertia)};
    b[slider_body(j)] = {m.slider.mass, tensor(m.slider.inertia)};
  }
  return b;
}

namespace {
struct StrutFrame {
  Vec3 u, s;
  double q, sigma;
};
StrutFrame strut_frame(const Machine& m, const Vec3& rE, const Mat3& RE, int j) {
  const Vec3 r = rE + RE * m.platform_joints[j] - m.base_joints[j];
  StrutFrame f;
  f.q = r.norm();
  f.u = r / f.q;
  const Vec3 uxn = f.u.cross(m.first_axes[j]);
  f.sigma = uxn.norm();
  f.s = uxn / f.sigma;
  return f;
}
}  // namespace

BodyPoses body_poses(const Machine& m, const Vec3& rE, const Mat3& RE) {
  BodyPoses p;
  p.com[kPlatformBody] = rE + RE * m.platform.com;
  p.R[kPlatformBody] = RE;
  for (int j = 0; j < kNumStruts; ++j) {
    const StrutFrame f = strut_frame(m, rE, RE, j);
    const Vec3& a = m.base_joints[j];
    const Vec3& n = m.first_axes[j];
    Mat3 ring, strut;
    ring.col(0) = n;
    ring.col(1) = f.s;
    ring.col(2) = n.cross(f.s);
    strut.col(0) = f.s.cross(f.u);
    strut.col(1) = f.s;
    strut.col(2) = f.u;
    p.com[ring_body(j)] = a;
    p.R[ring_body(j)] = ring;
    p.com[stator_body(j)] = a + m.stator.com_from_base_joint * f.u;
    p.R[stator_body(j)] = strut;
    p.com[slider_body(j)] = a + (f.q - m.slider.com_from_platform_joint) * f.u;
    p.R[slider_body(j)] = strut;
  }
  return p;
}

std::array<StrutGeometry, kNumStruts> strut_geometry(const Machine& m, const Vec3& rE, const Mat3& RE) {
  std::array<StrutGeometry, kNumStruts> g;
  for (int j = 0; j < kNumStruts; ++j) {
    const StrutFrame f = strut_frame(m, rE, RE, j);
    g[j] = {f.q, f.sigma};
  }
  return g;
}

BodyVelocities body_velocities(const Machine& m, const Vec3& rE, const Mat3& RE, const Twist& twist, double h) {
  std::array<BodyPoses, 5> s;
  for (int k = 0; k < 5; ++k) {
    if (k == 2) continue;  // the centre node has weight zero
    Vec3 r;
    Mat3 R;
    pose_along_twist(rE, RE, twist, static_cast<double>(k - 2) * h, r, R);
    s[k] = body_poses(m, r, R);
  }
  const BodyPoses c = body_poses(m, rE, RE);
  BodyVelocities out;
  for (int b = 0; b < kNumBodies; ++b) {
    Vec3 v = Vec3::Zero();
    Mat3 Rd = Mat3::Zero();
    for (int k = 0; k < 5; ++k) {
      if (k == 2) continue;
      // Differences against the centre keep the round-off of large positions out.
      v += kD1o4[k] * (s[k].com[b] - c.com[b]);
      Rd += kD1o4[k] * (s[k].R[b] - c.R[b]);
    }
    out.v[b] = v / h;
    out.w[b] = vee_of_skew_part((Rd / h) * c.R[b].transpose());
  }
  return out;
}

BodyJacobians body_jacobians(const Machine& m, const Vec3& rE, const Mat3& RE, double h) {
  BodyJacobians J;
  for (int i = 0; i < 6; ++i) {
    const BodyVelocities bv = body_velocities(m, rE, RE, Twist::Unit(i), h);
    for (int b = 0; b < kNumBodies; ++b) {
      J.JT[b].col(i) = bv.v[b];
      J.JR[b].col(i) = bv.w[b];
    }
  }
  return J;
}

Mat6 mass_matrix(const Machine& m, const Vec3& rE, const Mat3& RE, double h) {
  const auto params = body_params(m);
  const BodyPoses p = body_poses(m, rE, RE);
  const BodyJacobians J = body_jacobians(m, rE, RE, h);
  Mat6 M = Mat6::Zero();
  for (int b = 0; b < kNumBodies; ++b) {
    const Mat3 I0 = world_inertia(p.R[b], params[b].inertia);
    M += params[b].mass * J.JT[b].transpose() * J.JT[b] + J.JR[b].transpose() * I0 * J.JR[b];
  }
  return M;
}

Mat6 mass_matrix(const Machine& m, const Pose& lambda, double h) {
  return mass_matrix(m, lambda.head<3>(), rotation_from_pose(lambda), h);
}

double kinetic_energy(const Machine& m, const BodyPoses& poses, const BodyVelocities& vel) {
  const auto params = body_params(m);
  double T = 0;
  for (int b = 0; b < kNumBodies; ++b) {
    const Mat3 I0 = world_inertia(poses.R[b], params[b].inertia);
    T += 0.5 * params[b].mass * vel.v[b].squaredNorm() + 0.5 * vel.w[b].dot(I0 * vel.w[b]);
  }
  return T;
}

double kinetic_energy(const Machine& m, const Vec3& rE, const Mat3& RE, const Twist& twist, double h) {
  return kinetic_energy(m, body_poses(m, rE, RE), body_velocities(m, rE, RE, twist, h));
}

double potential_energy(const Machine& m, const Vec3& rE, const Mat3& RE) {
  const auto params = body_params(m);
  const BodyPoses p = body_poses(m, rE, RE);
  double V = 0;
  for (int b = 0; b < kNumBodies; ++b) V -= params[b].mass * m.gravity.dot(p.com[b]);
  return V;
}

// ---------------------------------------------------------------- trajectories

BodyMotion body_motion(const Machine& m, const Trajectory& traj, double t, double dt) {
  std::array<BodyPoses, 7> s;
  for (int k = 0; k < 7; ++k) {
    const auto [r, R] = traj(t + static_cast<double>(k - 3) * dt);
    s[k] = body_poses(m, r, R);
  }
  BodyMotion out;
  out.pose = s[3];
  for (int b = 0; b < kNumBodies; ++b) {
    Vec3 v = Vec3::Zero(), a = Vec3::Zero();
    Mat3 Rd = Mat3::Zero(), Rdd = Mat3::Zero();
    for (int k = 0; k < 7; ++k) {
      const Vec3 dx = s[k].com[b] - s[3].com[b];
      const Mat3 dR = s[k].R[b] - s[3].R[b];
      v += kD1o6[k] * dx;
      a += kD2o6[k] * dx;
      Rd += kD1o6[k] * dR;
      Rdd += kD2o6[k] * dR;
    }
    const Mat3 Rt = s[3].R[b].transpose();
    out.v[b] = v / dt;
    out.a[b] = a / (dt * dt);
    out.w[b] = vee_of_skew_part((Rd / dt) * Rt);
    // d/dt (R' R^T) = R'' R^T + R' R'^T, the last term symmetric: alpha = vee(skew(R'' R^T)).
    out.alpha[b] = vee_of_skew_part((Rdd / (dt * dt)) * Rt);
  }
  return out;
}

DynamicsSample inverse_dynamics(const Machine& m, const Trajectory& traj, double t, double dt, double h) {
  DynamicsSample out;
  const auto [rE, RE] = traj(t);
  out.rE = rE;
  out.RE = RE;
  out.pose = pose_from(rE, RE);

  // Platform twist and its derivative: the TCP (platform origin) and the platform frame.
  Vec3 v = Vec3::Zero(), a = Vec3::Zero();
  for (int k = 0; k < 7; ++k) {
    if (k == 3) continue;
    const Vec3 dx = traj(t + static_cast<double>(k - 3) * dt).first - rE;
    v += kD1o6[k] * dx;
    a += kD2o6[k] * dx;
  }
  const BodyMotion bm = body_motion(m, traj, t, dt);
  out.theta_dot << v / dt, bm.w[kPlatformBody];
  out.theta_ddot << a / (dt * dt), bm.alpha[kPlatformBody];

  const auto params = body_params(m);
  const BodyJacobians J = body_jacobians(m, rE, RE, h);
  Vec6 Q = Vec6::Zero();
  BodyVelocities vel;
  for (int b = 0; b < kNumBodies; ++b) {
    const Mat3 I0 = world_inertia(bm.pose.R[b], params[b].inertia);
    const Vec3 force = params[b].mass * (bm.a[b] - m.gravity);
    const Vec3 moment = I0 * bm.alpha[b] + bm.w[b].cross(I0 * bm.w[b]);
    Q += J.JT[b].transpose() * force + J.JR[b].transpose() * moment;
    vel.v[b] = bm.v[b];
    vel.w[b] = bm.w[b];
  }
  out.Q = Q;
  out.kinetic_energy = kinetic_energy(m, bm.pose, vel);
  out.potential_energy = potential_energy(m, rE, RE);
  return out;
}

std::pair<Vec3, Mat3> SmoothTrajectory::operator()(double t) const {
  Vec3 r = r0;
  Vec3 phi = Vec3::Zero();
  for (int i = 0; i < kTerms; ++i) {
    r += pos_amp[i] * std::sin(pos_freq[i] * t + pos_phase[i]);
    phi += rot_amp[i] * std::sin(rot_freq[i] * t + rot_phase[i]);
  }
  return {r, rotation_exp(phi) * R0};
}

SmoothTrajectory smooth_trajectory(const Machine& m, std::uint64_t seed) {
  PoseSampler rng(m, seed);
  constexpr double two_pi = 2.0 * 3.14159265358979323846;
  SmoothTrajectory tr;
  tr.r0 = m.home_pose.head<3>();
  tr.R0 = rotation_from_pose(m.home_pose);
  for (int i = 0; i < SmoothTrajectory::kTerms; ++i) {
    tr.pos_amp[i] = Vec3(rng.uniform(-0.033, 0.033), rng.uniform(-0.033, 0.033), rng.uniform(-0.023, 0.023));
    tr.rot_amp[i] = rng.uniform_vec(0.033);
    tr.pos_freq[i] = two_pi * rng.uniform(0.3, 2.5);
    tr.rot_freq[i] = two_pi * rng.uniform(0.3, 2.5);
    tr.pos_phase[i] = rng.uniform(0.0, two_pi);
    tr.rot_phase[i] = rng.uniform(0.0, two_pi);
  }
  return tr;
}

Trajectory constant_twist_trajectory(const Vec3& r0, const Mat3& R0, const Twist& twist) {
  return [r0, R0, twist](double t) {
    return std::pair<Vec3, Mat3>(r0 + twist.head<3>() * t, rotation_exp(twist.tail<3>() * t) * R0);
  };
}

Trajectory constant_acceleration_trajectory(const Vec3& r0, const Mat3& R0, const Vec6& acc) {
  return [r0, R0, acc](double t) {
    const double s = 0.5 * t * t;
    return std::pair<Vec3, Mat3>(r0 + acc.head<3>() * s, rotation_exp(acc.tail<3>() * s) * R0);
  };
}

// ---------------------------------------------------------------- workspace, sampling

bool in_workspace(const Machine& m, const Vec3& rE, const Mat3& RE, double min_sigma) {
  for (const StrutGeometry& g : strut_geometry(m, rE, RE)) {
    if (!(g.q >= m.stroke_min && g.q <= m.stroke_max && g.sigma >= min_sigma)) return false;
  }
  return true;
}

PoseSampler::PoseSampler(const Machine& m, std::uint64_t seed) : PoseSampler(m, seed, Box{}) {}

PoseSampler::PoseSampler(const Machine& m, std::uint64_t seed, const Box& box) : machine_(m), box_(box), gen_(seed) {}

double PoseSampler::uniform(double lo, double hi) {
  const double u = static_cast<double>(gen_() >> 11) * 0x1.0p-53;  // [0, 1)
  return lo + (hi - lo) * u;
}

Vec3 PoseSampler::uniform_vec(double half_width) {
  const double x = uniform(-half_width, half_width);
  const double y = uniform(-half_width, half_width);
  const double z = uniform(-half_width, half_width);
  return Vec3(x, y, z);
}

Twist PoseSampler::random_twist(double v_max, double w_max) {
  Twist tw;
  tw << uniform_vec(v_max), uniform_vec(w_max);
  return tw;
}

Pose PoseSampler::next() {
  const Pose& home = machine_.home_pose;
  for (;;) {
    Pose p;
    p(0) = home(0) + uniform(-box_.xy, box_.xy);
    p(1) = home(1) + uniform(-box_.xy, box_.xy);
    p(2) = home(2) + uniform(-box_.dz, box_.dz);
    for (int i = 3; i < 6; ++i) p(i) = home(i) + uniform(-box_.angle, box_.angle);
    if (in_workspace(machine_, p.head<3>(), rotation_from_pose(p), box_.min_sigma)) return p;
    ++rejected_;
  }
}

Machine asymmetric_machine() {
  Machine m = default_machine();
  m.platform.com = Vec3(0.025, -0.015, 0.04);
  m.platform.inertia = Vec3(0.18, 0.24, 0.36);
  m.ring.inertia = Vec3(0.0025, 0.004, 0.0015);
  m.stator.inertia = Vec3(0.12, 0.085, 0.008);
  m.slider.inertia = Vec3(0.04, 0.065, 0.003);
  return m;
}

Machine inertia_products_machine() {
  Machine m = asymmetric_machine();
  m.platform.com = Vec3(0.025, -0.015, 0.045);
  m.platform.products = Vec3(0.015, -0.01, 0.012);
  return m;
}

}  // namespace pkmd::oracle
