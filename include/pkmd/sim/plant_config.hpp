// SPDX-License-Identifier: Apache-2.0
#pragma once
// The plant's truth model: what the simulated machine really is, relative to the nominal
// machine the controller believes in. Every error here defaults to a small non-zero value so
// that computed-force feedforward is never perfect.
//
// Relative errors are fractions (+0.05: the truth is 5 % heavier than the nominal); scale
// factors multiply the nominal value (1.0: exact). The nominal machine is assumed validated
// (model/config.hpp); validate_plant_config() checks only what this file adds.
#include <array>
#include <cstdint>
#include <optional>

#include "pkmd/common/types.hpp"
#include "pkmd/model/machine.hpp"

namespace pkmd::sim {

// A rigid payload bolted to the platform. Default: 2 kg beside the platform centre at the
// platform COM's height, so the merged COM moves sideways (an asymmetric error) while the
// merged inertia stays diagonal in the platform frame (see truth_machine()).
struct Payload {
  double mass = 2.0;                  // [kg], >= 0
  Vec3 com{0.03, 0.0, 0.04};          // [m], platform frame, from the TCP
  Vec3 inertia{0.004, 0.004, 0.004};  // diagonal, platform frame, about its own COM [kg m^2]
};

// Relative mass errors per body kind. A body's inertia is scaled with its mass (same
// shape, different density), so a scale error never makes an inertia inconsistent.
struct BodyMassErrors {
  double platform = 0.02;  // [-], > -1; applied to the nominal platform before the payload
  double ring = 0.04;      // [-], > -1
  double stator = -0.03;   // [-], > -1
  double slider = 0.05;    // [-], > -1
};

struct PlantConfig {
  Payload payload;
  BodyMassErrors mass_error;

  // Friction of drive j = scale_j * the nominal drives.friction (which model.md calls the
  // plant's truth). The default spread is -15..+15 %, so no single estimate fits all drives.
  std::array<double, kNumStruts> coulomb_scale{1.00, 1.10, 0.90, 1.05, 0.95, 1.15};  // [-], >= 0
  std::array<double, kNumStruts> viscous_scale{1.00, 0.90, 1.10, 1.05, 0.85, 0.95};  // [-], >= 0
  // Breakaway (static) friction / Coulomb friction [-], >= 1. 1: no stiction peak.
  double static_friction_ratio = 1.0;

  // Force constant and current limit of drive j = scale_j * the nominal drives' values.
  std::array<double, kNumStruts> force_constant_scale{1.0, 1.0, 1.0, 1.0, 1.0, 1.0};  // [-], > 0
  std::array<double, kNumStruts> current_limit_scale{1.0, 1.0, 1.0, 1.0, 1.0, 1.0};   // [-], > 0

  // Encoder resolution [m/count], > 0. Empty: the nominal drives.encoder_resolution (the
  // scale is a catalogue figure the controller knows exactly; override only to test that).
  std::optional<double> encoder_resolution;

  // RK4 steps per control period [-], 1..1000. 4 at 2 kHz: h = 125 us (8 kHz). The fastest
  // mode of the frictionless machine is far slower (the struts are rigid), so 4 keeps the
  // energy error ~1e-12 relative; friction transitions are resolved to one substep.
  int substeps = 4;

  // Gravity [m/s^2], base frame. Empty: the nominal machine's.
  std::optional<Vec3> gravity;

  // The mechanical end stops lie this far beyond the controller's stroke limits [m], >= 0:
  // the controller's limit check can trip before the plant crashes.
  double end_stop_margin = 0.01;

  // Pose the rig's plant starts at, at rest [m, rad]. Empty: the machine's home_pose. (A
  // machine left elsewhere by a fault or moved by hand, for the tests of enabling there.)
  std::optional<Pose> initial_pose;

  // Current noise: the standard deviation of white noise added to each drive's active current,
  // as a share of that drive's peak current [-], 0..0.1. One independent value per drive and
  // control period (drawn at latch_and_apply, after saturation): the current loop's ripple and
  // measurement noise as the mechanism feels them. 0: none (and no draw at all).
  double current_noise = 0.0;
  // Seed of the noise [-]: the same seed gives the same sequence (from every reset()).
  std::uint64_t noise_seed = 1;

  // The same truth without any friction (the energy check's plant).
  PlantConfig without_friction() const {
    PlantConfig c = *this;
    c.coulomb_scale.fill(0.0);
    c.viscous_scale.fill(0.0);
    return c;
  }
  // No payload, no mass errors, no friction, exact drives: the nominal machine itself.
  static PlantConfig ideal() {
    PlantConfig c;
    c.payload.mass = 0.0;
    c.payload.inertia.setZero();
    c.mass_error = BodyMassErrors{0.0, 0.0, 0.0, 0.0};
    return c.without_friction();
  }
};

// Status of the plant: configuration errors (from the constructor) and run-time faults (from
// advance()). Values, never exceptions.
enum class PlantStatus {
  ok = 0,
  bad_payload,             // payload mass/inertia negative or a value not finite
  bad_mass_error,          // a relative mass error <= -1 or not finite
  bad_friction,            // a friction scale < 0, static ratio < 1, or not finite
  bad_force_constant,      // a force-constant scale <= 0 (or the nominal k_F <= 0)
  bad_current_limit,       // a current-limit scale <= 0 (or the nominal limit <= 0)
  bad_encoder_resolution,  // resolution <= 0, or the stroke does not fit in int32 counts
  bad_substeps,            // substeps outside 1..1000
  bad_gravity,             // gravity not finite
  bad_current_noise,       // current noise outside 0..0.1 or not finite
  bad_end_stop_margin,     // margin < 0, not finite, or not below the shortest stroke
  bad_initial_state,       // initial pose outside the end stops / singular (see kin_status()),
                           // or a non-finite twist
  bad_period,              // advance(dt) with dt <= 0 or not finite: nothing integrated
  end_stop,                // the machine hit an end stop or a singularity: it stopped there
  numerical_failure        // M not positive definite or the state not finite: stopped
};

const char* to_string(PlantStatus s);

// Per-drive truth: all in SI, index j = drive/strut j.
struct DriveTruth {
  StrutVec force_constant;        // k_F [N/A]
  StrutVec current_limit;         // peak current [A]
  StrutVec coulomb;               // Coulomb (kinetic) friction [N]
  StrutVec breakaway;             // static friction, the largest force a sticking drive holds [N]
  StrutVec viscous;               // viscous friction [N s/m]
  double encoder_resolution = 0;  // [m/count]
};

// Checks what PlantConfig adds to the nominal machine.
PlantStatus validate_plant_config(const Machine& nominal, const PlantConfig& config);

// The platform's inertia with the payload merged, about the merged COM, platform frame
// [kg m^2]: parallel-axis theorem for both parts. Full 3x3 (products of inertia included).
Mat3 merged_platform_inertia(const Machine& nominal, const PlantConfig& config);

// The machine the plant simulates: masses (and inertias) scaled by their errors, the payload
// merged into the platform body (mass, COM, inertia by the parallel-axis theorem), gravity,
// the stroke widened to the end stops. Its `drives` stay nominal: the per-drive truth
// (k_F, current limit, friction, encoder) is truth_drives().
//
// The merged platform keeps its products of inertia (PlatformBody::products, the
// off-diagonal elements of merged_platform_inertia()): a payload off the platform's axes gives
// the truth a non-principal platform, which the nominal model (without them) does not know.
Machine truth_machine(const Machine& nominal, const PlantConfig& config);

DriveTruth truth_drives(const Machine& nominal, const PlantConfig& config);

}  // namespace pkmd::sim
