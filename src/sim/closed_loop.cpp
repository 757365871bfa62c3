#include "pkmd/sim/closed_loop.hpp"

#include <algorithm>
#include <cmath>

namespace pkmd::sim {

SimResult run_benchmark(const Machine& nominal, const SimOptions& opt) {
  SimResult res;
  res.mode = opt.mode;
  const Model model = make_model(nominal);
  const double T = 1.0 / opt.rate_hz;

  auto motion = make_benchmark_motion(model, nominal.home_pose, opt.circle, opt.approach);
  if (!motion) {
    res.setup_error = "benchmark motion refused: " + motion.error();
    return res;
  }
  const Sequence& traj = *motion;

  Plant plant(nominal, opt.plant, nominal.home_pose);
  if (plant.status() != PlantStatus::ok) {
    res.setup_error = "plant configuration refused";
    return res;
  }
  // Start with the drives holding the machine, as after enabling and settling.
  plant.set_pending_currents(plant.holding_currents());
  plant.latch_and_apply();

  Controller ctrl(model, opt.mode, opt.gains, opt.limits, T);
  if (ctrl.reset(plant.latched_counts(), nominal.home_pose) != ControllerStatus::ok) {
    res.setup_error = "controller could not start: forward kinematics failed at home";
    return res;
  }

  // Enabled and holding before the motion, as the daemon is when a motion starts: the
  // controller holds home with its own model (the truth's payload and mass errors are the
  // PD's to carry) and the plant comes to rest where static friction leaves it.
  TrajectorySample hold;
  set_at_rest(model, nominal.home_pose, hold);
  const int n_hold = static_cast<int>(std::lround(std::max(0.0, opt.hold_time) / T));
  ControllerOutput out;
  for (int i = 0; i < n_hold; ++i) {
    if (i > 0) plant.latch_and_apply();
    const StrutVec exact_q_dot = plant.q_dot();
    if (ctrl.step(plant.latched_counts(), hold, out, 1.0, kAllFresh, opt.exact_velocity ? &exact_q_dot : nullptr) !=
        ControllerStatus::ok) {
      res.setup_error =
          std::string("the controller faulted while holding home before the motion: ") + to_string(ctrl.fault());
      return res;
    }
    plant.set_pending_currents(out.current);
    if (opt.command_at_sample) plant.latch_and_apply();
    if (plant.advance(T) != PlantStatus::ok) {
      res.setup_error = "the plant stopped while holding home before the motion";
      return res;
    }
  }

  const int n = static_cast<int>(std::ceil((traj.duration() + opt.settle_time) / T));
  if (opt.record) res.trace.reserve(static_cast<std::size_t>(n));
  TrajectorySample d;
  StrutVec sum_sq = StrutVec::Zero();
  res.inertia_min.setConstant(1e300);
  res.inertia_max.setConstant(0.0);
  int k = 0;
  for (; k < n; ++k) {
    const double t = k * T;
    if (opt.block_at >= 0 && t >= opt.block_at && !plant.blocked()) plant.block(true);
    // SYNC k: encoders latched, the command of cycle k-1 becomes active.
    if (k > 0 || n_hold > 0) plant.latch_and_apply();
    traj.sample(t, d);
    const StrutVec err_truth = d.q - plant.q();
    // The latched counts are those of this instant, so the true velocity is this instant's too.
    const StrutVec exact_q_dot = plant.q_dot();
    const ControllerStatus s =
        ctrl.step(plant.latched_counts(), d, out, 1.0, kAllFresh, opt.exact_velocity ? &exact_q_dot : nullptr);
    if (s != ControllerStatus::ok) {
      res.status = s;
      res.fault_drive = out.fault_drive;
      res.fault_time = t;
      res.faults.push_back(std::string(to_string(s)) +
                           (out.fault_drive >= 0 ? " on drive " + std::to_string(out.fault_drive + 1) : "") +
                           " at t = " + std::to_string(t) + " s");
      plant.set_pending_currents(StrutVec::Zero());
      break;
    }
    plant.set_pending_currents(out.current);
    if (opt.command_at_sample) plant.latch_and_apply();  // the same instant again: counts unchanged
    sum_sq += err_truth.cwiseAbs2();
    res.max_error = res.max_error.cwiseMax(err_truth.cwiseAbs());
    res.max_current = res.max_current.cwiseMax(out.current.cwiseAbs());
    res.inertia_min = res.inertia_min.cwiseMin(out.effective_inertia);
    res.inertia_max = res.inertia_max.cwiseMax(out.effective_inertia);
    if (out.saturated) ++res.saturated_cycles;
    if (opt.record)
      res.trace.push_back({t, d.q, err_truth, out.current, out.effective_inertia, d.twist.head<3>().norm()});
    const PlantStatus ps = plant.advance(T);
    if (ps != PlantStatus::ok) {
      res.status = ControllerStatus::stroke_limit;
      res.faults.push_back("plant stopped (end stop or fault) at t = " + std::to_string(t) + " s");
      ++k;
      break;
    }
  }
  res.cycles = k;
  res.duration = k * T;
  if (k > 0) res.rms_error = (sum_sq / k).cwiseSqrt();
  return res;
}

}  // namespace pkmd::sim
