// SPDX-License-Identifier: Apache-2.0
#pragma once
// The closed loop in simulated time: the very controller the RT loop runs, stepped cycle by
// cycle against the plant with synchronous-drive timing (a command computed from the counts
// latched at SYNC k acts from SYNC k+1). Deterministic and as fast as it computes: the
// fixture of the closed-loop tests and the engine of pkm-sim.
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/control/controller.hpp"
#include "pkmd/sim/plant.hpp"

namespace pkmd::sim {

struct SimOptions {
  ControlMode mode = ControlMode::decoupled;
  ControllerGains gains;
  ControllerLimits limits;
  PlantConfig plant;  // the truth's deviations from plant_nominal (or, empty, from the controller's model)
  // The machine the plant's truth is built from: truth_machine(*plant_nominal, plant), whatever
  // the controller's model (run_*'s `nominal`) is, e.g. identified parameters or the exact
  // truth. Empty: `nominal` itself (the plant errs from the controller by `plant` only).
  std::optional<Machine> plant_nominal;
  BenchmarkCircleConfig circle;
  PtpLimits approach;
  double rate_hz = 2000.0;    // control rate [Hz]
  double hold_time = 0.25;    // holding home under control before the motion, not counted [s]
  double settle_time = 0.05;  // at rest after the motion [s]
  bool record = false;        // keep a per-cycle trace (for CSV and plots)
  // Per-cycle recording in pkmd's recorder layout (recording_format.hpp), the hold before the
  // motion included: rows without the header, each ending in '\n', handed over in chunks of
  // about 64 KiB (the caller writes them). Empty: none.
  std::function<void(std::string_view rows)> recording;
  // Fault injection for tests: block the platform from this time on [s] (< 0: never).
  double block_at = -1.0;
  // The error budget's switches (error_budget.hpp); off, the loop is the machine's.
  // A command acts from the instant of the counts it was computed from, not from the next
  // SYNC: no command delay (the zero-order hold over the period stays).
  bool command_at_sample = false;
  // The controller's law takes the plant's true strut velocities instead of its estimate.
  bool exact_velocity = false;
};

struct SimTracePoint {
  double t;           // [s]
  StrutVec q_d;       // desired strut lengths [m]
  StrutVec error;     // q_d - q (truth) [m]
  StrutVec current;   // commanded current [A]
  StrutVec inertia;   // effective inertia diag M_q at the measured pose [kg]
  double path_speed;  // |v_E| desired [m/s]
};

struct SimResult {
  ControlMode mode = ControlMode::decoupled;
  StrutVec rms_error = StrutVec::Zero();                                    // over the whole run [m]
  StrutVec max_error = StrutVec::Zero();                                    // [m]
  StrutVec max_current = StrutVec::Zero();                                  // |commanded| [A]
  StrutVec inertia_min = StrutVec::Zero(), inertia_max = StrutVec::Zero();  // seen [kg]
  ControllerStatus status = ControllerStatus::ok;                           // first fault, or ok
  int fault_drive = -1;
  double fault_time = -1;            // [s]
  std::vector<std::string> faults;   // human-readable, empty when fault-free
  int cycles = 0;                    // of the motion and the settling (the error statistics')
  int hold_cycles = 0;               // holding home before the motion (recorded, not counted)
  int saturated_cycles = 0;          // cycles with any current clipped
  double duration = 0;               // simulated [s]
  std::vector<SimTracePoint> trace;  // when SimOptions::record
  std::string setup_error;           // non-empty: the run could not start (why)
};

// Runs hold + approach (from home) + benchmark circle + settle. `nominal` is the controller's model.
SimResult run_benchmark(const Machine& nominal, const SimOptions& options);

// Runs hold at home + `motion` + settle. The plant starts at nominal.home_pose, so the motion
// must start there (pkm-sim checks a trajectory file's first pose); it is not checked here.
SimResult run_trajectory(const Machine& nominal, const Trajectory& motion, const SimOptions& options);

// The controller given the plant's exact parameters: returns its machine, the plant's truth
// truth_machine(plant nominal, o.plant) with the plant nominal's stroke limits (the truth's are
// its end stops; the controller's supervision keeps the config's), and sets o.gains' friction
// estimate to the plant's per-drive truth (truth_drives) and o.plant_nominal, so that the plant
// stays the same. `nominal`: the plant nominal when o.plant_nominal is empty.
Machine exact_controller(const Machine& nominal, SimOptions& o);

}  // namespace pkmd::sim
