// SPDX-License-Identifier: Apache-2.0
#pragma once
// The per-cycle controller the RT loop calls (paper Fig. 1): encoder counts and the desired
// sample in, drive currents out. No allocation, no exception, no logging, bounded time;
// every failure is a ControllerStatus value and latches until reset().
//
// Per cycle: counts -> q (absolute scale) -> checks (jump, stroke) -> filtered velocity ->
// FK, warm-started from the last cycle's pose -> mode law -> force / k_F, saturated.
//   pid:          f = m_nom (kp e + ki int e + kd e')
//   feedforward:  f = f_ff + m_nom (kp e + ki int e + kd e')
//   decoupled:    f = f_ff + M_q(lambda_measured) (kp e + ki int e + kd e')
// with e = q_d - q; e' estimated as ControllerGains::velocity_estimate says (pid: measured);
// f_ff = J_q(lambda_d)^-T Q(lambda_d, theta_dot_d, theta_ddot_d), extrapolated by
// feedforward_lead periods to when its current acts, plus the friction estimate at q_dot_d
// of that instant. docs/tracking.md derives each term from the error budget.
#include <Eigen/Cholesky>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "pkmd/control/gains.hpp"
#include "pkmd/control/trajectory.hpp"
#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/kinematics/forward_kinematics.hpp"
#include "pkmd/model/model.hpp"

#include "pkmd/common/enum_table.hpp"

namespace pkmd {

enum class ControllerStatus {
  ok = 0,
  not_initialised,  // step() before reset()
  following_error,  // |q_d - q| above the limit
  stroke_limit,     // measured strut length outside the stroke
  velocity_limit,   // measured strut speed above the limit
  encoder_jump,     // measured length moved more in one cycle than physically possible
  encoder_invalid,  // non-finite measurement
  fk_failed,        // forward kinematics did not converge or the pose is singular
  desired_invalid,  // the desired pose is unreachable or singular, or the desired motion is
                    // not finite (a trajectory bug)
  mode_invalid      // the mode or the velocity estimate is a value outside its enum (corrupted
                    // memory): no law runs
};

// Each status's stable wire code (what the control socket reports for a controller fault;
// pkmctl and scripts match it) and its text. The statuses that name no particular check share
// kControllerCode, the code of the controller cause itself (core/faults.hpp).
inline constexpr const char* kControllerCode = "controller";
struct ControllerStatusRow {
  ControllerStatus status;
  const char* code;
  const char* text;
};
// One row per enumerator, in enum order (checked below). Codes and texts are an interface:
// docs/faults.md lists the codes, process tests and scripts match them.
inline constexpr std::array<ControllerStatusRow, 10> kControllerStatuses{{
    {ControllerStatus::ok, kControllerCode, "ok"},
    {ControllerStatus::not_initialised, kControllerCode, "controller not initialised"},
    {ControllerStatus::following_error, "following_error", "following error exceeded"},
    {ControllerStatus::stroke_limit, "stroke_limit", "strut outside its stroke"},
    {ControllerStatus::velocity_limit, "velocity_limit", "strut velocity limit exceeded"},
    {ControllerStatus::encoder_jump, "encoder_jump", "encoder jump"},
    {ControllerStatus::encoder_invalid, "encoder_invalid", "encoder value invalid"},
    {ControllerStatus::fk_failed, "forward_kinematics", "forward kinematics failed"},
    {ControllerStatus::desired_invalid, "desired_pose_invalid", "desired pose unreachable or singular"},
    {ControllerStatus::mode_invalid, kControllerCode, "controller mode invalid"},
}};

namespace detail {
constexpr bool same_text(const char* a, const char* b) { return std::string_view(a) == std::string_view(b); }
constexpr bool controller_status_table_is_sound() {
  for (std::size_t i = 0; i < kControllerStatuses.size(); ++i) {
    const ControllerStatusRow& r = kControllerStatuses[i];
    if (static_cast<std::size_t>(r.status) != i) return false;  // enum order, no gap
    if (std::string_view(r.code).empty() || std::string_view(r.text).empty()) return false;
    for (std::size_t k = 0; k < i; ++k) {
      if (same_text(r.text, kControllerStatuses[k].text)) return false;
      // A specific code names one status only (the generic one is shared by design).
      if (!same_text(r.code, kControllerCode) && same_text(r.code, kControllerStatuses[k].code)) return false;
    }
  }
  return true;
}
}  // namespace detail
static_assert(detail::controller_status_table_is_sound(),
              "kControllerStatuses: one row per ControllerStatus, in order, unique texts and specific codes");
namespace detail {
constexpr bool is_controller_status(ControllerStatus s) noexcept {
  switch (s) {
    case ControllerStatus::ok:
    case ControllerStatus::not_initialised:
    case ControllerStatus::following_error:
    case ControllerStatus::stroke_limit:
    case ControllerStatus::velocity_limit:
    case ControllerStatus::encoder_jump:
    case ControllerStatus::encoder_invalid:
    case ControllerStatus::fk_failed:
    case ControllerStatus::desired_invalid:
    case ControllerStatus::mode_invalid: return true;
  }
  return false;
}
}  // namespace detail
static_assert(every_enumerator_has_its_row<ControllerStatus>(detail::is_controller_status, kControllerStatuses.size()),
              "kControllerStatuses: a row for every ControllerStatus");

// The row of s; null for a value outside the enum.
constexpr const ControllerStatusRow* controller_status_row(ControllerStatus s) noexcept {
  const auto i = static_cast<std::size_t>(s);
  return i < kControllerStatuses.size() ? &kControllerStatuses[i] : nullptr;
}
// The status's text; "unknown" for a value outside the enum.
constexpr const char* to_string(ControllerStatus s) noexcept {
  const ControllerStatusRow* r = controller_status_row(s);
  return r != nullptr ? r->text : "unknown";
}

using EncoderCounts = std::array<std::int32_t, kNumStruts>;
// Bit j: drive j's count is a measurement of this cycle, else an estimate (extrapolated).
inline constexpr std::uint8_t kAllFresh = (1u << kNumStruts) - 1;

struct ControllerOutput {
  StrutVec current = StrutVec::Zero();            // command [A], saturated; zero when faulted
  StrutVec force = StrutVec::Zero();              // desired strut force before saturation [N]
  StrutVec feedforward = StrutVec::Zero();        // f_ff [N] (model modes)
  StrutVec error = StrutVec::Zero();              // q_d - q [m]
  StrutVec q = StrutVec::Zero();                  // measured strut lengths [m]
  StrutVec q_dot = StrutVec::Zero();              // estimated strut speeds [m/s]
  StrutVec error_rate = StrutVec::Zero();         // the rate of the error the law's kd acts on [m/s]
  StrutVec effective_inertia = StrutVec::Zero();  // diag M_q at the measured pose [kg]
  Pose pose = Pose::Zero();                       // measured pose by FK [m, rad]
  std::uint8_t saturated = 0;                     // bit j: drive j's current was clipped this cycle
  int fk_iterations = 0;
  ControllerStatus status = ControllerStatus::not_initialised;
  int fault_drive = -1;  // drive that tripped a per-drive limit, else -1
};

class Controller {
 public:
  // period: control period T [s]. The model is copied: the controller owns what it reads.
  Controller(const Model& model, ControlMode mode, const ControllerGains& gains, const ControllerLimits& limits,
             double period);

  // Starts (or restarts after a fault) from a measurement: clears the fault, the integrator
  // and the velocity estimate; FK warm-starts from pose_guess. Returns the FK status.
  ControllerStatus reset(const EncoderCounts& counts, const Pose& pose_guess);

  // One cycle. RT-safe. Faulted: zero currents, status repeats the latched fault.
  // periods: time since the previous step's measurement, in control periods (1 normally; more
  // after the RT loop skipped slots): the velocity estimate, the encoder-jump check and the
  // integrator use it, so a late cycle is not mistaken for a fast strut.
  // fresh: bit j set when counts[j] was measured this cycle. An estimate is no evidence of a
  // jump or a speed: the jump check and the velocity estimate take a drive's measurement
  // against its last measurement, over the time since that one; an estimate is only used
  // for the pose, the error and the stroke check, and its speed estimate is held.
  // exact_q_dot: simulation only (the error budget's "velocity estimation off"): the true
  // strut velocities [m/s] replace the estimate in the law; the checks still use the estimate.
  ControllerStatus step(const EncoderCounts& counts, const TrajectorySample& desired, ControllerOutput& out,
                        double periods = 1.0, std::uint8_t fresh = kAllFresh,
                        const StrutVec* exact_q_dot = nullptr) noexcept;

  // Swapped in whole between cycles (the daemon only does so at standstill). Bumpless as
  // set_mode: the next step commands the last force, as far as the integral can carry it.
  void set_gains(const ControllerGains& g) noexcept;
  // New dynamic parameters (identified bodies): the same geometry, other masses and inertias.
  // Not bumpless, on purpose: the integral holds what the old parameters did not explain (it
  // learnt it while moving, and keeps it at rest inside the friction deadband); kept, or
  // preloaded to take over the last force, it would carry the old parameters' error into the
  // next motion (measured through pkmd after a 20 s excitation: the first benchmark after the
  // reload 16.8 / 29.0 um, the next 9.4 / 7.2). It is cleared instead: the force steps by the
  // feedforward's change less the old integral (a few newtons) at rest. A copy of fixed-size
  // data, no allocation.
  void set_model(const Model& m) noexcept;
  void set_limits(const ControllerLimits& l) noexcept { limits_ = l; }
  // Bumpless: the first step in the new mode commands the force of the last one in the old,
  // its integral preloaded with the difference (within integral_acceleration_limit; a mode
  // without integral action takes the step of its law's difference). The same mode again
  // changes nothing.
  void set_mode(ControlMode m) noexcept;

  ControlMode mode() const { return mode_; }
  const ControllerGains& gains() const { return gains_; }
  const ControllerLimits& limits() const { return limits_; }
  ControllerStatus fault() const { return fault_; }
  const Pose& measured_pose() const { return pose_; }
  const Model& model() const { return model_; }
  double period() const { return period_; }

 private:
  ControllerStatus trip(ControllerStatus s, int drive, ControllerOutput& out) noexcept;
  void update_filter() noexcept;
  StrutVec integral_bound(const PidGains& g) const noexcept;
  StrutVec friction_estimate(const StrutVec& q_dot) const noexcept;
  void update_error_rate(const StrutVec& e, const StrutVec& span, std::uint8_t fresh) noexcept;
  bool error_rate(const TrajectorySample& d, StrutVec& rate) const noexcept;
  StrutVec lead_feedforward(const StrutVec& rigid, const TrajectorySample& d, double periods) noexcept;

  Model model_;
  ControlMode mode_;
  ControllerGains gains_;
  ControllerLimits limits_;
  double period_;
  double filter_alpha_ = 1.0;  // first-order filter coefficient per cycle [-]

  bool initialised_ = false;
  ControllerStatus fault_ = ControllerStatus::not_initialised;
  StrutVec q_fresh_ = StrutVec::Zero();      // each strut's last measured length [m] (reset's q to begin with)
  StrutVec since_fresh_ = StrutVec::Zero();  // [periods] from that measurement to the last step
  StrutVec q_dot_ = StrutVec::Zero();
  // VelocityEstimate::matched: each strut's error at its last measurement [m] and H(e) [m/s];
  // bit j: drive j has had a measurement since the reset.
  StrutVec e_fresh_ = StrutVec::Zero(), e_rate_ = StrutVec::Zero();
  std::uint8_t e_started_ = 0;
  // The last cycle's rigid-body f_ff [N], for the feedforward lead; invalid after a reset or a
  // cycle without f_ff.
  StrutVec ff_rigid_prev_ = StrutVec::Zero();
  bool ff_prev_valid_ = false;
  StrutVec integral_ = StrutVec::Zero();
  Pose pose_ = Pose::Zero();
  // The last ok step's force, which the next step takes over after a mode or gains change.
  StrutVec last_force_ = StrutVec::Zero();
  bool have_last_ = false, preload_pending_ = false;
  std::uint8_t last_saturated_ = 0;  // bit j: drive j's current was clipped in the last step

  // Preallocated workspaces.
  IkData<double> ik_meas_, ik_des_;
  MassMatrixData<double> mm_data_;
  Mat6 M_ = Mat6::Zero();
  Eigen::LDLT<Mat6> mq_ldlt_;
  ActuatorSpace as_meas_, as_des_;
};

}  // namespace pkmd
