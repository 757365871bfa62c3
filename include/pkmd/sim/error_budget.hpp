// SPDX-License-Identifier: Apache-2.0
#pragma once
// The error budget of a mode on the benchmark (docs/tracking.md): the closed loop run as
// configured, then once with each effect switched off in the plant or the controller, so
// that each effect's share of the RMS and the largest error is measured rather than
// estimated. Run for this controller and for the previous one (the controller before the
// tracking-floor work), so that every figure has its baseline from the same run.
#include <array>
#include <string>
#include <vector>

#include "pkmd/control/controller_config.hpp"
#include "pkmd/sim/closed_loop.hpp"

namespace pkmd::sim {

enum class BudgetEffect {
  none = 0,              // the loop as configured: the row the others are read against
  parameter_error,       // the plant's errors (payload, masses, friction spread) set to zero
  friction,              // no friction in the plant and none in the controller's estimate
  command_delay,         // the command acts at its sample's instant (the ZOH's half period remains)
  velocity_estimation,   // the law takes the true strut velocities instead of the estimate
  encoder_quantisation,  // a 1 nm encoder instead of the configured one
  plant_integration,     // the plant integrated with 8x the substeps
  crossover_40hz,        // not an effect switched off: the design at the previous crossover (40 Hz
                         // at 2 kHz: two thirds of the config's)
                         // (for the previous controller, its own design: the row repeats "none")
  phase_margin_60deg,    // not an effect switched off: each controller's design with 60 deg of
                         // phase margin instead of the config's
  all                    // every effect above switched off at once: what the PD design leaves
};

struct BudgetEffectRow {
  BudgetEffect effect;
  const char* name;  // stable, for JSON and tests
  const char* what;  // what the row changes, for the table
};

inline constexpr std::array<BudgetEffectRow, 10> kBudgetEffects{{
    {BudgetEffect::none, "none", "nothing (as configured)"},
    {BudgetEffect::parameter_error, "parameter_error", "parameter error: exact masses, no payload, exact friction"},
    {BudgetEffect::friction, "friction", "friction: none in the plant, none estimated"},
    {BudgetEffect::command_delay, "command_delay", "command delay: current acts at its sample"},
    {BudgetEffect::velocity_estimation, "velocity_estimation", "velocity estimation: the true velocity"},
    {BudgetEffect::encoder_quantisation, "encoder_quantisation", "encoder quantisation: 1 nm encoder"},
    {BudgetEffect::plant_integration, "plant_integration", "plant integration: 8x the RK4 substeps"},
    {BudgetEffect::crossover_40hz, "crossover_40hz", "PD design: 40 Hz crossover instead"},
    {BudgetEffect::phase_margin_60deg, "phase_margin_60deg", "PD design: 60 deg phase margin instead"},
    {BudgetEffect::all, "all", "all of the effects above off at once"},
}};

// The controller before the tracking-floor work, for the same config: the error rate from
// the measured velocity, the computed force of the sample's instant, a 2 mm/s friction
// ramp, no integral action in the model modes, pid's integral bound at 2e-4 m s, every mode
// designed by that controller's rule (the velocity filter taken as continuous) for two
// thirds of the config's crossover (its 40 Hz of today's 60 at 2 kHz).
SimOptions previous_controller(const SimOptions& current, const ControllerConfig& config);

// Applies one row's change to the controller's machine (which the plant's truth derives
// from) and the loop's options. `config` gives the design for the design rows; `previous`
// says the options are previous_controller()'s (whose design rows use its own rule).
void apply_budget_effect(BudgetEffect e, const ControllerConfig& config, Machine& nominal, SimOptions& options,
                         bool previous = false);

struct BudgetFigures {
  double rms_sum = 0;  // RMS error summed over the drives [m]
  double max = 0;      // largest error of any drive [m]
  bool faulted = false;
  std::string unavailable;  // non-empty: the row could not run (why); the figures are 0
};
struct BudgetLine {
  BudgetEffect effect = BudgetEffect::none;
  BudgetFigures current;   // this controller (the config's)
  BudgetFigures previous;  // previous_controller()
};

// Every row of kBudgetEffects, in order, for the mode of `options`; a row that cannot run
// (its design has no gains at this rate, the loop does not start) says why in its figures.
// Empty with `why` set when the loop as configured cannot run.
std::vector<BudgetLine> error_budget(const Machine& nominal, const SimOptions& options, const ControllerConfig& config,
                                     std::string& why);

}  // namespace pkmd::sim
