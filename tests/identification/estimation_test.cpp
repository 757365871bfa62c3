// SPDX-License-Identifier: Apache-2.0
// Estimation from recordings of known parameters along seeded random motions (no closed loop):
// the forces computed with drive_regressor and a known p (the default machine with the plant's
// payload and mass errors, friction per drive), written as a recording (commanded current =
// f / k_F shifted back by the command delay, q quantised to the 1 um encoder).
#include "pkmd/identification/estimation.hpp"

#include <gtest/gtest.h>

#include <functional>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "pkmd/identification/regressor.hpp"
#include "pkmd/sim/plant_config.hpp"

namespace pkmd::ident {
namespace {

struct Truth {
  Model model;
  ParameterLayout layout;
  Eigen::VectorXd p;
};

Truth truth(ParameterOptions po = {}) {
  const Machine nominal = default_machine();
  const sim::PlantConfig plant;
  const Machine tm = sim::truth_machine(nominal, plant);
  const sim::DriveTruth d = sim::truth_drives(nominal, plant);
  DriveFriction fr;
  fr.coulomb = d.coulomb;
  fr.viscous = d.viscous;
  if (po.friction_offset) fr.offset << 2.0, -1.0, 0.5, 3.0, -2.5, 1.0;
  Truth t{make_model(nominal), ParameterLayout(po), {}};
  t.p = pack(t.layout, tm, fr);
  return t;
}

EstimationSetup setup() {
  EstimationSetup s;
  s.model = make_model(default_machine());
  s.friction.coulomb.setConstant(15.0);
  s.friction.viscous.setConstant(40.0);
  s.rate_hz = 2000;
  s.command_delay = 1.5;
  s.coulomb_velocity = 2e-4;
  s.config_name = "test";
  return s;
}

// The true base parameters and the estimate, side by side (printed for the report).
void print(const Estimate& e, const Eigen::VectorXd& truth_base, const char* title) {
  std::printf("%s: b = %d, %d samples, %d equations, cond %.4g, sigma [N] %.3g %.3g %.3g %.3g %.3g %.3g\n", title,
              e.base.rank, e.samples, e.equations, e.condition_number, e.sigma(0), e.sigma(1), e.sigma(2), e.sigma(3),
              e.sigma(4), e.sigma(5));
  for (int i = 0; i < e.base.rank; ++i) {
    const double err = e.base_wls(i) - truth_base(i);
    std::printf("  %-48s true %12.6g  est %12.6g  std %9.3g  err/std %7.2f  rel std %8.2g\n",
                e.base.names[static_cast<std::size_t>(i)].c_str(), truth_base(i), e.base_wls(i), e.base_std(i),
                err / e.base_std(i), e.base_std(i) / std::abs(truth_base(i)));
  }
}

// The size a base parameter's error is judged against: its true value, or (a combination of
// values near zero: a product of inertia, an axial inertia) the largest of its members' typical
// sizes (parameter_scale).
Eigen::VectorXd lumped_scale(const Estimate& e, const Eigen::VectorXd& tb) {
  const Eigen::VectorXd scale = parameter_scale(e.layout, e.p_config);
  Eigen::VectorXd s(e.base.rank);
  for (int i = 0; i < e.base.rank; ++i) {
    s(i) = std::abs(tb(i));
    for (int k = 0; k < e.layout.size(); ++k) s(i) = std::max(s(i), std::abs(e.base.K(i, k)) * scale(k));
  }
  return s;
}

TEST(Estimation, RecoversTheBaseParametersWithoutNoise) {
  const Truth t = truth();
  SyntheticOptions so;
  so.duration = 30;
  so.seed = 3;
  const Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  const Estimate e = estimate(rec, setup());
  const Eigen::VectorXd tb = e.base.K * t.p;
  print(e, tb, "noise-free");
  const Eigen::VectorXd s = lumped_scale(e, tb);
  for (int i = 0; i < e.base.rank; ++i)
    EXPECT_NEAR(e.base_wls(i), tb(i), std::max(2e-3 * s(i), 2 * e.base_std(i)))
        << e.base.names[static_cast<std::size_t>(i)];
  EXPECT_LT(e.condition_number, 1e3);
  std::string why;
  EXPECT_TRUE(physically_consistent(e.layout, e.p, default_machine().stroke_max, &why)) << why;
  // The consistent solution fits as the WLS one does.
  for (int j = 0; j < kNumStruts; ++j) EXPECT_LT(e.rms_consistent(j), 1.05 * e.rms_wls(j) + 1e-6);
}

// Without quantisation and without Coulomb friction, what remains is the pipeline's own error
// (the filter's pass band, the differences, the interpolation of the delayed current): about
// 1e-5 of a parameter. (The Coulomb step is what the noise-free case above is limited by: its
// instant between two samples is seen to a sample, 0.13 N rms of residual.)
TEST(Estimation, PipelineErrorWithoutQuantisationAndCoulomb) {
  Truth t = truth();
  t.p.segment<kNumStruts>(t.layout.coulomb(0)).setZero();
  SyntheticOptions so;
  so.duration = 30;
  so.seed = 3;
  so.quantise = false;
  const Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  const Estimate e = estimate(rec, setup());
  const Eigen::VectorXd tb = e.base.K * t.p;
  print(e, tb, "exact q, no Coulomb");
  const Eigen::VectorXd s = lumped_scale(e, tb);
  for (int i = 0; i < e.base.rank; ++i)
    EXPECT_NEAR(e.base_wls(i), tb(i), 1e-2 * s(i)) << e.base.names[static_cast<std::size_t>(i)];
  EXPECT_LT(e.sigma.maxCoeff(), 0.002);
}

TEST(Estimation, WithCurrentNoiseEveryBaseParameterWithinThreeStd) {
  const Truth t = truth();
  SyntheticOptions so;
  so.duration = 40;
  so.seed = 5;
  so.current_noise = 0.002;  // 0.2 % of the peak current
  const Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  const Estimate e = estimate(rec, setup());
  const Eigen::VectorXd tb = e.base.K * t.p;
  print(e, tb, "noise 0.2 %");
  int within2 = 0, well = 0;
  for (int i = 0; i < e.base.rank; ++i) {
    const std::string& name = e.base.names[static_cast<std::size_t>(i)];
    EXPECT_LT(std::abs(e.base_wls(i) - tb(i)), 3 * e.base_std(i)) << name;
    if (e.base_std(i) < 0.01 * std::abs(tb(i))) {
      ++well;
      EXPECT_LT(std::abs(e.base_wls(i) - tb(i)), 0.02 * std::abs(tb(i))) << name;
      if (std::abs(e.base_wls(i) - tb(i)) < 0.02 * std::abs(tb(i))) ++within2;
    }
  }
  std::printf("%d of %d base parameters with relative std < 1 %%, %d of them within 2 %%\n", well, e.base.rank,
              within2);
  EXPECT_GT(well, e.base.rank / 3);
  std::string why;
  EXPECT_TRUE(physically_consistent(e.layout, e.p, default_machine().stroke_max, &why)) << why;
  // The physical values: the platform carries the payload (2 kg) and its mass error.
  const Eigen::VectorXd g = physical_values(e.layout, e.p), gt = physical_values(t.layout, t.p);
  const Eigen::VectorXd gs = (physical_jacobian(e.layout, e.p, parameter_scale(e.layout, e.p_config)) * e.p_covariance *
                              physical_jacobian(e.layout, e.p, parameter_scale(e.layout, e.p_config)).transpose())
                                 .diagonal()
                                 .cwiseSqrt();
  const auto names = physical_names(e.layout);
  for (std::size_t i = 0; i < names.size(); ++i)
    std::printf("  %-34s true %12.6g  est %12.6g  std %9.3g\n", names[i].name.c_str(), gt(static_cast<Eigen::Index>(i)),
                g(static_cast<Eigen::Index>(i)), gs(static_cast<Eigen::Index>(i)));
  for (int j = 0; j < kNumStruts; ++j) {
    EXPECT_NEAR(e.p(e.layout.coulomb(j)), t.p(t.layout.coulomb(j)), 1.0) << j;
    EXPECT_NEAR(e.p(e.layout.viscous(j)), t.p(t.layout.viscous(j)), 3.0) << j;
  }
}

TEST(Estimation, RefusesAStandstill) {
  const Truth t = truth();
  SyntheticOptions so;
  so.duration = 20;
  so.active.setZero();
  const Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  try {
    (void)estimate(rec, setup());
    FAIL() << "accepted";
  } catch (const Refusal& r) {
    EXPECT_NE(std::string(r.what()).find("too short: 0 s of motion"), std::string::npos) << r.what();
  }
}

TEST(Estimation, RefusesAMotionAlongOneAxis) {
  const Truth t = truth();
  SyntheticOptions so;
  so.duration = 20;
  so.active << 0, 0, 1, 0, 0, 0;  // z only
  const Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  try {
    (void)estimate(rec, setup());
    FAIL() << "accepted";
  } catch (const Refusal& r) {
    EXPECT_NE(std::string(r.what()).find("not exciting"), std::string::npos) << r.what();
    std::printf("%s\n", r.what());
  }
}

TEST(Estimation, RefusesAShortRecording) {
  const Truth t = truth();
  SyntheticOptions so;
  so.duration = 6;
  const Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  try {
    (void)estimate(rec, setup());
    FAIL() << "accepted";
  } catch (const Refusal& r) {
    EXPECT_NE(std::string(r.what()).find("too short"), std::string::npos) << r.what();
  }
}

TEST(Estimation, UsesOnlyTheLongestHoldingOrMovingRun) {
  const Truth t = truth();
  SyntheticOptions so;
  so.duration = 20;
  Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  rec.state_names.push_back("disabled");
  for (std::size_t k = 0; k < 500; ++k) rec.state[k] = 1;
  const PreparedData d = prepare(rec, setup(), EstimateOptions{});
  EXPECT_EQ(d.rows.begin, 500u);
  EXPECT_EQ(d.rows.dropped, 500u);
  ASSERT_FALSE(d.notes.empty());
  EXPECT_NE(d.notes[0].find("longest run of holding/moving"), std::string::npos);
}

TEST(Estimation, RefusesSaturatedCurrents) {
  const Truth t = truth();
  SyntheticOptions so;
  so.duration = 20;
  Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  for (std::size_t k = 0; k < rec.size(); k += 10) rec.current[k](2) = 25.0;  // 10 % at the limit
  try {
    (void)estimate(rec, setup());
    FAIL() << "accepted";
  } catch (const Refusal& r) {
    EXPECT_NE(std::string(r.what()).find("saturated"), std::string::npos) << r.what();
  }
}

// The unconstrained solution is not physically consistent (a short, noisy excitation of a
// platform whose true Izz about the COM nearly equals Ixx + Iyy): the Ceres solution is, and it
// fits about as well.
TEST(Estimation, ConsistentSolutionWhereTheWlsOneIsNot) {
  Truth t = truth();
  // A flat platform: Izz = Ixx + Iyy at the limit of the triangle inequality.
  Machine m = sim::truth_machine(default_machine(), sim::PlantConfig{});
  m.platform.inertia = Vec3(0.05, 0.30, 0.35);
  DriveFriction fr;
  fr.coulomb = t.p.segment<kNumStruts>(t.layout.coulomb(0));
  fr.viscous = t.p.segment<kNumStruts>(t.layout.viscous(0));
  t.p = pack(t.layout, m, fr);
  SyntheticOptions so;
  so.duration = 12;
  so.seed = 11;
  so.current_noise = 0.01;
  EstimateOptions eo;
  eo.min_motion_time = 5;
  bool seen = false;
  for (std::uint64_t seed = 11; seed < 31 && !seen; ++seed) {
    so.seed = seed;
    const Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
    const Estimate e = estimate(rec, setup(), eo);
    if (e.unconstrained_consistent) continue;
    seen = true;
    std::printf("seed %llu: WLS inconsistent (%s)\n", static_cast<unsigned long long>(seed),
                e.unconstrained_why.c_str());
    std::string why;
    EXPECT_TRUE(physically_consistent(e.layout, e.p, default_machine().stroke_max, &why)) << why;
    for (int j = 0; j < kNumStruts; ++j) {
      std::printf("  drive %d: rms WLS %.4g N, consistent %.4g N\n", j + 1, e.rms_wls(j), e.rms_consistent(j));
      EXPECT_LT(e.rms_consistent(j), 1.02 * e.rms_wls(j));
    }
  }
  EXPECT_TRUE(seen) << "no seed gave an inconsistent WLS solution";
}

TEST(Estimation, FrictionOffsetLayout) {
  const Truth t = truth(ParameterOptions{.per_strut = false, .friction_offset = true});
  SyntheticOptions so;
  so.duration = 20;
  so.seed = 7;
  const Recording rec = synthetic_recording(t.model, t.layout, t.p, so);
  EstimateOptions eo;
  eo.parameters.friction_offset = true;
  const Estimate e = estimate(rec, setup(), eo);
  for (int j = 0; j < kNumStruts; ++j) EXPECT_NEAR(e.p(e.layout.offset(j)), t.p(t.layout.offset(j)), 0.05) << j;
}

}  // namespace
}  // namespace pkmd::ident

namespace pkmd::ident {
namespace {

// Found by attacking it: recordings whose currents no machine explains (all zero, their signs
// flipped, two drives swapped, one drive's current dead) each gave an identified.yaml with exit
// 0 that then tracked 5-14 times worse. Each is refused, naming what to check.
TEST(Estimation, RefusesForcesNoMachineExplains) {
  const Truth t = truth();
  SyntheticOptions so;
  so.duration = 20;
  const Recording good = synthetic_recording(t.model, t.layout, t.p, so);
  const auto refused = [&](const char* what, const std::function<void(Recording&)>& spoil, const char* expect) {
    Recording rec = good;
    spoil(rec);
    try {
      (void)estimate(rec, setup());
      ADD_FAILURE() << what << ": accepted";
    } catch (const Refusal& r) {
      EXPECT_NE(std::string(r.what()).find(expect), std::string::npos) << what << ": " << r.what();
    }
  };
  refused(
      "all currents zero",
      [](Recording& r) {
        for (auto& i : r.current) i.setZero();
      },
      "no machine has");
  refused(
      "signs flipped",
      [](Recording& r) {
        for (auto& i : r.current) i = -i;
      },
      "no machine has");
  refused(
      "drive 3 dead",
      [](Recording& r) {
        for (auto& i : r.current) i(2) = 0;
      },
      "drive 3");
  refused(
      "drives 1 and 2 swapped",
      [](Recording& r) {
        for (auto& i : r.current) std::swap(i(0), i(1));
      },
      "drive");
  // The clean recording itself is accepted (the refusals are not a blanket).
  EXPECT_NO_THROW((void)estimate(good, setup()));
}

}  // namespace
}  // namespace pkmd::ident
