// SPDX-License-Identifier: Apache-2.0
#include "pkmd/sim/plant_config.hpp"

#include <cmath>
#include <cstdint>
#include <limits>

namespace pkmd::sim {

const char* to_string(PlantStatus s) {
  switch (s) {
    case PlantStatus::ok: return "ok";
    case PlantStatus::bad_payload: return "payload mass or inertia negative or not finite";
    case PlantStatus::bad_mass_error: return "relative mass error not above -1 or not finite";
    case PlantStatus::bad_friction: return "friction scale negative, static ratio below 1, or not finite";
    case PlantStatus::bad_force_constant: return "force constant not positive";
    case PlantStatus::bad_current_limit: return "current limit not positive";
    case PlantStatus::bad_encoder_resolution: return "encoder resolution not positive or too fine for int32 counts";
    case PlantStatus::bad_substeps: return "substeps outside 1..1000";
    case PlantStatus::bad_gravity: return "gravity not finite";
    case PlantStatus::bad_current_noise: return "current noise outside 0..0.1 of the peak current or not finite";
    case PlantStatus::bad_end_stop_margin: return "end-stop margin negative, not finite or not below the stroke";
    case PlantStatus::bad_initial_state: return "initial pose outside the end stops or singular, or twist not finite";
    case PlantStatus::bad_period: return "period not positive or not finite";
    case PlantStatus::end_stop: return "machine hit an end stop or a singularity and stopped";
    case PlantStatus::numerical_failure: return "mass matrix not positive definite or state not finite";
  }
  return "unknown";
}

namespace {

bool finite(double x) { return std::isfinite(x); }
bool finite(const Vec3& v) { return v.allFinite(); }

// Parallel-axis theorem: the inertia of a point mass m at offset d, about the origin of d.
Mat3 steiner(double m, const Vec3& d) { return m * (d.squaredNorm() * Mat3::Identity() - d * d.transpose()); }

double encoder_resolution_of(const Machine& nominal, const PlantConfig& c) {
  return c.encoder_resolution ? *c.encoder_resolution : nominal.drives.encoder_resolution;
}

}  // namespace

PlantStatus validate_plant_config(const Machine& nominal, const PlantConfig& c) {
  const Payload& p = c.payload;
  if (!finite(p.mass) || p.mass < 0 || !finite(p.com) || !finite(p.inertia) || (p.inertia.array() < 0).any())
    return PlantStatus::bad_payload;
  for (double e : {c.mass_error.platform, c.mass_error.ring, c.mass_error.stator, c.mass_error.slider})
    if (!finite(e) || !(e > -1.0)) return PlantStatus::bad_mass_error;
  for (int j = 0; j < kNumStruts; ++j) {
    if (!finite(c.coulomb_scale[j]) || c.coulomb_scale[j] < 0) return PlantStatus::bad_friction;
    if (!finite(c.viscous_scale[j]) || c.viscous_scale[j] < 0) return PlantStatus::bad_friction;
    if (!finite(c.force_constant_scale[j]) || !(c.force_constant_scale[j] > 0)) return PlantStatus::bad_force_constant;
    if (!finite(c.current_limit_scale[j]) || !(c.current_limit_scale[j] > 0)) return PlantStatus::bad_current_limit;
  }
  if (!finite(c.static_friction_ratio) || !(c.static_friction_ratio >= 1.0)) return PlantStatus::bad_friction;
  const Friction& f = nominal.drives.friction;
  if (!finite(f.coulomb) || !finite(f.viscous) || f.coulomb < 0 || f.viscous < 0) return PlantStatus::bad_friction;
  if (!finite(nominal.drives.force_constant) || !(nominal.drives.force_constant > 0))
    return PlantStatus::bad_force_constant;
  if (!finite(nominal.drives.current_limit) || !(nominal.drives.current_limit > 0))
    return PlantStatus::bad_current_limit;
  if (!finite(c.end_stop_margin) || c.end_stop_margin < 0 || !(c.end_stop_margin < nominal.stroke_min))
    return PlantStatus::bad_end_stop_margin;
  // Counts of the longest strut must fit in the 32-bit position actual value.
  const double res = encoder_resolution_of(nominal, c);
  const double max_counts = (nominal.stroke_max + c.end_stop_margin) / res;
  if (!finite(res) || !(res > 0) || !(max_counts < double(std::numeric_limits<std::int32_t>::max())))
    return PlantStatus::bad_encoder_resolution;
  if (c.substeps < 1 || c.substeps > 1000) return PlantStatus::bad_substeps;
  if (c.gravity && !finite(*c.gravity)) return PlantStatus::bad_gravity;
  if (!finite(c.current_noise) || c.current_noise < 0 || c.current_noise > 0.1) return PlantStatus::bad_current_noise;
  return PlantStatus::ok;
}

Mat3 merged_platform_inertia(const Machine& nominal, const PlantConfig& c) {
  const PlatformBody& pl = nominal.platform;
  const double s = 1.0 + c.mass_error.platform;
  const double m_e = s * pl.mass;
  const double m_p = c.payload.mass;
  const double m = m_e + m_p;
  const Vec3 com = m > 0 ? Vec3((m_e * pl.com + m_p * c.payload.com) / m) : pl.com;
  return s * platform_inertia_com(pl) + steiner(m_e, pl.com - com) + Mat3(c.payload.inertia.asDiagonal()) +
         steiner(m_p, c.payload.com - com);
}

Machine truth_machine(const Machine& nominal, const PlantConfig& c) {
  Machine t = nominal;
  const BodyMassErrors& e = c.mass_error;
  // Platform: scaled nominal body plus the payload, merged about the common COM.
  const double m_e = (1.0 + e.platform) * nominal.platform.mass;
  const double m = m_e + c.payload.mass;
  t.platform.mass = m;
  if (m > 0) t.platform.com = (m_e * nominal.platform.com + c.payload.mass * c.payload.com) / m;
  const Mat3 I = merged_platform_inertia(nominal, c);  // about the merged COM, platform frame
  t.platform.inertia = I.diagonal();
  t.platform.products = Vec3(I(0, 1), I(0, 2), I(1, 2));
  t.ring.mass *= 1.0 + e.ring;
  t.ring.inertia *= 1.0 + e.ring;
  t.stator.mass *= 1.0 + e.stator;
  t.stator.inertia *= 1.0 + e.stator;
  t.slider.mass *= 1.0 + e.slider;
  t.slider.inertia *= 1.0 + e.slider;
  if (c.gravity) t.gravity = *c.gravity;
  t.stroke_min -= c.end_stop_margin;
  t.stroke_max += c.end_stop_margin;
  return t;
}

DriveTruth truth_drives(const Machine& nominal, const PlantConfig& c) {
  const DriveParams& d = nominal.drives;
  DriveTruth t;
  for (int j = 0; j < kNumStruts; ++j) {
    t.force_constant(j) = c.force_constant_scale[j] * d.force_constant;
    t.current_limit(j) = c.current_limit_scale[j] * d.current_limit;
    t.coulomb(j) = c.coulomb_scale[j] * d.friction.coulomb;
    t.breakaway(j) = c.static_friction_ratio * t.coulomb(j);
    t.viscous(j) = c.viscous_scale[j] * d.friction.viscous;
  }
  t.encoder_resolution = encoder_resolution_of(nominal, c);
  return t;
}

}  // namespace pkmd::sim
