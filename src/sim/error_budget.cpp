#include "pkmd/sim/error_budget.hpp"

#include <algorithm>

namespace pkmd::sim {

namespace {
// Every mode designed for another crossover with its own integral ratio, or, ratios null,
// with the config's ratio where the mode has integral action now and none where it has not.
void redesign(const ControllerConfig& config, double bandwidth_hz, const double* ratios, ControllerGains& g,
              bool discrete_filter = true) {
  LoopDesign d = config.design;
  d.bandwidth_hz = bandwidth_hz;
  d.discrete_filter = discrete_filter;
  for (const ControlModeRow& row : kControlModes) {
    PidGains* slot = g.of(row.mode);
    if (slot == nullptr) continue;  // never for a row of the table
    const auto i = static_cast<std::size_t>(row.mode);
    const double ratio = ratios != nullptr ? ratios[i] : (slot->ki > 0 ? config.integral_ratio_of(row.mode) : 0.0);
    *slot = design_gains(d, ratio);
  }
}

BudgetFigures figures(const SimResult& r) { return {r.rms_error.sum(), r.max_error.maxCoeff(), !r.faults.empty()}; }
}  // namespace

SimOptions previous_controller(const SimOptions& current, const ControllerConfig& config) {
  SimOptions o = current;
  ControllerGains& g = o.gains;
  const double ratios[] = {config.integral_ratio_of(ControlMode::pid), 0.0, 0.0};
  static_assert(static_cast<int>(ControlMode::pid) == 0 && static_cast<int>(ControlMode::feedforward) == 1 &&
                static_cast<int>(ControlMode::decoupled) == 2);
  redesign(config, 40.0, ratios, g, false);
  g.velocity_estimate = VelocityEstimate::measured;
  g.feedforward_lead = 0.0;
  g.friction_velocity = 2e-3;
  return o;
}

void apply_budget_effect(BudgetEffect e, const ControllerConfig& config, Machine& nominal, SimOptions& o) {
  switch (e) {
    case BudgetEffect::none: return;
    case BudgetEffect::parameter_error:
      o.plant.payload.mass = 0.0;
      o.plant.payload.inertia.setZero();
      o.plant.mass_error = BodyMassErrors{0.0, 0.0, 0.0, 0.0};
      o.plant.coulomb_scale.fill(1.0);
      o.plant.viscous_scale.fill(1.0);
      o.plant.force_constant_scale.fill(1.0);
      o.plant.current_limit_scale.fill(1.0);
      return;
    case BudgetEffect::friction:
      nominal.drives.friction.coulomb = 0.0;
      nominal.drives.friction.viscous = 0.0;
      o.gains.friction_coulomb = 0.0;
      o.gains.friction_viscous = 0.0;
      return;
    case BudgetEffect::command_delay:
      o.command_at_sample = true;
      o.gains.feedforward_lead = std::max(0.0, o.gains.feedforward_lead - 1.0);  // the hold's half period remains
      return;
    case BudgetEffect::velocity_estimation: o.exact_velocity = true; return;
    case BudgetEffect::encoder_quantisation:
      nominal.drives.encoder_resolution = 1e-9;
      o.plant.encoder_resolution.reset();  // the plant's encoder is the machine's
      return;
    case BudgetEffect::plant_integration: o.plant.substeps = std::min(1000, 8 * o.plant.substeps); return;
    case BudgetEffect::crossover_40hz: redesign(config, 40.0, nullptr, o.gains); return;
    case BudgetEffect::all:
      for (BudgetEffect x :
           {BudgetEffect::parameter_error, BudgetEffect::friction, BudgetEffect::command_delay,
            BudgetEffect::velocity_estimation, BudgetEffect::encoder_quantisation, BudgetEffect::plant_integration})
        apply_budget_effect(x, config, nominal, o);
      return;
  }
}

std::vector<BudgetLine> error_budget(const Machine& nominal, const SimOptions& options, const ControllerConfig& config,
                                     std::string& why) {
  std::vector<BudgetLine> lines;
  const SimOptions previous = previous_controller(options, config);
  for (const BudgetEffectRow& row : kBudgetEffects) {
    BudgetLine line;
    line.effect = row.effect;
    for (int which = 0; which < 2; ++which) {
      if (which == 1 && row.effect == BudgetEffect::crossover_40hz && !lines.empty()) {
        line.previous = lines.front().previous;  // its own design already: the row is "none"
        continue;
      }
      Machine m = nominal;
      SimOptions o = which == 0 ? options : previous;
      o.record = false;
      apply_budget_effect(row.effect, config, m, o);
      const SimResult r = run_benchmark(m, o);
      if (!r.setup_error.empty()) {
        why = std::string(row.name) + ": " + r.setup_error;
        return {};
      }
      (which == 0 ? line.current : line.previous) = figures(r);
    }
    lines.push_back(line);
  }
  return lines;
}

}  // namespace pkmd::sim
