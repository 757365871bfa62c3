// SPDX-License-Identifier: Apache-2.0
#include "pkmd/sim/error_budget.hpp"

#include <algorithm>
#include <string>

namespace pkmd::sim {

namespace {
// Every mode designed for another crossover with its own integral ratio, or, ratios null,
// with the config's ratio where the mode has integral action now and none where it has not.
void redesign(const ControllerConfig& config, double bandwidth_hz, const double* ratios, ControllerGains& g,
              bool discrete_filter = true, double phase_margin_deg = 0.0) {
  LoopDesign d = config.design;
  d.bandwidth_hz = bandwidth_hz;
  d.discrete_filter = discrete_filter;
  if (phase_margin_deg > 0) d.phase_margin_deg = phase_margin_deg;
  for (const ControlModeRow& row : kControlModes) {
    PidGains* slot = g.of(row.mode);
    if (slot == nullptr) continue;  // never for a row of the table
    const auto i = static_cast<std::size_t>(row.mode);
    const double ratio = ratios != nullptr ? ratios[i] : (slot->ki > 0 ? config.integral_ratio_of(row.mode) : 0.0);
    *slot = design_gains(d, ratio);
  }
}

// The previous controller's crossover: 40 Hz where this one's is 60 (the default at 2 kHz),
// scaled with the config's crossover so that its design exists at any rate.
double previous_crossover_hz(const ControllerConfig& config) { return config.design.bandwidth_hz * (40.0 / 60.0); }

// Empty when every mode's gains are a controller's (kp > 0); else why not.
std::string infeasible(const ControllerGains& g) {
  for (const ControlModeRow& row : kControlModes) {
    const PidGains* p = g.of(row.mode);
    if (p != nullptr && !(p->kp > 0 && p->kd >= 0 && p->ki >= 0))
      return std::string("its design rule has no gains for mode ") + row.name + " at this rate";
  }
  return {};
}

BudgetFigures figures(const SimResult& r) {
  BudgetFigures f{r.rms_error.sum(), r.max_error.maxCoeff(), !r.faults.empty(), r.setup_error};
  if (!f.unavailable.empty()) f.rms_sum = f.max = 0;
  return f;
}
}  // namespace

SimOptions previous_controller(const SimOptions& current, const ControllerConfig& config) {
  SimOptions o = current;
  ControllerGains& g = o.gains;
  const double ratios[] = {config.integral_ratio_of(ControlMode::pid), 0.0, 0.0};
  static_assert(static_cast<int>(ControlMode::pid) == 0 && static_cast<int>(ControlMode::feedforward) == 1 &&
                static_cast<int>(ControlMode::decoupled) == 2);
  redesign(config, previous_crossover_hz(config), ratios, g, false);
  g.velocity_estimate = VelocityEstimate::measured;
  g.feedforward_lead = 0.0;
  g.friction_velocity = 2e-3;
  g.integral_acceleration_limit = g.pid.ki * 2e-4;  // its bound was 2e-4 m s of int e
  return o;
}

void apply_budget_effect(BudgetEffect e, const ControllerConfig& config, Machine& nominal, SimOptions& o,
                         bool previous) {
  switch (e) {
    case BudgetEffect::none: return;
    case BudgetEffect::parameter_error:
      // The truth is the model: no payload, the nominal masses, drives and gravity, and the
      // controller's friction estimate the plant's friction (its sticking stays: a structure
      // the estimate cannot have, the friction row's).
      o.plant.payload.mass = 0.0;
      o.plant.payload.inertia.setZero();
      o.plant.mass_error = BodyMassErrors{0.0, 0.0, 0.0, 0.0};
      o.plant.coulomb_scale.fill(1.0);
      o.plant.viscous_scale.fill(1.0);
      o.plant.force_constant_scale.fill(1.0);
      o.plant.current_limit_scale.fill(1.0);
      o.plant.gravity.reset();
      o.plant.encoder_resolution.reset();
      o.plant.static_friction_ratio = 1.0;
      o.plant_nominal.reset();  // the plant is built from the controller's model itself
      o.gains.friction_coulomb.fill(nominal.drives.friction.coulomb);
      o.gains.friction_viscous.fill(nominal.drives.friction.viscous);
      return;
    case BudgetEffect::friction:
      for (Machine* m : {&nominal, o.plant_nominal ? &*o.plant_nominal : nullptr}) {
        if (m == nullptr) continue;
        m->drives.friction.coulomb = 0.0;
        m->drives.friction.viscous = 0.0;
      }
      o.gains.friction_coulomb.fill(0.0);
      o.gains.friction_viscous.fill(0.0);
      return;
    case BudgetEffect::command_delay:
      o.command_at_sample = true;
      o.gains.feedforward_lead = std::max(0.0, o.gains.feedforward_lead - 1.0);  // the hold's half period remains
      return;
    case BudgetEffect::velocity_estimation: o.exact_velocity = true; return;
    case BudgetEffect::encoder_quantisation:
      nominal.drives.encoder_resolution = 1e-9;
      if (o.plant_nominal) o.plant_nominal->drives.encoder_resolution = 1e-9;
      o.plant.encoder_resolution.reset();  // the plant's encoder is the machine's
      return;
    case BudgetEffect::plant_integration: o.plant.substeps = std::min(1000, 8 * o.plant.substeps); return;
    case BudgetEffect::crossover_40hz:
      if (!previous) redesign(config, previous_crossover_hz(config), nullptr, o.gains);
      return;
    case BudgetEffect::phase_margin_60deg:
      redesign(config, previous ? previous_crossover_hz(config) : config.design.bandwidth_hz, nullptr, o.gains,
               !previous, 60.0);
      return;
    case BudgetEffect::all:
      for (BudgetEffect x :
           {BudgetEffect::parameter_error, BudgetEffect::friction, BudgetEffect::command_delay,
            BudgetEffect::velocity_estimation, BudgetEffect::encoder_quantisation, BudgetEffect::plant_integration})
        apply_budget_effect(x, config, nominal, o, previous);
      return;
  }
}

std::vector<BudgetLine> error_budget(const Machine& nominal, const SimOptions& options, const ControllerConfig& config,
                                     std::string& why) {
  std::vector<BudgetLine> lines;
  const SimOptions previous = previous_controller(options, config);
  const std::string previous_missing = infeasible(previous.gains);
  for (const BudgetEffectRow& row : kBudgetEffects) {
    BudgetLine line;
    line.effect = row.effect;
    for (int which = 0; which < 2; ++which) {
      BudgetFigures& f = which == 0 ? line.current : line.previous;
      if (which == 1 && !previous_missing.empty()) {
        f.unavailable = previous_missing;
        continue;
      }
      Machine m = nominal;
      SimOptions o = which == 0 ? options : previous;
      o.record = false;
      apply_budget_effect(row.effect, config, m, o, which == 1);
      if (const std::string bad = infeasible(o.gains); !bad.empty()) {
        f.unavailable = bad;
        continue;
      }
      f = figures(run_benchmark(m, o));  // a row that cannot run says why, the others stand
    }
    lines.push_back(line);
  }
  if (!lines.front().current.unavailable.empty()) {
    why = "the loop as configured cannot run: " + lines.front().current.unavailable;
    return {};
  }
  return lines;
}

}  // namespace pkmd::sim
