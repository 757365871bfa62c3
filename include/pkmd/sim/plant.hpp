// SPDX-License-Identifier: Apache-2.0
#pragma once
// The plant: the hexapod's rigid-body forward dynamics with its six linear direct drives,
//
//   theta_ddot = M^-1 (J_q^T f - c - g),   f = k_F i - friction,   c + g = Q(lambda, theta_dot, 0)
//
// integrated by fixed-step RK4 at `substeps` steps per control period, with the timing of
// synchronous (CANopen CSx) drives: at SYNC k latch_and_apply() latches the encoders and
// activates the current command received before it; advance() then integrates period k.
// A command computed from the counts of SYNC k therefore acts from SYNC k+1 on.
//
// State. The pose lambda (Euler angles, model.md's convention) and the twist theta_dot, plus
// two work integrals carried in the same RK4 step. Euler angles feed inverse_kinematics()
// directly and need no re-normalisation; their only singularity, beta = +-90 deg, is far
// outside any hexapod workspace (the end stops stop the plant long before). lambda' follows
// from theta_dot by the inverse of E (model.md).
//
// Friction: Coulomb + viscous with true sticking (a coupled Karnopp model). At the start of
// each substep a drive that was sticking, or whose velocity reversed against its friction,
// is a stick candidate: the candidates' velocities are set to zero by a friction impulse
// (the M-orthogonal projection onto J_q,S theta_dot = 0; its kinetic-energy loss is booked
// as friction work; a drive that would need more than F_s h of impulse keeps slipping)
// and then the friction forces that keep q_ddot_S = 0 are solved for;
// a drive whose holding force would exceed its breakaway force is released (largest excess
// first) and slips with kinetic friction opposing the force that broke it loose. The stick
// set and the slip directions are frozen for the substep, so RK4 sees a smooth right-hand
// side; every non-smooth event happens between substeps and is accounted exactly. A
// sticking machine does not drift: q_S is held by a constraint, not by a steep regularised
// force (a tanh(q'/v_s) model would creep at v_s atanh(F/F_c) under any load).
//
// Real-time: advance() and everything on the drive interface are allocation-free (fixed-size
// Eigen only) and never throw; faults come back as PlantStatus values.
#include <Eigen/Cholesky>
#include <array>
#include <cstdint>
#include <random>

#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/model/model.hpp"
#include "pkmd/sim/plant_config.hpp"

namespace pkmd::sim {

class Plant {
 public:
  // The machine at the nominal home pose, at rest. Check status() before use: a bad config
  // or initial state leaves the plant inert (advance() returns that status).
  Plant(const Machine& nominal, const PlantConfig& config);
  Plant(const Machine& nominal, const PlantConfig& config, const Pose& pose, const Twist& twist = Twist::Zero());

  // ok, a configuration error (kept for ever), or the run-time fault that stopped the plant.
  PlantStatus status() const { return status_; }
  // Detail of bad_initial_state / end_stop: which kinematic limit.
  KinStatus kin_status() const { return kin_status_; }

  // New state: time, works and faults are cleared; currents, block and stuck encoders kept.
  // Does nothing on a configuration error (returns it).
  PlantStatus reset(const Pose& pose, const Twist& twist = Twist::Zero());

  // ---- Drive interface (what the CANopen emulation and the closed-loop fixture use) ----

  // The command received during this period [A]; active from the next latch_and_apply().
  // Non-finite entries are taken as 0 (a drive rejects them).
  void set_pending_currents(const StrutVec& amps);
  // SYNC: latches the encoder counts of this instant, activates the pending currents
  // (saturated at each drive's current limit, then PlantConfig::current_noise added).
  void latch_and_apply();
  // Integrates one control period dt [s] with the active currents.
  PlantStatus advance(double dt);

  // Counts latched at the last SYNC: round(q_j / resolution); a stuck encoder repeats its
  // last value.
  const std::array<std::int32_t, kNumStruts>& latched_counts() const { return counts_; }
  const StrutVec& pending_currents() const { return pending_current_; }  // [A], as commanded
  const StrutVec& active_currents() const { return active_current_; }    // [A], saturated (+ noise)

  // ---- Fault injection ----

  // Mechanical block (a collision): while on, the platform is clamped where it is; its
  // kinetic energy goes into the clamp (constraint_loss()); the drives push against it.
  void block(bool on);
  bool blocked() const { return blocked_; }
  // A stuck encoder keeps reporting its last latched count.
  void set_encoder_stuck(int drive, bool stuck);
  bool encoder_stuck(int drive) const { return encoder_stuck_[drive]; }

  // ---- Truth (for tests, logs and plots; not visible to the controller) ----

  const Model& model() const { return model_; }  // the truth model (truth_machine())
  const DriveTruth& drives() const { return drives_; }
  double time() const { return time_; }                                   // simulated time since reset [s]
  const Pose& pose() const { return state_.pose; }                        // lambda [m, rad]
  const Twist& twist() const { return state_.twist; }                     // theta_dot [m/s, rad/s]
  const Vec6& acceleration() const { return out_.acc; }                   // theta_ddot [m/s^2, rad/s^2]
  const StrutVec& q() const { return out_.ik.q; }                         // strut lengths [m]
  const StrutVec& q_dot() const { return out_.q_dot; }                    // strut velocities [m/s]
  const StrutVec& motor_forces() const { return motor_force_; }           // k_F i [N]
  const StrutVec& friction_forces() const { return out_.friction; }       // opposing q' [N]
  StrutVec strut_forces() const { return motor_force_ - out_.friction; }  // f [N]
  // Drive j is sticking (held by static friction) during the current substep.
  bool sticking(int drive) const { return stuck_[drive]; }

  double kinetic_energy() const { return kinetic_; }             // 1/2 theta_dot^T M theta_dot [J]
  double potential_energy() const { return potential_; }         // -sum m_k g.x_k, all 19 bodies [J]
  double total_energy() const { return kinetic_ + potential_; }  // [J]
  // Work of the strut forces on the mechanism since reset: int sum f_j q'_j dt, including
  // friction impulses [J]. Without block or end stop, T + V - drive_work() is constant.
  double drive_work() const { return state_.motor_work - state_.friction_work; }
  double motor_work() const { return state_.motor_work; }               // int k_F i . q' dt [J]
  double friction_dissipation() const { return state_.friction_work; }  // >= 0 up to O(h^4) [J]
  double constraint_loss() const { return constraint_loss_; }           // taken by block/end stop [J]

  // Currents that hold the platform at rest at the current pose, J_q^-T g(lambda) / k_F
  // [A] (truth model, no friction). Allocation-free, but meant for set-up and tests.
  StrutVec holding_currents() const;

 private:
  struct State {
    Pose pose = Pose::Zero();
    Twist twist = Twist::Zero();
    double motor_work = 0;     // [J]
    double friction_work = 0;  // [J]
  };
  // Everything evaluated at one state: the RK4 stages and the outputs. Split by what it
  // depends on, so that the friction classification at a substep's start (which changes the
  // twist and the stick set, not the pose) reuses the pose's kinematics and factorisation.
  struct Eval {
    // Pose only (prepare_pose):
    IkData<double> ik;
    Mat6 Jq = Mat6::Zero();
    Mat6 M = Mat6::Identity();  // [kg, kg m, kg m^2]
    Eigen::LLT<Mat6> llt;       // of M
    // Pose only, formed when drives stick (prepare_coupling):
    bool coupled = false;
    Mat6 Y = Mat6::Zero();  // M^-1 J_q^T
    Mat6 A = Mat6::Zero();  // J_q M^-1 J_q^T = M_q^-1 [1/kg]
    // Pose and twist (prepare_twist):
    StrutVec q_dot = StrutVec::Zero();  // [m/s]
    Vec6 h = Vec6::Zero();              // c + g [N; N m]
    // Pose, twist, currents, friction mode (solve_accel):
    StrutVec friction = StrutVec::Zero();  // [N]
    Vec6 acc = Vec6::Zero();               // theta_ddot
    Vec6 pose_rate = Vec6::Zero();         // lambda'
    double motor_power = 0;                // [W]
    double friction_power = 0;             // [W]
  };

  bool prepare_pose(const Pose& pose, Eval& e);  // false: M not positive definite
  void prepare_coupling(Eval& e);
  void prepare_twist(const Twist& twist, Eval& e);
  bool solve_accel(const Twist& twist, Eval& e);  // false: a stuck subset not SPD
  bool evaluate(const State& s, Eval& e);         // all four
  bool begin_substep(double h);                   // friction classification and impulse; h [s]
  PlantStatus stop(PlantStatus why, KinStatus kin);
  void update_outputs();

  Model model_;
  DriveTruth drives_;
  int substeps_ = 4;
  double current_noise_ = 0;  // standard deviation / peak current [-]
  std::uint64_t noise_seed_ = 1;
  // The noise's generator: fixed-size state, drawn from without allocating.
  std::mt19937_64 noise_rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  PlantStatus config_status_ = PlantStatus::ok;
  PlantStatus status_ = PlantStatus::ok;
  KinStatus kin_status_ = KinStatus::ok;
  Vec3 weight_moment_dir_ = Vec3::Zero();  // -g [m/s^2], for V = sum m_k (-g).x_k

  State state_;
  double time_ = 0;                              // [s]
  double constraint_loss_ = 0;                   // [J]
  StrutVec pending_current_ = StrutVec::Zero();  // [A]
  StrutVec active_current_ = StrutVec::Zero();   // [A]
  StrutVec motor_force_ = StrutVec::Zero();      // [N]
  std::array<std::int32_t, kNumStruts> counts_{};
  std::array<bool, kNumStruts> encoder_stuck_{};
  bool blocked_ = false;

  // Friction mode, frozen over a substep: stuck drives, slip directions (+1/-1; 0 = at rest).
  std::array<bool, kNumStruts> stuck_{};
  std::array<int, kNumStruts> slip_sign_{};

  MassMatrixData<double> mm_data_;  // scratch of mass_matrix()
  Eval stage_[4];                   // RK4 stage evaluations
  Eval out_;                        // evaluation at the current state (outputs)
  double kinetic_ = 0;              // [J]
  double potential_ = 0;            // [J]
};

}  // namespace pkmd::sim
