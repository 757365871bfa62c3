// SPDX-License-Identifier: Apache-2.0
#include "pkmd/sim/closed_loop.hpp"

#include <algorithm>
#include <cmath>

#include "pkmd/control/recording_format.hpp"

namespace pkmd::sim {

namespace {

// The recording's rows, handed to SimOptions::recording in chunks (one call per ~150 cycles,
// as pkmd's recorder writes).
class RecordingBuffer {
 public:
  explicit RecordingBuffer(const SimOptions& o) : sink_(o.recording), mode_(to_string(o.mode)) {
    if (sink_) buf_.reserve(kChunk + 1024);
  }
  ~RecordingBuffer() { flush(); }
  RecordingBuffer(const RecordingBuffer&) = delete;
  RecordingBuffer& operator=(const RecordingBuffer&) = delete;

  // One cycle: t [s] of machine time, q_d [m], the controller's output of that cycle.
  void row(double t, bool moving, const StrutVec& q_d, const ControllerOutput& out, std::uint64_t cycle) {
    if (!sink_) return;
    recording::append_row(buf_, t, moving ? "moving" : "holding", mode_, six(q_d), six(out.q), six(out.error),
                          six(out.current), kAllFresh, cycle);
    buf_ += '\n';
    if (buf_.size() >= kChunk) flush();
  }
  void flush() {
    if (sink_ && !buf_.empty()) sink_(buf_);
    buf_.clear();
  }

 private:
  static constexpr std::size_t kChunk = 64 * 1024;  // [bytes]
  static recording::Six six(const StrutVec& v) {
    recording::Six a;
    for (int j = 0; j < kNumStruts; ++j) a[static_cast<std::size_t>(j)] = v(j);
    return a;
  }
  const std::function<void(std::string_view)>& sink_;
  const char* mode_;
  std::string buf_;
};

}  // namespace

SimResult run_trajectory(const Machine& nominal, const Trajectory& traj, const SimOptions& opt) {
  SimResult res;
  res.mode = opt.mode;
  const Model model = make_model(nominal);
  const double T = 1.0 / opt.rate_hz;

  // The physical machine: the plant nominal's truth, not the controller's model's (they differ
  // by identified or exact parameters). It starts where the controller believes home is.
  Plant plant(opt.plant_nominal ? *opt.plant_nominal : nominal, opt.plant, nominal.home_pose);
  if (plant.status() != PlantStatus::ok) {
    res.setup_error = std::string("plant configuration refused: ") + to_string(plant.status());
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
  RecordingBuffer rec(opt);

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
    rec.row(i * T, false, hold.q, out, static_cast<std::uint64_t>(i));
    plant.set_pending_currents(out.current);
    if (opt.command_at_sample) plant.latch_and_apply();
    if (plant.advance(T) != PlantStatus::ok) {
      res.setup_error = "the plant stopped while holding home before the motion";
      return res;
    }
  }
  res.hold_cycles = n_hold;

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
    const auto cycle = static_cast<std::uint64_t>(n_hold + k);
    rec.row(static_cast<double>(cycle) * T, t <= traj.duration(), d.q, out, cycle);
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

SimResult run_benchmark(const Machine& nominal, const SimOptions& opt) {
  const Model model = make_model(nominal);
  auto motion = make_benchmark_motion(model, nominal.home_pose, opt.circle, opt.approach);
  if (!motion) {
    SimResult res;
    res.mode = opt.mode;
    res.setup_error = "benchmark motion refused: " + motion.error();
    return res;
  }
  return run_trajectory(nominal, *motion, opt);
}

Machine exact_controller(const Machine& nominal, SimOptions& o) {
  const Machine plant_nominal = o.plant_nominal ? *o.plant_nominal : nominal;
  Machine m = truth_machine(plant_nominal, o.plant);
  m.stroke_min = plant_nominal.stroke_min;
  m.stroke_max = plant_nominal.stroke_max;
  const DriveTruth d = truth_drives(plant_nominal, o.plant);
  for (int j = 0; j < kNumStruts; ++j) {
    o.gains.friction_coulomb[static_cast<std::size_t>(j)] = d.coulomb(j);
    o.gains.friction_viscous[static_cast<std::size_t>(j)] = d.viscous(j);
  }
  o.plant_nominal = plant_nominal;
  return m;
}

}  // namespace pkmd::sim
