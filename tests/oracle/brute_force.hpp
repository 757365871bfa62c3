// SPDX-License-Identifier: Apache-2.0
#pragma once
// Brute-force reference for the hexapod's dynamics, independent of the fast code.
//
// Everything here is derived from geometry alone (docs/model.md): the 19 body
// poses are computed from the platform pose (r_E, R_E); velocities and accelerations come
// from high-order central differences of those poses; the mass matrix from the kinetic
// energy (paper eq. 1); the generalised force from virtual power over all 19 bodies.
// Nothing from include/pkmd/kinematics or include/pkmd/dynamics is used: only the machine's
// parameters (pkmd/model/machine.hpp). It is slow (tens of pose evaluations per result) and
// meant for tests only.
//
// Body numbering: 0 = platform; strut j (0..5): 1 + 3j ring, 2 + 3j stator, 3 + 3j slider.
#include <array>
#include <cstdint>
#include <functional>
#include <random>
#include <utility>

#include <Eigen/Geometry>

#include "pkmd/common/types.hpp"
#include "pkmd/model/machine.hpp"

namespace pkmd::oracle {

inline constexpr int kNumBodies = 1 + 3 * kNumStruts;  // 19
inline constexpr int kPlatformBody = 0;
constexpr int ring_body(int j) { return 1 + 3 * j; }
constexpr int stator_body(int j) { return 2 + 3 * j; }
constexpr int slider_body(int j) { return 3 + 3 * j; }

// Step of the pose-space differences (unit generalised velocity, so h is a "time" in s with
// |v| = 1 m/s or |omega| = 1 rad/s). 4th-order central differences (+-h, +-2h): truncation
// ~ h^4 = 1e-12, round-off ~ eps / h = 1e-13, so Jacobians are good to ~1e-12 relative.
inline constexpr double kPoseStep = 1.0e-3;
// Time step of the trajectory differences, 6th-order central stencils (+-dt .. +-3dt).
// For the test trajectories (highest frequency ~ 2.5 Hz) truncation ~ (omega dt)^6 ~ 4e-12,
// round-off of the second derivative ~ 6 eps |x| / dt^2 ~ 1e-9 m/s^2: ~1e-10 relative.
inline constexpr double kTimeStep = 1.0e-3;

// ---- Rotations (own implementations, not pkmd/kinematics/rotation.hpp) ----

Mat3 skew_matrix(const Vec3& v);
// The axial vector of the skew-symmetric part of W: vee((W - W^T) / 2).
Vec3 vee_of_skew_part(const Mat3& W);
// exp([phi]x), Rodrigues' formula (series for small |phi|).
Mat3 rotation_exp(const Vec3& phi);
// R = Rz(gamma) Ry(beta) Rx(alpha) as a product of the three elementary rotations.
Mat3 rotation_from_euler(double alpha, double beta, double gamma);
Mat3 rotation_from_pose(const Pose& lambda);
// The inverse for |beta| < 90 deg: lambda = [r_E, alpha, beta, gamma].
Pose pose_from(const Vec3& rE, const Mat3& RE);

// ---- Bodies ----

struct BodyParams {
  double mass = 0;
  Mat3 inertia = Mat3::Zero();  // full tensor in the body frame, about the body's COM
};
std::array<BodyParams, kNumBodies> body_params(const Machine& m);

// Centre of gravity (base frame) and orientation (columns = body axes in the base frame).
struct BodyPoses {
  std::array<Vec3, kNumBodies> com;
  std::array<Mat3, kNumBodies> R;
};
BodyPoses body_poses(const Machine& m, const Vec3& rE, const Mat3& RE);

// Per-strut geometry used by body_poses (for self-checks and workspace tests).
struct StrutGeometry {
  double q = 0;      // |r_j|
  double sigma = 0;  // |u_j x n_j|
};
std::array<StrutGeometry, kNumStruts> strut_geometry(const Machine& m, const Vec3& rE, const Mat3& RE);

// Body Jacobians w.r.t. theta_dot = [v_E; omega_E]: v_k = JT[k] theta_dot, w_k = JR[k] theta_dot.
struct BodyJacobians {
  std::array<Mat36, kNumBodies> JT;
  std::array<Mat36, kNumBodies> JR;
};
// Column i: the platform moved along theta_dot = e_i, r_E(t) = r_E + v t,
// R_E(t) = exp([omega]x t) R_E, differenced at t = +-h, +-2h.
BodyJacobians body_jacobians(const Machine& m, const Vec3& rE, const Mat3& RE, double h = kPoseStep);

// M = sum_k m_k JT_k^T JT_k + JR_k^T (R_k I_k R_k^T) JR_k   (paper eq. 1).
Mat6 mass_matrix(const Machine& m, const Vec3& rE, const Mat3& RE, double h = kPoseStep);
Mat6 mass_matrix(const Machine& m, const Pose& lambda, double h = kPoseStep);

// Body velocities for one twist, by differencing the body poses along it directly (not via
// the Jacobians): the COM velocity v_k and angular velocity w_k, base frame.
struct BodyVelocities {
  std::array<Vec3, kNumBodies> v;
  std::array<Vec3, kNumBodies> w;
};
BodyVelocities body_velocities(const Machine& m, const Vec3& rE, const Mat3& RE, const Twist& twist,
                               double h = kPoseStep);

// T = sum_k 1/2 m_k |v_k|^2 + 1/2 w_k^T I_k w_k from the body velocities above.
double kinetic_energy(const Machine& m, const Vec3& rE, const Mat3& RE, const Twist& twist, double h = kPoseStep);
// T for given body velocities at given body poses.
double kinetic_energy(const Machine& m, const BodyPoses& poses, const BodyVelocities& vel);
// V = -sum_k m_k g . x_k (all 19 bodies; the rings' COMs are fixed, a constant).
double potential_energy(const Machine& m, const Vec3& rE, const Mat3& RE);

// ---- Trajectories and inverse dynamics ----

// A smooth platform motion t -> (r_E(t), R_E(t)).
using Trajectory = std::function<std::pair<Vec3, Mat3>(double)>;

// Body motion at time t by 6th-order central differences in time of the body poses.
struct BodyMotion {
  BodyPoses pose;                      // at t
  std::array<Vec3, kNumBodies> v;      // COM velocity
  std::array<Vec3, kNumBodies> a;      // COM acceleration
  std::array<Vec3, kNumBodies> w;      // angular velocity, vee(R' R^T)
  std::array<Vec3, kNumBodies> alpha;  // angular acceleration, vee(skew(R'' R^T))
};
BodyMotion body_motion(const Machine& m, const Trajectory& traj, double t, double dt = kTimeStep);

struct DynamicsSample {
  Vec3 rE = Vec3::Zero();
  Mat3 RE = Mat3::Identity();
  Pose pose = Pose::Zero();         // pose_from(rE, RE), for the fast code
  Twist theta_dot = Twist::Zero();  // [v_E; omega_E], base frame
  Vec6 theta_ddot = Vec6::Zero();   // [a_E; alpha_E]: TCP acceleration, d omega_E / dt
  Vec6 Q = Vec6::Zero();            // generalised force (includes gravity)
  double kinetic_energy = 0;        // T(t) from the body velocities
  double potential_energy = 0;      // V(t)
};
// Q = sum_k JT_k^T m_k (a_k - g) + JR_k^T (I_k alpha_k + w_k x I_k w_k), I_k in the base frame.
DynamicsSample inverse_dynamics(const Machine& m, const Trajectory& traj, double t, double dt = kTimeStep,
                                double h = kPoseStep);

// Sums of sines about the home pose: r_E(t) = r_0 + sum_i A_i sin(w_i t + p_i),
// R_E(t) = exp([phi(t)]x) R_0 with phi(t) = sum_i B_i sin(v_i t + s_i). Parameters from a
// seed; amplitudes keep the platform well inside the workspace of the default machine
// (|x|, |y| < 0.1 m, |z - z_home| < 0.07 m, |phi| < 0.17 rad); frequencies 0.3-2.5 Hz.
struct SmoothTrajectory {
  static constexpr int kTerms = 3;
  Vec3 r0 = Vec3::Zero();
  Mat3 R0 = Mat3::Identity();
  std::array<Vec3, kTerms> pos_amp{}, rot_amp{};
  std::array<double, kTerms> pos_freq{}, pos_phase{}, rot_freq{}, rot_phase{};
  std::pair<Vec3, Mat3> operator()(double t) const;
};
SmoothTrajectory smooth_trajectory(const Machine& m, std::uint64_t seed);

// r_E(t) = r_0 + v t, R_E(t) = exp([omega]x t) R_0: constant twist, theta_ddot = 0 exactly.
Trajectory constant_twist_trajectory(const Vec3& r0, const Mat3& R0, const Twist& twist);
// r_E(t) = r_0 + a t^2/2, R_E(t) = exp([alpha]x t^2/2) R_0: at t = 0 theta_dot = 0 and
// theta_ddot = [a; alpha] exactly.
Trajectory constant_acceleration_trajectory(const Vec3& r0, const Mat3& R0, const Vec6& acc);

// ---- Workspace and random poses ----

// All strut lengths within [stroke_min, stroke_max] and every |u_j x n_j| >= min_sigma.
bool in_workspace(const Machine& m, const Vec3& rE, const Mat3& RE, double min_sigma = 0.1);

// Deterministic: std::mt19937_64 (its sequence is fixed by the standard) with an own mapping
// to doubles (std::uniform_real_distribution is implementation-defined).
class PoseSampler {
 public:
  struct Box {
    double xy = 0.15;                                      // |x|, |y| <= xy [m]
    double dz = 0.10;                                      // |z - z_home| <= dz [m]
    double angle = 15.0 * 3.14159265358979323846 / 180.0;  // |alpha|, |beta|, |gamma| [rad]
    double min_sigma = 0.1;
  };
  PoseSampler(const Machine& m, std::uint64_t seed);
  PoseSampler(const Machine& m, std::uint64_t seed, const Box& box);
  // A pose inside the box and the workspace (rejection sampling).
  Pose next();
  // Uniform in [lo, hi).
  double uniform(double lo, double hi);
  Vec3 uniform_vec(double half_width);
  Twist random_twist(double v_max, double w_max);
  int rejected() const { return rejected_; }

 private:
  Machine machine_;  // a copy: samplers are often built from a temporary
  Box box_;
  std::mt19937_64 gen_;
  int rejected_ = 0;
};

// The default machine with non-axisymmetric stator and slider inertias, an unequal ring
// inertia and a platform COM offset in x and y (and a non-diagonal-looking platform).
Machine asymmetric_machine();

// asymmetric_machine() with products of inertia on the platform (its axes not principal) and
// its COM off all three axes: the full platform tensor.
Machine inertia_products_machine();

}  // namespace pkmd::oracle
