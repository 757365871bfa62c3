// SPDX-License-Identifier: Apache-2.0
// The error budget's switches, each shown to remove the effect it names: from a loop in
// which that effect is the only one left (every other switch off), switching it off too
// takes the error down to what the PD leaves on an ideal machine; and the budget itself,
// row by row, on the project's config.
#include "pkmd/sim/error_budget.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <initializer_list>

#include "pkmd/control/gain_design.hpp"
#include "pkmd/sim/plant_config.hpp"
#include "pkmd/system/system_config.hpp"

using namespace pkmd;
using sim::BudgetEffect;

namespace {

const SystemConfig& config() {
  static const SystemConfig c = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  return c;
}

constexpr BudgetEffect kEffects[] = {BudgetEffect::parameter_error,      BudgetEffect::friction,
                                     BudgetEffect::command_delay,        BudgetEffect::velocity_estimation,
                                     BudgetEffect::encoder_quantisation, BudgetEffect::plant_integration};

struct Loop {
  Machine machine;
  sim::SimOptions options;
};

// The decoupled loop of this controller (or the previous one) with the given effects off.
Loop loop_with_off(std::initializer_list<BudgetEffect> off, bool previous = false) {
  Loop l{config().base.machine, closed_loop_options(config(), ControlMode::decoupled)};
  if (previous) l.options = sim::previous_controller(l.options, config().controller);
  for (BudgetEffect e : off) sim::apply_budget_effect(e, config().controller, l.machine, l.options, previous);
  return l;
}

// Every effect off except `keep`.
Loop loop_with_only(BudgetEffect keep, bool previous = false) {
  Loop l{config().base.machine, closed_loop_options(config(), ControlMode::decoupled)};
  if (previous) l.options = sim::previous_controller(l.options, config().controller);
  for (BudgetEffect e : kEffects)
    if (e != keep) sim::apply_budget_effect(e, config().controller, l.machine, l.options, previous);
  return l;
}

sim::BudgetFigures run(const Loop& l) {
  const sim::SimResult r = sim::run_benchmark(l.machine, l.options);
  EXPECT_TRUE(r.setup_error.empty()) << r.setup_error;
  EXPECT_TRUE(r.faults.empty()) << (r.faults.empty() ? "" : r.faults[0]);
  return {r.rms_error.sum(), r.max_error.maxCoeff(), !r.faults.empty(), r.setup_error};
}

void print(const char* what, const sim::BudgetFigures& f) {
  std::printf("%-48s RMS sum %8.3f um, max %8.3f um\n", what, f.rms_sum * 1e6, f.max * 1e6);
}

}  // namespace

// Everything off: an exactly modelled machine without friction, delay, estimation or
// quantisation error. What is left is the PD's response to nothing: below 0.1 um.
TEST(ErrorBudget, WithEveryEffectOffThePdLeavesNoError) {
  const sim::BudgetFigures f = run(loop_with_off({BudgetEffect::all}));
  print("all off", f);
  EXPECT_LT(f.rms_sum, 0.1e-6);
  EXPECT_LT(f.max, 0.1e-6);
}

// Parameter error: the switch makes the plant's truth the controller's model (bodies and
// drives), and with only the parameter error left the error it causes disappears with it.
TEST(ErrorBudget, ParameterErrorOffMakesThePlantTheModel) {
  Loop l = loop_with_off({BudgetEffect::parameter_error});
  const Machine truth = sim::truth_machine(l.machine, l.options.plant);
  EXPECT_EQ(truth.platform.mass, l.machine.platform.mass);
  EXPECT_EQ(truth.platform.com, l.machine.platform.com);
  EXPECT_EQ(truth.platform.inertia, l.machine.platform.inertia);
  EXPECT_EQ(truth.ring.mass, l.machine.ring.mass);
  EXPECT_EQ(truth.stator.mass, l.machine.stator.mass);
  EXPECT_EQ(truth.slider.mass, l.machine.slider.mass);
  const sim::DriveTruth d = sim::truth_drives(l.machine, l.options.plant);
  EXPECT_TRUE((d.coulomb.array() == l.machine.drives.friction.coulomb).all());
  EXPECT_TRUE((d.viscous.array() == l.machine.drives.friction.viscous).all());
  const sim::BudgetFigures only = run(loop_with_only(BudgetEffect::parameter_error));
  const sim::BudgetFigures none = run(loop_with_off({BudgetEffect::all}));
  print("only parameter error", only);
  EXPECT_GT(only.rms_sum, 10e-6);  // the default errors: tens of um
  EXPECT_LT(none.rms_sum, 0.01 * only.rms_sum);
}

// Friction: none in the plant's truth and none estimated; alone, the friction's error (the
// plant's sticking at reversals and at rest, which the estimate cannot model) goes with it.
TEST(ErrorBudget, FrictionOffRemovesItFromPlantAndEstimate) {
  Loop l = loop_with_off({BudgetEffect::friction});
  const sim::DriveTruth d = sim::truth_drives(l.machine, l.options.plant);
  EXPECT_TRUE(d.coulomb.isZero(0.0) && d.viscous.isZero(0.0) && d.breakaway.isZero(0.0));
  EXPECT_EQ(l.options.gains.friction_coulomb, (std::array<double, kNumStruts>{}));
  EXPECT_EQ(l.options.gains.friction_viscous, (std::array<double, kNumStruts>{}));
  const sim::BudgetFigures only = run(loop_with_only(BudgetEffect::friction));
  print("only friction", only);
  EXPECT_GT(only.max, 0.5e-6);
  EXPECT_LT(run(loop_with_off({BudgetEffect::all})).max, 0.2 * only.max);
}

// Command delay, shown on the previous controller (no feedforward lead), where the computed
// force acting 1.5 periods late is the only effect left: the error is proportional to that
// lateness, so with the command at its sample (0.5 periods: the hold) it falls to a third.
TEST(ErrorBudget, CommandDelayOffLeavesTheHoldsHalfPeriod) {
  const sim::BudgetFigures late = run(loop_with_only(BudgetEffect::command_delay, true));
  Loop l = loop_with_off({BudgetEffect::all}, true);
  const sim::BudgetFigures at_sample = run(l);
  EXPECT_TRUE(l.options.command_at_sample);
  print("previous controller, only the command delay", late);
  print("previous controller, command at its sample", at_sample);
  EXPECT_GT(late.max, 1e-6);
  EXPECT_NEAR(at_sample.max / late.max, 1.0 / 3.0, 0.08);
  EXPECT_NEAR(at_sample.rms_sum / late.rms_sum, 1.0 / 3.0, 0.08);
}

// Velocity estimation, shown on the previous controller, whose measured error rate carries
// the estimate's lag (kd x 0.38 ms x q''): with the true velocity the lag's error is gone.
TEST(ErrorBudget, VelocityEstimationOffRemovesTheLagsError) {
  const sim::BudgetFigures lag = run(loop_with_only(BudgetEffect::velocity_estimation, true));
  const sim::BudgetFigures exact = run(loop_with_off({BudgetEffect::all}, true));
  print("previous controller, only velocity estimation", lag);
  EXPECT_GT(lag.max, 10e-6);
  EXPECT_LT(exact.max, 0.2 * lag.max);
  // This controller's matched estimate has no lag term to remove.
  const sim::BudgetFigures matched = run(loop_with_only(BudgetEffect::velocity_estimation));
  print("this controller, only velocity estimation", matched);
  EXPECT_LT(matched.max, 0.1 * lag.max);
}

// Encoder quantisation: the controller and the plant's encoder both at 1 nm; alone, the
// 1 um encoder's error (a count's worth) disappears with it.
TEST(ErrorBudget, EncoderQuantisationOffIsAFineEncoderOnBothSides) {
  Loop l = loop_with_off({BudgetEffect::encoder_quantisation});
  EXPECT_EQ(l.machine.drives.encoder_resolution, 1e-9);
  EXPECT_EQ(sim::truth_drives(l.machine, l.options.plant).encoder_resolution, 1e-9);
  const sim::BudgetFigures counts = run(loop_with_only(BudgetEffect::encoder_quantisation));
  print("only encoder quantisation (1 um)", counts);
  EXPECT_GT(counts.max, 0.2e-6);
  EXPECT_LT(counts.max, 2e-6);  // about a count
  EXPECT_LT(run(loop_with_off({BudgetEffect::all})).max, 0.2 * counts.max);
}

// Plant integration: 8x the substeps changes the figures by less than 1 %: the plant's RK4
// is converged and no part of the budget is an integration artefact.
TEST(ErrorBudget, PlantIntegrationIsConverged) {
  const Loop l = loop_with_off({BudgetEffect::plant_integration});
  EXPECT_EQ(l.options.plant.substeps, 8 * config().plant.substeps);
  const sim::BudgetFigures fine = run(l), base = run(loop_with_off({}));
  EXPECT_NEAR(fine.rms_sum, base.rms_sum, 0.01 * base.rms_sum);
  EXPECT_NEAR(fine.max, base.max, 0.01 * base.max);
}

// The budget on the project's config: one line per row, in order; the first is the loop as
// configured; the targets of the tracking work hold with margin.
TEST(ErrorBudget, TheBudgetOfTheDecoupledModeMeetsTheTargets) {
  std::string why;
  const auto lines = sim::error_budget(config().base.machine, closed_loop_options(config(), ControlMode::decoupled),
                                       config().controller, why);
  ASSERT_EQ(lines.size(), sim::kBudgetEffects.size()) << why;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    EXPECT_EQ(lines[i].effect, sim::kBudgetEffects[i].effect);
    EXPECT_FALSE(lines[i].current.faulted || lines[i].previous.faulted) << sim::kBudgetEffects[i].name;
    std::printf("%-22s this %7.1f %6.1f um | previous %7.1f %6.1f um\n", sim::kBudgetEffects[i].name,
                lines[i].current.rms_sum * 1e6, lines[i].current.max * 1e6, lines[i].previous.rms_sum * 1e6,
                lines[i].previous.max * 1e6);
  }
  const auto row = [&](BudgetEffect e) { return lines[static_cast<std::size_t>(e)]; };
  // The previous controller reproduces the figures it had (246.5 um RMS summed, 76 um max).
  EXPECT_NEAR(row(BudgetEffect::none).previous.rms_sum, 246.5e-6, 1e-6);
  EXPECT_NEAR(row(BudgetEffect::none).previous.max, 76.0e-6, 1e-6);
  // With the plant's exact parameters: RMS summed <= 20 um, max <= 10 um (measured 1.0, 2.0).
  EXPECT_LT(row(BudgetEffect::parameter_error).current.rms_sum, 5e-6);
  EXPECT_LT(row(BudgetEffect::parameter_error).current.max, 5e-6);
  // With the default plant errors: no worse than the previous controller (measured 18.4 vs
  // 246.5 RMS, 24.0 vs 76.0 max).
  EXPECT_LT(row(BudgetEffect::none).current.rms_sum, 0.2 * row(BudgetEffect::none).previous.rms_sum);
  EXPECT_LT(row(BudgetEffect::none).current.max, 0.5 * row(BudgetEffect::none).previous.max);
}

// The budget at another rate (the qemu test's 250 Hz, an 8 Hz design): every row of both
// controllers runs; the previous controller is designed for two thirds of the crossover, as
// its 40 Hz of 60 (before, its fixed 40 Hz had no gains at 250 Hz: kp -120186, and the
// budget stopped at the first row that ran them).
TEST(ErrorBudget, TheBudgetRunsAtAnyRate) {
  ControllerConfig cc = config().controller;
  cc.design.period = 1.0 / 250.0;
  cc.design.bandwidth_hz = 8.0;
  cc.design.velocity_filter_hz = 62.5;
  sim::SimOptions o = closed_loop_options(config(), ControlMode::decoupled);
  o.rate_hz = 250.0;
  o.gains.velocity_filter_hz = 62.5;
  for (const ControlModeRow& row : kControlModes)
    if (PidGains* g = o.gains.of(row.mode)) *g = design_gains(cc.design, cc.integral_ratio_of(row.mode));
  o.limits.following_error = 0.010;
  o.limits.encoder_jump = 0.02;
  o.limits.strut_velocity = 2.5;
  o.plant.substeps = 1;
  std::string why;
  const auto lines = sim::error_budget(config().base.machine, o, cc, why);
  ASSERT_EQ(lines.size(), sim::kBudgetEffects.size()) << why;
  for (const sim::BudgetLine& l : lines) {
    const char* name = sim::kBudgetEffects[static_cast<std::size_t>(l.effect)].name;
    EXPECT_EQ(l.current.unavailable, "") << name;
    EXPECT_EQ(l.previous.unavailable, "") << name;
    EXPECT_GT(l.current.max, 0.0) << name;
    EXPECT_FALSE(l.current.faulted) << name;
    std::printf("%-22s this %8.1f %7.1f um | previous %8.1f %7.1f um%s\n", name, l.current.rms_sum * 1e6,
                l.current.max * 1e6, l.previous.rms_sum * 1e6, l.previous.max * 1e6,
                l.previous.faulted ? " (previous faulted)" : "");
  }
  // The 8 Hz loop: millimetres, this controller still the better one.
  EXPECT_LT(lines.front().current.rms_sum, lines.front().previous.rms_sum);
}
