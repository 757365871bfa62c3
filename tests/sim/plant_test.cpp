// SPDX-License-Identifier: Apache-2.0
// The plant: energy balance (the check), static equilibrium, friction, drives,
// encoders, timing, fault injection, and the truth model's payload merge.
#include "pkmd/sim/plant.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"

namespace pkmd {
void PrintTo(sim::PlantStatus s, std::ostream* os) { *os << to_string(s); }
}  // namespace pkmd

namespace pkmd {
namespace {

constexpr double kPeriod = 5e-4;  // 2 kHz [s]

// One control cycle: SYNC (latch + apply), then the period.
sim::PlantStatus cycle(sim::Plant& p, double dt = kPeriod) {
  p.latch_and_apply();
  return p.advance(dt);
}

// J_q^-T g(lambda) / k_F computed here from the truth model, not by Plant::holding_currents().
StrutVec gravity_currents(const sim::Plant& p) {
  IkData<double> ik;
  EXPECT_EQ(inverse_kinematics_checked(p.model(), p.pose(), ik), KinStatus::ok);
  ActuatorSpace as;
  EXPECT_EQ(as.compute(actuator_jacobian(ik), 1e-6), KinStatus::ok);
  return as.strut_forces(gravity_force(p.model(), ik)).cwiseQuotient(p.drives().force_constant);
}

Twist excitation() {
  Twist tw;
  tw << 0.05, -0.03, 0.02, 0.05, -0.08, 0.06;
  return tw;
}

StrutVec current_offsets() {
  StrutVec d;
  d << 0.03, -0.02, 0.01, -0.03, 0.02, 0.025;  // [A]: +-3 N against ~57 N of weight per drive
  return d;
}

struct EnergyRun {
  double max_error = 0;  // max over the run of |T + V - E0 - W| [J]
  double scale = 0;      // max(|W|, T) over the run [J]
  double duration = 0;   // simulated [s]
  sim::PlantStatus status = sim::PlantStatus::ok;
  double relative() const { return max_error / scale; }
};

// Constant currents for `periods` periods; the energy balance checked after every period.
EnergyRun energy_run(const sim::PlantConfig& cfg, const Pose& pose, const Twist& tw, bool gravity_balanced, int periods,
                     double dt) {
  const Machine nom = default_machine();
  sim::Plant p(nom, cfg, pose, tw);
  EXPECT_EQ(p.status(), sim::PlantStatus::ok);
  p.set_pending_currents(gravity_balanced ? StrutVec(gravity_currents(p) + current_offsets()) : StrutVec::Zero());
  const double e0 = p.total_energy();
  EnergyRun r;
  for (int k = 0; k < periods; ++k) {
    r.status = cycle(p, dt);
    if (r.status != sim::PlantStatus::ok) break;
    r.duration = p.time();
    r.max_error = std::max(r.max_error, std::abs(p.total_energy() - e0 - p.drive_work()));
    r.scale = std::max({r.scale, std::abs(p.drive_work()), p.kinetic_energy()});
  }
  return r;
}

// ---------------------------------------------------------------- truth model

TEST(TruthMachine, PayloadMergeMatchesTwoBodiesKineticEnergy) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg;
  cfg.payload.mass = 3.0;
  cfg.payload.com = Vec3(0.05, 0.0, 0.04);  // offset from the platform COM along x only
  cfg.payload.inertia = Vec3(0.01, 0.02, 0.015);
  const Machine t = sim::truth_machine(nom, cfg);
  const double m_e = (1.0 + cfg.mass_error.platform) * nom.platform.mass;

  EXPECT_DOUBLE_EQ(t.platform.mass, m_e + 3.0);
  // First moment about the TCP is additive.
  const Vec3 first = m_e * nom.platform.com + 3.0 * cfg.payload.com;
  EXPECT_LT((t.platform.mass * t.platform.com - first).norm(), 1e-14);

  // Independent: the kinetic energy of the two bodies (each about its own COM, moved by the
  // platform's twist) equals the merged body's, for any twist and orientation. This checks
  // mass, COM and inertia (parallel-axis theorem) at once.
  const Mat3 R = rotation_matrix(Pose((Pose() << 0, 0, 0.8, 0.3, -0.2, 0.7).finished()));
  auto body_T = [&](double m, const Vec3& com, const Vec3& inertia, const Twist& tw) {
    const Vec3 w = tw.tail<3>();
    const Vec3 v = tw.head<3>() + w.cross(R * com);
    return 0.5 * m * v.squaredNorm() + 0.5 * w.dot(R * inertia.asDiagonal() * R.transpose() * w);
  };
  for (int i = 0; i < 6; ++i) {
    Twist tw = Twist::Zero();
    tw(i) = 1.0;
    tw += 0.3 * Twist::Ones();
    const double two = body_T(m_e, nom.platform.com, (1.0 + cfg.mass_error.platform) * nom.platform.inertia, tw) +
                       body_T(3.0, cfg.payload.com, cfg.payload.inertia, tw);
    const double merged = body_T(t.platform.mass, t.platform.com, t.platform.inertia, tw);
    EXPECT_NEAR(merged, two, 1e-13 * two) << i;
  }
  // Products of inertia vanish for this offset (one component), so nothing was dropped.
  const Mat3 full = sim::merged_platform_inertia(nom, cfg);
  EXPECT_LT((full - Mat3(full.diagonal().asDiagonal())).norm(), 1e-16);
}

TEST(TruthMachine, OffAxisPayloadDropsOnlyProductsOfInertia) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg;
  cfg.payload.com = Vec3(0.05, 0.02, 0.10);
  const Mat3 full = sim::merged_platform_inertia(nom, cfg);
  EXPECT_GT(std::abs(full(0, 2)), 1e-4);  // the limitation documented in plant_config.hpp
  EXPECT_LT((full - full.transpose()).norm(), 1e-16);
  EXPECT_EQ(sim::truth_machine(nom, cfg).platform.inertia, full.diagonal());
}

TEST(TruthMachine, MassErrorsGravityStrokeAndDrives) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg;
  cfg.gravity = Vec3(0.0, 0.0, -9.80665);
  cfg.force_constant_scale[2] = 1.1;
  cfg.current_limit_scale[4] = 0.8;
  cfg.static_friction_ratio = 1.3;
  const Machine t = sim::truth_machine(nom, cfg);
  EXPECT_DOUBLE_EQ(t.slider.mass, nom.slider.mass * (1.0 + cfg.mass_error.slider));
  EXPECT_DOUBLE_EQ(t.stator.mass, nom.stator.mass * (1.0 + cfg.mass_error.stator));
  EXPECT_DOUBLE_EQ(t.ring.mass, nom.ring.mass * (1.0 + cfg.mass_error.ring));
  EXPECT_DOUBLE_EQ(t.slider.inertia.x(), nom.slider.inertia.x() * (1.0 + cfg.mass_error.slider));
  EXPECT_NE(t.slider.mass, nom.slider.mass);  // the defaults are never the nominal
  EXPECT_EQ(t.gravity, *cfg.gravity);
  EXPECT_DOUBLE_EQ(t.stroke_min, nom.stroke_min - cfg.end_stop_margin);
  EXPECT_DOUBLE_EQ(t.stroke_max, nom.stroke_max + cfg.end_stop_margin);
  const sim::DriveTruth d = sim::truth_drives(nom, cfg);
  EXPECT_DOUBLE_EQ(d.force_constant(2), 1.1 * nom.drives.force_constant);
  EXPECT_DOUBLE_EQ(d.current_limit(4), 0.8 * nom.drives.current_limit);
  EXPECT_DOUBLE_EQ(d.coulomb(1), cfg.coulomb_scale[1] * nom.drives.friction.coulomb);
  EXPECT_DOUBLE_EQ(d.breakaway(1), 1.3 * d.coulomb(1));
  EXPECT_DOUBLE_EQ(d.viscous(5), cfg.viscous_scale[5] * nom.drives.friction.viscous);
  EXPECT_DOUBLE_EQ(d.encoder_resolution, nom.drives.encoder_resolution);
}

TEST(PlantConfigValidation, RejectsBadValuesAsStatus) {
  const Machine nom = default_machine();
  auto status_of = [&](auto edit) {
    sim::PlantConfig c;
    edit(c);
    return sim::Plant(nom, c).status();
  };
  EXPECT_EQ(status_of([](sim::PlantConfig&) {}), sim::PlantStatus::ok);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.payload.mass = -1; }), sim::PlantStatus::bad_payload);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.payload.com.x() = NAN; }), sim::PlantStatus::bad_payload);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.mass_error.slider = -1.0; }), sim::PlantStatus::bad_mass_error);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.coulomb_scale[3] = -0.1; }), sim::PlantStatus::bad_friction);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.static_friction_ratio = 0.9; }), sim::PlantStatus::bad_friction);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.force_constant_scale[0] = 0; }),
            sim::PlantStatus::bad_force_constant);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.current_limit_scale[5] = -1; }), sim::PlantStatus::bad_current_limit);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.encoder_resolution = 0.0; }),
            sim::PlantStatus::bad_encoder_resolution);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.encoder_resolution = 1e-10; }),
            sim::PlantStatus::bad_encoder_resolution);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.substeps = 0; }), sim::PlantStatus::bad_substeps);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.gravity = Vec3(0, 0, INFINITY); }), sim::PlantStatus::bad_gravity);
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.end_stop_margin = -0.001; }), sim::PlantStatus::bad_end_stop_margin);
  for (double noise : {-0.001, 0.11, double(NAN), double(INFINITY)})
    EXPECT_EQ(status_of([&](sim::PlantConfig& c) { c.current_noise = noise; }), sim::PlantStatus::bad_current_noise)
        << noise;
  EXPECT_EQ(status_of([](sim::PlantConfig& c) { c.current_noise = 0.1; }), sim::PlantStatus::ok);
  EXPECT_STRNE(to_string(sim::PlantStatus::bad_current_noise), "unknown");

  // A refused plant stays inert.
  sim::PlantConfig bad;
  bad.substeps = 0;
  sim::Plant p(nom, bad);
  EXPECT_EQ(p.advance(kPeriod), sim::PlantStatus::bad_substeps);
  EXPECT_EQ(p.reset(nom.home_pose), sim::PlantStatus::bad_substeps);
}

TEST(PlantConfigValidation, RejectsUnreachableInitialPose) {
  const Machine nom = default_machine();
  Pose far = nom.home_pose;
  far(2) = 2.0;
  sim::Plant p(nom, sim::PlantConfig{}, far);
  EXPECT_EQ(p.status(), sim::PlantStatus::bad_initial_state);
  EXPECT_EQ(p.kin_status(), KinStatus::stroke_above_max);
  EXPECT_EQ(p.advance(kPeriod), sim::PlantStatus::bad_initial_state);
  EXPECT_EQ(p.reset(nom.home_pose), sim::PlantStatus::ok);  // a good pose recovers it
  EXPECT_EQ(p.advance(kPeriod), sim::PlantStatus::ok);
  EXPECT_EQ(p.advance(0.0), sim::PlantStatus::bad_period);
  EXPECT_EQ(p.advance(NAN), sim::PlantStatus::bad_period);
  EXPECT_EQ(p.status(), sim::PlantStatus::ok);  // a bad period changes nothing
}

// ---------------------------------------------------------------- energy

// The check: without friction, with constant currents, T + V changes by the drives'
// work to integration accuracy. Gravity-balanced currents plus a +-3 N excitation and an
// initial twist (the platform drifts and tips: a rich motion) for 0.6 s at 2 kHz, 4 substeps.
TEST(PlantEnergy, ConstantCurrentsBalanceTheDriveWork) {
  const Machine nom = default_machine();
  const EnergyRun r =
      energy_run(sim::PlantConfig{}.without_friction(), nom.home_pose, excitation(), true, 1200, kPeriod);
  ASSERT_EQ(r.status, sim::PlantStatus::ok);
  EXPECT_GE(r.duration, 0.6 - 1e-9);
  std::printf("constant currents: %.2f s, max(|W|, T) = %.4g J, max |dE - W| = %.3e J, relative %.3e\n", r.duration,
              r.scale, r.max_error, r.relative());
  EXPECT_GT(r.scale, 1.0);        // the check is not trivially small
  EXPECT_LT(r.relative(), 1e-6);  // the requirement; reached: ~1e-13 (see the printout)
  EXPECT_LT(r.relative(), 1e-10);
}

// Zero currents: the unactuated machine thrown up from home at 2.2 m/s rises and falls back
// (0.52 s until it reaches the lower end stop); gravity alone does work, W = 0.
TEST(PlantEnergy, UnactuatedBallisticFlightConservesEnergy) {
  const Machine nom = default_machine();
  Twist tw = Twist::Zero();
  tw(0) = 0.02;
  tw(2) = 2.2;
  tw(3) = 0.05;
  const EnergyRun r = energy_run(sim::PlantConfig{}.without_friction(), nom.home_pose, tw, false, 1000, kPeriod);
  ASSERT_EQ(r.status, sim::PlantStatus::ok);
  EXPECT_GE(r.duration, 0.5 - 1e-9);
  std::printf("zero currents: %.2f s, max T = %.4g J, max |dE| = %.3e J, relative %.3e\n", r.duration, r.scale,
              r.max_error, r.relative());
  EXPECT_LT(r.relative(), 1e-10);
}

// RK4: the energy error falls as h^4. Periods of 4 ms (so that even the finest run stays
// above round-off) with 1, 2, 4, 8 substeps (h = 4 ms .. 0.5 ms) over 0.6 s.
TEST(PlantEnergy, ErrorConvergesAsFourthPowerOfTheStep) {
  const Machine nom = default_machine();
  double prev = 0;
  for (int sub : {1, 2, 4, 8}) {
    sim::PlantConfig cfg = sim::PlantConfig{}.without_friction();
    cfg.substeps = sub;
    const EnergyRun r = energy_run(cfg, nom.home_pose, excitation(), true, 150, 4e-3);
    ASSERT_EQ(r.status, sim::PlantStatus::ok);
    if (prev > 0) {
      const double order = std::log2(prev / r.max_error);
      std::printf("h = %.0f us: relative error %.3e, observed order %.2f\n", 4e3 / sub, r.relative(), order);
      EXPECT_GT(order, 3.7);
      EXPECT_LT(order, 4.3);
    } else {
      std::printf("h = %.0f us: relative error %.3e\n", 4e3 / sub, r.relative());
    }
    prev = r.max_error;
  }
}

// With friction (default Coulomb + viscous, stick-slip under oscillating currents), T + V
// changes by the drive work, friction and friction impulses included.
TEST(PlantEnergy, BalanceHoldsWithStickSlipFriction) {
  const Machine nom = default_machine();
  sim::Plant p(nom, sim::PlantConfig{});
  const StrutVec hold = gravity_currents(p);
  const double e0 = p.total_energy();
  double err = 0, scale = 0;
  int stuck_samples = 0, slip_samples = 0;
  for (int k = 0; k < 2000; ++k) {
    const double t = k * kPeriod;
    StrutVec i = hold;
    for (int j = 0; j < kNumStruts; ++j) i(j) += 0.25 * std::sin(2 * M_PI * 2.0 * t + j);  // +-25 N
    p.set_pending_currents(i);
    ASSERT_EQ(cycle(p), sim::PlantStatus::ok) << k;
    err = std::max(err, std::abs(p.total_energy() - e0 - p.drive_work()));
    scale = std::max({scale, std::abs(p.motor_work()), p.friction_dissipation(), p.kinetic_energy()});
    for (int j = 0; j < kNumStruts; ++j) (p.sticking(j) ? stuck_samples : slip_samples)++;
  }
  std::printf("stick-slip: dissipated %.4g J, max |dE - W| = %.3e J, relative %.3e; stuck %d / slip %d samples\n",
              p.friction_dissipation(), err, err / scale, stuck_samples, slip_samples);
  EXPECT_GT(stuck_samples, 100);  // it really sticks ...
  EXPECT_GT(slip_samples, 100);   // ... and slips
  EXPECT_GT(p.friction_dissipation(), 0.0);
  EXPECT_LT(err / scale, 1e-8);
}

// ---------------------------------------------------------------- statics and friction

TEST(PlantStatics, GravityCurrentsHoldThePlatformWithoutDrift) {
  const Machine nom = default_machine();
  Pose tilted;
  tilted << 0.05, -0.04, 0.85, 0.08, -0.06, 0.1;
  for (const Pose& pose : {nom.home_pose, tilted}) {
    sim::Plant p(nom, sim::PlantConfig{}.without_friction(), pose);
    const StrutVec i = gravity_currents(p);
    EXPECT_LT((i - p.holding_currents()).cwiseAbs().maxCoeff(), 1e-12);
    p.set_pending_currents(i);
    const StrutVec q0 = p.q();
    for (int k = 0; k < 2000; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
    const double drift = (p.q() - q0).cwiseAbs().maxCoeff();
    const double pose_drift = (p.pose().head<3>() - pose.head<3>()).norm();
    std::printf("static hold 1 s: strut drift %.2e m, TCP drift %.2e m\n", drift, pose_drift);
    EXPECT_LT(drift, 1e-6);
    EXPECT_LT(pose_drift, 1e-6);
  }
}

TEST(PlantFriction, UnactuatedMachineFallsAgainstDefaultFriction) {
  // Default Coulomb friction is 13.5-17 N per drive; the weight loads each drive with ~57 N.
  const Machine nom = default_machine();
  sim::Plant p(nom, sim::PlantConfig{});
  const double z0 = p.pose()(2);
  const double e0 = p.total_energy();
  for (int k = 0; k < 200; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);  // 0.1 s
  EXPECT_LT(p.pose()(2), z0 - 0.01);
  for (int j = 0; j < kNumStruts; ++j) {
    EXPECT_FALSE(p.sticking(j));
    EXPECT_LT(p.q_dot()(j), 0.0);
    // Kinetic friction opposes the motion: Coulomb plus viscous.
    EXPECT_NEAR(p.friction_forces()(j), -p.drives().coulomb(j) + p.drives().viscous(j) * p.q_dot()(j), 1e-9);
  }
  EXPECT_GT(p.friction_dissipation(), 0.0);
  EXPECT_NEAR(p.total_energy() - e0, -p.friction_dissipation(), 1e-9 * std::abs(p.friction_dissipation()));
}

TEST(PlantFriction, CoulombAboveTheWeightHoldsTheMachineExactly) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg;
  cfg.coulomb_scale.fill(6.0);  // 90 N per drive against ~57 N of weight
  sim::Plant p(nom, cfg);
  const StrutVec q0 = p.q();
  const StrutVec weight = gravity_currents(p).cwiseProduct(p.drives().force_constant);
  for (int k = 0; k < 2000; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);  // 1 s
  EXPECT_LT((p.q() - q0).cwiseAbs().maxCoeff(), 1e-12);
  for (int j = 0; j < kNumStruts; ++j) {
    EXPECT_TRUE(p.sticking(j));
    // With zero current the static friction carries the weight: f = -friction = J_q^-T g.
    EXPECT_NEAR(-p.friction_forces()(j), weight(j), 1e-9 * weight.norm());
  }
  EXPECT_NEAR(p.friction_dissipation(), 0.0, 1e-12);
}

TEST(PlantFriction, StandstillUnderSmallForcesDoesNotDriftAndLargeForcesBreakLoose) {
  const Machine nom = default_machine();
  sim::Plant p(nom, sim::PlantConfig{});
  const StrutVec hold = gravity_currents(p);
  // +-8 N of imbalance, below every drive's 13.5 N Coulomb friction: no creep at all.
  StrutVec small;
  small << 0.08, -0.08, 0.05, -0.05, 0.08, -0.06;
  p.set_pending_currents(hold + small);
  const StrutVec q0 = p.q();
  for (int k = 0; k < 2000; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
  EXPECT_LT((p.q() - q0).cwiseAbs().maxCoeff(), 1e-12);
  for (int j = 0; j < kNumStruts; ++j) EXPECT_TRUE(p.sticking(j));
  // 40 N on drive 0: it breaks loose and extends.
  StrutVec big = StrutVec::Zero();
  big(0) = 0.4;
  p.set_pending_currents(hold + big);
  for (int k = 0; k < 200; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
  EXPECT_GT(p.q()(0) - q0(0), 1e-4);
  EXPECT_FALSE(p.sticking(0));
}

// Stiction above Coulomb: a load between the two is held (a Coulomb-only model would slip),
// a load above the breakaway force breaks the drive loose.
TEST(PlantFriction, BreakawayForceAboveCoulombIsHeld) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg;
  cfg.coulomb_scale.fill(6.0);      // 90 N kinetic
  cfg.static_friction_ratio = 1.5;  // 135 N breakaway
  sim::Plant p(nom, cfg);
  const StrutVec q0 = p.q();
  const StrutVec weight = gravity_currents(p).cwiseProduct(p.drives().force_constant);  // ~57 N
  StrutVec i = StrutVec::Zero();
  i(0) = -0.6;  // -60 N: drive 0's static friction must carry |-60 - 57| = 117 N > 90 N
  p.set_pending_currents(i);
  for (int k = 0; k < 400; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
  EXPECT_LT((p.q() - q0).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(p.sticking(0));
  EXPECT_NEAR(p.friction_forces()(0), -60.0 - weight(0), 1e-9 * weight.norm());
  EXPECT_GT(std::abs(p.friction_forces()(0)), p.drives().coulomb(0));
  i(0) = -0.9;  // 147 N > 135 N: breaks loose and retracts
  p.set_pending_currents(i);
  for (int k = 0; k < 100; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
  EXPECT_FALSE(p.sticking(0));
  EXPECT_LT(p.q()(0) - q0(0), -1e-5);
  EXPECT_NEAR(p.friction_forces()(0), -p.drives().coulomb(0) + p.drives().viscous(0) * p.q_dot()(0), 1e-9);
}

TEST(PlantFriction, ViscousFrictionDissipatesTheFrictionWork) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg = sim::PlantConfig{}.without_friction();
  cfg.viscous_scale.fill(10.0);  // 400 N s/m, no Coulomb
  sim::Plant p(nom, cfg, nom.home_pose, excitation());
  const double e0 = p.total_energy();
  double prev_e = e0;
  for (int k = 0; k < 600; ++k) {
    ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
    EXPECT_LE(p.total_energy(), prev_e + 1e-12);  // zero currents: energy only decreases
    prev_e = p.total_energy();
  }
  const double d = p.friction_dissipation();
  std::printf("viscous: T + V fell by %.6g J, friction work %.6g J\n", e0 - p.total_energy(), d);
  EXPECT_GT(d, 1.0);
  EXPECT_NEAR(e0 - p.total_energy(), d, 1e-10 * d);
  EXPECT_DOUBLE_EQ(p.motor_work(), 0.0);
}

// ---------------------------------------------------------------- drives, encoders, timing

TEST(PlantDrives, CurrentIsSaturatedAtEachDrivesLimit) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg;
  cfg.current_limit_scale[1] = 0.8;  // 20 A
  sim::Plant p(nom, cfg);
  StrutVec cmd;
  cmd << 100.0, 100.0, -100.0, 3.0, -3.0, NAN;
  p.set_pending_currents(cmd);
  EXPECT_EQ(p.active_currents(), StrutVec::Zero());  // not before SYNC
  p.latch_and_apply();
  StrutVec expect;
  expect << 25.0, 20.0, -25.0, 3.0, -3.0, 0.0;
  EXPECT_EQ(p.active_currents(), expect);
  EXPECT_EQ(p.motor_forces(), p.drives().force_constant.cwiseProduct(expect));
}

TEST(PlantEncoders, CountsAreQuantisedStrutLengths) {
  const Machine nom = default_machine();
  for (double res : {1e-6, 1e-4}) {
    sim::PlantConfig cfg;
    cfg.encoder_resolution = res;
    sim::Plant p(nom, cfg, nom.home_pose, excitation());
    for (int k = 0; k < 50; ++k) {
      p.latch_and_apply();
      for (int j = 0; j < kNumStruts; ++j) {
        EXPECT_EQ(p.latched_counts()[j], static_cast<std::int32_t>(std::lround(p.q()(j) / res)));
        EXPECT_LE(std::abs(p.latched_counts()[j] * res - p.q()(j)), 0.5 * res * (1 + 1e-9));
      }
      ASSERT_EQ(p.advance(kPeriod), sim::PlantStatus::ok);
    }
  }
}

TEST(PlantEncoders, CountsAreLatchedAtSyncAndAStuckEncoderRepeats) {
  const Machine nom = default_machine();
  sim::Plant p(nom, sim::PlantConfig{});  // falls: every strut moves
  p.latch_and_apply();
  const auto at_sync = p.latched_counts();
  ASSERT_EQ(p.advance(kPeriod), sim::PlantStatus::ok);
  EXPECT_EQ(p.latched_counts(), at_sync);  // the period does not change what was latched
  p.set_encoder_stuck(2, true);
  p.latch_and_apply();
  const std::int32_t stuck = p.latched_counts()[2];
  for (int k = 0; k < 40; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
  p.latch_and_apply();
  EXPECT_EQ(p.latched_counts()[2], stuck);
  EXPECT_NE(static_cast<std::int32_t>(std::lround(p.q()(2) / p.drives().encoder_resolution)), stuck);
  EXPECT_NE(p.latched_counts()[1], at_sync[1]);
  p.set_encoder_stuck(2, false);
  p.latch_and_apply();
  EXPECT_EQ(p.latched_counts()[2], static_cast<std::int32_t>(std::lround(p.q()(2) / p.drives().encoder_resolution)));
}

// A command set after SYNC k has no effect during period k and its full effect in k+1.
TEST(PlantTiming, CommandActsOneCycleLater) {
  const Machine nom = default_machine();
  sim::Plant p(nom, sim::PlantConfig{}.without_friction());
  const StrutVec hold = gravity_currents(p);
  p.set_pending_currents(hold);
  p.latch_and_apply();  // SYNC 0: the holding currents become active
  ASSERT_EQ(p.advance(kPeriod), sim::PlantStatus::ok);
  p.latch_and_apply();  // SYNC 1
  StrutVec step = StrutVec::Zero();
  step(3) = 2.0;                                        // +200 N on drive 3
  p.set_pending_currents(hold + step);                  // computed after SYNC 1
  ASSERT_EQ(p.advance(kPeriod), sim::PlantStatus::ok);  // period 1: still the old command
  EXPECT_LT(p.twist().norm(), 1e-12);
  EXPECT_EQ(p.active_currents(), hold);
  p.latch_and_apply();  // SYNC 2: now active
  EXPECT_EQ(p.active_currents(), hold + step);
  // Period 2: the strut accelerations are M_q^-1 df from the first substep on.
  IkData<double> ik;
  inverse_kinematics(p.model(), p.pose(), ik);
  const Mat6 Jq = actuator_jacobian(ik);
  Mat6 M;
  mass_matrix(p.model(), ik, M);
  ActuatorSpace as;
  ASSERT_EQ(as.compute(Jq, 1e-6), KinStatus::ok);
  const StrutVec q_ddot = as.mass_matrix(M).llt().solve(p.drives().force_constant.cwiseProduct(step));
  ASSERT_EQ(p.advance(kPeriod), sim::PlantStatus::ok);
  const StrutVec expect = q_ddot * kPeriod;
  EXPECT_LT((p.q_dot() - expect).norm(), 1e-3 * expect.norm());
}

// ---------------------------------------------------------------- fault injection

TEST(PlantFaults, BlockedPlatformDoesNotMoveUnderFullCurrent) {
  const Machine nom = default_machine();
  sim::Plant p(nom, sim::PlantConfig{});
  p.set_pending_currents(StrutVec::Constant(5.0));  // 500 N up on every drive
  for (int k = 0; k < 100; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
  ASSERT_GT(p.kinetic_energy(), 0.0);
  const double t_before = p.kinetic_energy();
  const Pose at_block = p.pose();
  const double e0 = p.total_energy() - p.drive_work();
  p.block(true);
  EXPECT_EQ(p.twist(), Twist::Zero());
  EXPECT_DOUBLE_EQ(p.constraint_loss(), t_before);
  const double w_block = p.drive_work();
  for (int k = 0; k < 200; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
  EXPECT_EQ(p.pose(), at_block);
  EXPECT_DOUBLE_EQ(p.drive_work(), w_block);  // a clamped machine takes no work
  p.block(false);
  for (int k = 0; k < 20; ++k) ASSERT_EQ(cycle(p), sim::PlantStatus::ok);
  EXPECT_GT(p.pose()(2), at_block(2));
  // T + V - W + clamp loss is still the initial total.
  EXPECT_NEAR(p.total_energy() - p.drive_work() + p.constraint_loss(), e0, 1e-9 * std::abs(e0));
}

TEST(PlantFaults, EndStopStopsTheMachineAndLatches) {
  const Machine nom = default_machine();
  sim::Plant p(nom, sim::PlantConfig{}.without_friction());  // unactuated: falls onto the lower stops
  const double e0 = p.total_energy();
  sim::PlantStatus s = sim::PlantStatus::ok;
  int k = 0;
  for (; k < 2000 && s == sim::PlantStatus::ok; ++k) s = cycle(p);
  EXPECT_EQ(s, sim::PlantStatus::end_stop);
  EXPECT_EQ(p.kin_status(), KinStatus::stroke_below_min);
  EXPECT_LT(k, 600);
  EXPECT_GE(p.q().minCoeff(), p.model().machine.stroke_min);  // stopped at the last state inside
  EXPECT_EQ(p.twist(), Twist::Zero());
  EXPECT_GT(p.constraint_loss(), 1.0);
  EXPECT_NEAR(p.total_energy() + p.constraint_loss(), e0, 1e-9 * std::abs(e0));
  EXPECT_EQ(p.advance(kPeriod), sim::PlantStatus::end_stop);  // latched
  EXPECT_EQ(p.reset(nom.home_pose), sim::PlantStatus::ok);
  EXPECT_EQ(cycle(p), sim::PlantStatus::ok);
}

// ---------------------------------------------------------------- cost

// A realistic load: a joint-space PD on the latched counts moves every strut +-10 mm at 1 Hz,
// so the drives reverse, stick and slip. Best of 5 runs of 1 s simulated; reported, not
// asserted (machines and their load differ).
TEST(PlantCost, MicrosecondsPerControlPeriod) {
  const Machine nom = default_machine();
  constexpr int kPeriods = 2000;
  constexpr double kp = 200.0, kd = 4.0;  // [A/m], [A s/m]: 20 kN/m, 400 N s/m at 100 N/A
  double best = 1e300;
  for (int run = 0; run < 5; ++run) {
    sim::Plant p(nom, sim::PlantConfig{});
    const StrutVec hold = gravity_currents(p);
    const StrutVec q0 = p.q();
    const double res = p.drives().encoder_resolution;
    StrutVec q_prev = q0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < kPeriods; ++k) {
      p.latch_and_apply();
      StrutVec q, i;
      for (int j = 0; j < kNumStruts; ++j) {
        q(j) = p.latched_counts()[j] * res;
        const double q_d = q0(j) + 0.01 * std::sin(2 * M_PI * 1.0 * k * kPeriod + j);
        i(j) = hold(j) + kp * (q_d - q(j)) - kd * (q(j) - q_prev(j)) / kPeriod;
      }
      q_prev = q;
      p.set_pending_currents(i);
      ASSERT_EQ(p.advance(kPeriod), sim::PlantStatus::ok) << k;
    }
    const double us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / kPeriods;
    best = std::min(best, us);
  }
  std::printf("plant cost: %.2f us per 500 us period (best of 5; %d RK4 substeps, stick-slip friction)\n", best,
              sim::PlantConfig{}.substeps);
  RecordProperty("us_per_period", std::to_string(best));
}

// Current noise: white, one independent value per drive and period, of the stated standard
// deviation (a share of the drive's peak current) on the force each drive applies, from the
// SYNC on; none by default; the same seed gives the same sequence, another seed another one.
TEST(PlantNoise, TheAppliedForceCarriesTheStatedNoise) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg;
  cfg.current_noise = 0.01;
  cfg.noise_seed = 7;
  cfg.current_limit_scale = {1.0, 0.8, 1.2, 1.0, 1.0, 0.9};  // the share is of each drive's own limit
  sim::Plant p(nom, cfg), same(nom, cfg), quiet(nom, sim::PlantConfig{});
  cfg.noise_seed = 8;
  sim::Plant other(nom, cfg);
  ASSERT_EQ(p.status(), sim::PlantStatus::ok);
  constexpr int kPeriods = 20000;
  StrutVec sum = StrutVec::Zero(), sum_sq = StrutVec::Zero(), lag = StrutVec::Zero(), prev = StrutVec::Zero();
  double cross = 0;  // drive 1 x drive 2
  int differs = 0;
  for (int k = 0; k < kPeriods; ++k) {
    // No command: what the drives apply is the noise alone (nothing advances: the SYNC only).
    for (sim::Plant* x : {&p, &same, &quiet, &other}) x->latch_and_apply();
    const StrutVec f = p.motor_forces();
    ASSERT_EQ(f, same.motor_forces()) << k;
    ASSERT_TRUE(quiet.motor_forces().isZero(0.0)) << k;
    differs += f != other.motor_forces();
    sum += f;
    sum_sq += f.cwiseAbs2();
    lag += f.cwiseProduct(prev);
    cross += f(0) * f(1);
    prev = f;
  }
  const StrutVec sigma = 0.01 * p.drives().force_constant.cwiseProduct(p.drives().current_limit);  // [N]
  const StrutVec mean = sum / kPeriods;
  const StrutVec sd = (sum_sq / kPeriods - mean.cwiseAbs2()).cwiseSqrt();
  for (int j = 0; j < kNumStruts; ++j) {
    std::printf("drive %d: force noise %.4f N, stated %.4f N (ratio %.4f)\n", j + 1, sd(j), sigma(j), sd(j) / sigma(j));
    EXPECT_NEAR(sd(j) / sigma(j), 1.0, 0.05) << "drive " << j + 1;
    EXPECT_LT(std::abs(mean(j)), 5.0 * sigma(j) / std::sqrt(double(kPeriods))) << "zero mean, drive " << j + 1;
    // White: no correlation from one period to the next (|rho| ~ 1/sqrt(N) = 0.007).
    EXPECT_LT(std::abs(lag(j) / kPeriods) / (sd(j) * sd(j)), 0.04) << "drive " << j + 1;
  }
  EXPECT_LT(std::abs(cross / kPeriods) / (sd(0) * sd(1)), 0.04) << "independent per drive";
  EXPECT_GT(differs, kPeriods - 10) << "another seed, another sequence";

  // From every reset the same sequence again.
  sim::Plant r(nom, cfg);
  r.latch_and_apply();
  const StrutVec first = r.motor_forces();
  r.latch_and_apply();
  ASSERT_EQ(r.reset(nom.home_pose), sim::PlantStatus::ok);
  r.latch_and_apply();
  EXPECT_EQ(r.motor_forces(), first);
}

}  // namespace
}  // namespace pkmd
