// SPDX-License-Identifier: Apache-2.0
#include "pkmd/system/system_config.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numbers>
#include <utility>

#include "pkmd/canopen/bus_config_yaml.hpp"
#include "pkmd/canopen/commissioning.hpp"
#include "pkmd/common/escaped.hpp"
#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/control/motion_check.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/model/yaml_reader.hpp"

namespace pkmd {
namespace {

sim::PlantConfig parse_plant(yaml::MapReader& p, const Machine& m) {
  sim::PlantConfig c;
  if (auto pl = p.optional_map("payload")) {
    c.payload.mass = pl->number("mass", "kg", yaml::bounds::added_mass);
    c.payload.com = pl->vec3("com", "m", yaml::bounds::length);
    c.payload.inertia = pl->vec3("inertia", "kg m^2", yaml::bounds::added_inertia);
    pl->finish();
  }
  if (auto me = p.optional_map("mass_error")) {
    const yaml::Range r = yaml::Range::open(-1.0, 10.0);
    c.mass_error.platform = me->number("platform", "", r);
    c.mass_error.ring = me->number("ring", "", r);
    c.mass_error.stator = me->number("stator", "", r);
    c.mass_error.slider = me->number("slider", "", r);
    me->finish();
  }
  if (auto fs = p.optional_map("friction_scale")) {
    const Vec6 cs = fs->vector<6>("coulomb", "", yaml::bounds::scale);
    const Vec6 vs = fs->vector<6>("viscous", "", yaml::bounds::scale);
    for (int j = 0; j < kNumStruts; ++j) {
      c.coulomb_scale[j] = cs(j);
      c.viscous_scale[j] = vs(j);
    }
    fs->finish();
  }
  c.substeps = static_cast<int>(p.integer_or("substeps", c.substeps, "", yaml::Range::closed(1, 100)));
  // Share of each drive's peak current (standard deviation of white noise per period).
  c.current_noise = p.number_or("current_noise", c.current_noise, "", yaml::Range::closed(0.0, 0.1));
  c.noise_seed = static_cast<std::uint64_t>(
      p.integer_or("noise_seed", static_cast<long long>(c.noise_seed), "", yaml::Range::closed(0.0, 9.0e18)));
  if (p.has("initial_pose")) c.initial_pose = p.vector<6>("initial_pose", "m (x, y, z) and rad (alpha, beta, gamma)");
  (void)m;
  return c;
}

// plant.faults: the rig's fault schedule (sim/fault_schedule.hpp), one mapping per entry:
// {at [s since power-on], kind, drive (0..5; absent = every drive), value (by kind)}.
sim::FaultSchedule parse_faults(yaml::MapReader& p) {
  sim::FaultSchedule schedule;
  if (!p.has("faults")) return schedule;  // optional: no faults injected
  for (yaml::MapReader& f : p.map_list("faults", 0, sim::FaultSchedule::kCapacity)) {
    sim::FaultEntry e;
    e.at = f.number("at", "s", yaml::Range::closed(0.0, 1e6));
    const std::string kind = f.string("kind");
    const auto k = sim::fault_kind_from_string(kind);
    if (!k) f.fail("kind", "unknown fault kind '" + kind + "' (one of " + sim::fault_kind_names() + ")");
    e.kind = *k;
    e.drive = static_cast<int>(f.integer_or("drive", sim::kAllDrives, "", yaml::Range::closed(-1, sim::kMaxDrive)));
    if (e.kind == sim::FaultKind::block && e.drive != sim::kAllDrives)
      f.fail("drive", "block takes no drive (the platform is one body)");
    if (e.kind == sim::FaultKind::clear) {
      const std::string target = f.string_or("value", "");
      if (target.empty()) {
        e.value = -1;
      } else if (const auto t = sim::fault_kind_from_string(target)) {
        e.value = static_cast<std::int64_t>(*t);
      } else {
        f.fail("value", "clear: '" + target + "' is not a fault kind (one of " + sim::fault_kind_names() + ")");
      }
    } else if (sim::fault_kind_takes_value(e.kind)) {
      e.value = f.integer("value", "");
    } else if (f.has("value")) {
      f.fail("value", std::string(sim::to_string(e.kind)) + " takes no value");
    }
    if (const std::string why = sim::check_fault(e); !why.empty()) f.fail("value", why);
    f.finish();
    schedule.add(e);
  }
  return schedule;
}

BenchmarkCircleConfig parse_benchmark(yaml::MapReader& b) {
  BenchmarkCircleConfig c;
  c.diameter = b.number("diameter", "m", yaml::Range::left_open(0.0, 1.0));
  c.incline = b.number("incline_deg", "deg", yaml::Range::closed(-90.0, 90.0)) * std::numbers::pi / 180.0;
  c.speed = b.number("speed", "m/s", yaml::Range::left_open(0.0, 5.0));
  c.acceleration = b.number("acceleration", "m/s^2", yaml::Range::left_open(0.0, 200.0));
  c.jerk = b.number("jerk", "m/s^3", yaml::Range::left_open(0.0, 1e5));
  c.full_speed_turns = b.number("full_speed_turns", "", yaml::Range::closed(0.0, 100.0));
  return c;
}

Supervision parse_supervision(yaml::MapReader& m, double rate_hz) {
  Supervision s;
  core::CoreOptions& c = s.core;
  c.period = 1.0 / rate_hz;
  c.max_missing_positions = static_cast<std::uint32_t>(
      m.integer_or("max_missing_tpdos", c.max_missing_positions, "", yaml::Range::closed(0, 100)));
  c.enable_timeout = m.number_or("enable_timeout", c.enable_timeout, "s", yaml::Range::open(0.0, 60.0));
  c.stop_time = m.number_or("stop_time", c.stop_time, "s", yaml::Range::closed(0.01, 5.0));
  c.max_saturation_time =
      m.number_or("max_saturation_time", c.max_saturation_time, "s", yaml::Range::closed(0.0, 10.0));
  c.max_overruns_in_a_row = static_cast<std::uint32_t>(
      m.integer_or("max_overruns_in_a_row", c.max_overruns_in_a_row, "", yaml::Range::closed(0, 100000)));
  c.stroke_guard = m.number_or("stroke_guard", c.stroke_guard, "m", yaml::Range::closed(0.0, 0.1));
  s.sdo_timeout_ns = static_cast<std::int64_t>(
      std::llround(1e9 * m.number_or("sdo_timeout", 1e-9 * static_cast<double>(s.sdo_timeout_ns), "s",
                                     yaml::Range::closed(1e-3, 10.0))));
  const double period = 1.0 / rate_hz;
  s.receive_deadline_ns = static_cast<std::int64_t>(
      std::llround(1e9 * m.number_or("receive_deadline", 1e-9 * static_cast<double>(s.receive_deadline_ns), "s",
                                     yaml::Range::closed(20e-6, 0.9 * period))));
  return s;
}

// The velocity estimate differences encoder counts: one count in one cycle reads as
// resolution x rate of strut speed. That step must sit well below the strut velocity limit
// (a tenth: the filter averages a few counts, not a whole limit's worth), or count noise alone
// trips it (5e-4 m at 2 kHz is 1 m/s against 1.5 m/s) and the derivative gain turns it
// into current noise long before (1e-4 m: 0.2 m/s, 18 A peaks on the benchmark).
constexpr double kMaxVelocityQuantum = 0.1;  // of controller.limits.strut_velocity

// A machine.drives key checked against another section, named at its own line.
ConfigError drives_error(const YAML::Node& doc, const std::string& file, const std::string& key,
                         const std::string& message) {
  const YAML::Node value = doc["machine"]["drives"][key];
  return ConfigError(file, value.Mark().is_null() ? 0 : value.Mark().line + 1, "machine.drives." + key, message);
}

void check_encoder_resolution(const YAML::Node& doc, const std::string& file, const SystemConfig& s) {
  const double resolution = s.base.machine.drives.encoder_resolution;
  const double rate = s.base.control.rate_hz;
  const double limit = s.controller.limits.strut_velocity;
  if (resolution * rate <= kMaxVelocityQuantum * limit) return;
  throw drives_error(doc, file, "encoder_resolution",
                     "too coarse for the velocity estimate: one count per cycle reads as " +
                         yaml::format_number(resolution * rate) + " m/s at " + yaml::format_number(rate) +
                         " Hz, must be at most " + yaml::format_number(kMaxVelocityQuantum * 100) +
                         " % of controller.limits.strut_velocity (" + yaml::format_number(limit) +
                         " m/s), i.e. a resolution <= " + yaml::format_number(kMaxVelocityQuantum * limit / rate) +
                         " m/count");
}

// The peak current must be one the drives can be sent: their INTEGER16 unit (can.drives[])
// would otherwise clip it, below what the controller and the motion check plan with.
void check_current_limit(const YAML::Node& doc, const std::string& file, const SystemConfig& s) {
  const double i_max = s.base.machine.drives.current_limit;
  for (std::size_t j = 0; j < s.can.drives.size(); ++j) {
    const canopen::DriveConfig& d = s.can.drives[j];
    const double most = canopen::raw_to_current(d, INT16_MAX);
    if (i_max <= most) continue;
    throw drives_error(doc, file, "current_limit",
                       yaml::format_number(i_max) + " A cannot be commanded: drive " + std::to_string(j + 1) +
                           " (node " + std::to_string(d.node_id) + ") takes its current as INTEGER16 in " +
                           canopen::to_string(d.current_unit) + ", at most " + yaml::format_number(most) +
                           " A (can.drives: current_unit, rated_current)");
  }
}

// The smallest and largest modal inertia (eigenvalues of M_q) along the benchmark motion
// [kg], at 401 instants whatever its duration (a 1e-300 m/s speed is a valid config whose
// motion lasts for ever: bounded work at load); {0, 0} when the motion cannot be made (its
// own checks say why).
std::pair<double, double> modal_inertia_range(const SystemConfig& s) {
  const Model model = make_model(s.base.machine);
  const auto motion = make_benchmark_motion(model, s.base.machine.home_pose, s.benchmark);
  if (!motion || !std::isfinite(motion->duration())) return {0.0, 0.0};
  double lo = std::numeric_limits<double>::infinity(), hi = 0.0;
  IkData<double> ik;
  MassMatrixData<double> mm;
  Mat6 M;
  ActuatorSpace as;
  TrajectorySample d;
  constexpr int kSamples = 400;
  for (int i = 0; i <= kSamples; ++i) {
    motion->sample(motion->duration() * i / kSamples, d);
    if (inverse_kinematics_checked(model, d.pose, ik) != KinStatus::ok ||
        as.compute(actuator_jacobian(ik), model.machine.min_jacobian_rcond) != KinStatus::ok)
      continue;
    mass_matrix(model, ik, mm, M);
    const Vec6 ev = Eigen::SelfAdjointEigenSolver<Mat6>(as.mass_matrix(M), Eigen::EigenvaluesOnly).eigenvalues();
    lo = std::min(lo, ev(0));
    hi = std::max(hi, ev(5));
  }
  if (!(hi > 0) || !std::isfinite(lo) || !std::isfinite(hi)) return {0.0, 0.0};
  return {lo, hi};
}

// The constant-gain modes (pid, feedforward) meet every coupled mode of M_q through the one
// nominal_inertia: their loop gain ranges over m_nom / lambda for the modal inertias lambda
// of the motion. Gains (with an integral corner) stable at the design's inertia can be
// unstable on the heaviest mode (integral_ratio.feedforward 6: -22 deg of phase margin there,
// a following-error fault 0.68 s into the benchmark): refused here, where machine and motion
// are known.
void check_constant_gain_loops(const YAML::Node& doc, const std::string& file, const SystemConfig& s) {
  const auto [lightest, heaviest] = modal_inertia_range(s);
  if (!(heaviest > 0)) return;
  const ControllerConfig& c = s.controller;
  for (ControlMode mode : {ControlMode::pid, ControlMode::feedforward}) {
    const PidGains* g = c.gains.of(mode);
    if (g == nullptr) continue;  // never for these modes
    for (const double lambda : {heaviest, lightest}) {
      const double ratio = c.gains.nominal_inertia / lambda;
      const std::string why = instability(c.design, *g, ratio);
      if (why.empty()) continue;
      const char* name = to_string(mode);
      const YAML::Node node = doc["controller"]["gains"][name];
      char what[320];
      std::snprintf(what, sizeof what,
                    "these gains are stable at nominal_inertia but make the drive loop of the %s coupled mode "
                    "(%.4g kg along the benchmark: loop gain x%.4g) ",
                    lambda == heaviest ? "heaviest" : "lightest", lambda, ratio);
      throw ConfigError(
          file, node ? node.Mark().line + 1 : 0, std::string("controller.gains.") + name,
          what + why +
              (lambda == heaviest ? "; lower ki (controller.design.integral_ratio)" : "; lower nominal_inertia"));
    }
  }
}

// The machine must be able to hold itself at home with the drive forces every motion is
// checked against (motion_check: max_strut_force, 60 % of the peak): bodies whose weight needs
// more (an overlay with the platform's centre of gravity 10 m off, a mass typo) would fault the
// first enable, and refuse every motion. Gravity and the bodies at rest, no friction.
void check_holding_force(const YAML::Node& doc, const std::string& file, const SystemConfig& s) {
  const Model model = make_model(s.base.machine);
  IkData<double> ik;
  ActuatorSpace as;
  if (inverse_kinematics_checked(model, s.base.machine.home_pose, ik) != KinStatus::ok ||
      as.compute(actuator_jacobian(ik), model.machine.min_jacobian_rcond) != KinStatus::ok)
    return;  // the home pose's own check names that
  const StrutVec f = as.strut_forces(gravity_force(model, ik));
  const double limit = motion_limits_for(model).max_strut_force;
  if (!(limit > 0)) return;
  Eigen::Index j = 0;
  const double worst = f.cwiseAbs().maxCoeff(&j);
  if (worst <= limit && std::isfinite(worst)) return;
  const YAML::Node bodies = doc["machine"]["bodies"];
  char what[256];
  std::snprintf(what, sizeof what,
                "with these bodies the machine cannot hold itself at home: strut %d needs %.6g N against gravity, "
                "more than the %.6g N every motion is allowed (60 %% of the drives' peak force)",
                static_cast<int>(j), worst, limit);
  throw ConfigError(file, bodies ? bodies.Mark().line + 1 : 0, "machine.bodies", what);
}

// The line of a dotted key with indices ("can.drives[2].identity.product_code") in the
// document; 0 when the file does not have it (a default, a derived value).
int line_of_key(const YAML::Node& doc, const std::string& key) {
  if (key.empty()) return 0;
  YAML::Node n = doc;  // rebound with reset() (assignment would write into the document)
  std::size_t pos = 0;
  int line = 0;
  for (int depth = 0; pos < key.size() && depth < 16; ++depth) {
    const std::size_t dot = key.find('.', pos);
    std::string part = key.substr(pos, dot == std::string::npos ? std::string::npos : dot - pos);
    pos = dot == std::string::npos ? key.size() : dot + 1;
    std::size_t index = 0;
    bool indexed = false;
    if (const std::size_t br = part.find('['); br != std::string::npos && part.size() > br + 2 && part.back() == ']') {
      for (std::size_t i = br + 1; i + 1 < part.size(); ++i) {
        if (part[i] < '0' || part[i] > '9' || index > 1'000'000) return 0;
        index = 10 * index + static_cast<std::size_t>(part[i] - '0');
      }
      indexed = true;
      part.resize(br);
    }
    const YAML::Node& here = n;
    if (!here.IsMap() || !here[part]) return 0;
    n.reset(here[part]);
    if (indexed) {
      const YAML::Node& seq = n;
      if (!seq.IsSequence() || index >= seq.size()) return 0;
      n.reset(seq[index]);
    }
    line = n.Mark().is_null() ? 0 : n.Mark().line + 1;
  }
  return line;
}

// Every bus on loopback (the in-process emulated drives and plant, lockstep on the loop's
// cycle) or none: the plant is one machine behind all buses, so some drives real and some
// emulated is no machine at all. Refused at load, so that start-up exits 78 as --check refuses
// it (found when the buses were opened, it was 69, which systemd restarts for ever), at the
// spec of the bus that differs from the rest, the others named.
void refuse_mixed_transports(const YAML::Node& doc, const std::string& file, const canopen::BusLayout& layout) {
  std::vector<std::size_t> loopback, socketcan;
  for (std::size_t b = 0; b < layout.buses.size(); ++b)
    (canopen::parse_bus_spec(layout.buses[b].spec).spec.kind == drivers::BusKind::loopback ? loopback : socketcan)
        .push_back(b);
  if (loopback.empty() || socketcan.empty()) return;
  // The odd one out is the likely edit (a loopback layout with one interface filled in).
  const bool odd_socketcan = socketcan.size() <= loopback.size();
  const std::vector<std::size_t>& odd = odd_socketcan ? socketcan : loopback;
  const std::vector<std::size_t>& rest = odd_socketcan ? loopback : socketcan;
  const auto names = [&](const std::vector<std::size_t>& which) {
    std::string s;
    for (std::size_t i = 0; i < which.size(); ++i)
      s += (i == 0                  ? ""
            : i + 1 == which.size() ? " and "
                                    : ", ") +
           std::string("'") + escaped(layout.buses[which[i]].name) + "' (" + escaped(layout.buses[which[i]].spec) + ")";
    return s;
  };
  const std::string key = "can.buses[" + std::to_string(odd.front()) + "].spec";
  throw ConfigError(file, line_of_key(doc, key), key,
                    "can.buses mix loopback and socketcan: " + names(odd) + (odd.size() == 1 ? " is " : " are ") +
                        (odd_socketcan ? "socketcan" : "loopback") + ", " + names(rest) +
                        (rest.size() == 1 ? " is " : " are ") + (odd_socketcan ? "loopback" : "socketcan") +
                        "; every bus on loopback (the in-process emulated drives and plant) or every bus on "
                        "socketcan (the drives on CAN interfaces)");
}

// An enable walks every drive up the CiA 402 state machine: at most four statusword changes
// (out of fault by the reset edge, ready to switch on, switched on, operation enabled), each
// the answer to a controlword. The drive sends a change in its event TPDO no sooner than the
// TPDO's inhibit time after the last one (status_inhibit_100us, 10 ms by default); the
// controlword goes out at the next cycle and the answer is taken at the one after. On the
// loopback an enable takes 25 to 33 ms so; 0.02 s faulted every enable. Twice the walk is
// the least enable_timeout accepted: a real drive's own transitions take time too.
constexpr int kEnableStatusChanges = 4;
constexpr double kEnableMargin = 2.0;

void check_enable_timeout(const YAML::Node& doc, const std::string& file, const SystemConfig& s) {
  const double period = 1.0 / s.base.control.rate_hz;
  double walk = 0.0;
  std::size_t slowest = 0;
  for (std::size_t j = 0; j < s.can.drives.size(); ++j) {
    const canopen::DriveConfig& d = s.can.drives[j];
    const double inhibit = d.status_tpdo.used() ? 100e-6 * d.status_inhibit_100us : 0.0;
    const double w = kEnableStatusChanges * (std::max(inhibit, period) + 2.0 * period);
    if (w > walk) {
      walk = w;
      slowest = j;
    }
  }
  const double timeout = s.supervision.core.enable_timeout;
  if (timeout >= kEnableMargin * walk) return;
  // The key's line where the file sets it; else the drive's inhibit time is what to change.
  const YAML::Node sup = doc["supervision"];
  const YAML::Node node = sup && sup.IsMap() ? sup["enable_timeout"] : YAML::Node();
  const canopen::DriveConfig& d = s.can.drives[slowest];
  char what[640];
  std::snprintf(what, sizeof what,
                "%.6g s is shorter than an enable can take: every drive walks up to %d statusword changes (fault "
                "reset, ready to switch on, switched on, operation enabled), each sent at most every %.6g ms "
                "(can.drives[%zu].status_inhibit_100us: %u) and answered within 2 cycles of %.6g ms: %.6g ms; "
                "with a margin of %g for the drives' own transitions, at least %.6g s",
                timeout, kEnableStatusChanges, 1e3 * std::max(100e-6 * d.status_inhibit_100us, period), slowest,
                static_cast<unsigned>(d.status_inhibit_100us), 1e3 * period, 1e3 * walk, kEnableMargin,
                kEnableMargin * walk);
  if (node && !node.Mark().is_null()) throw ConfigError(file, node.Mark().line + 1, "supervision.enable_timeout", what);
  const std::string key = "can.drives[" + std::to_string(slowest) + "].status_inhibit_100us";
  throw ConfigError(file, line_of_key(doc, key), key,
                    std::string("supervision.enable_timeout (not set: its default) ") + what);
}

SystemConfig read_system(const YAML::Node& doc, const std::string& file) {
  yaml::MapReader root = yaml::MapReader::document(doc, file);
  SystemConfig s;
  s.base = read_config(root);
  s.plant_nominal = s.base.machine;  // the file's own machine, before any identified overlay
  const double rate = s.base.control.rate_hz;
  const double i_max = s.base.machine.drives.current_limit;
  s.controller = root.section("controller", [&](yaml::MapReader& c) { return parse_controller(c, i_max, rate); });
  if (auto p = root.optional_map("plant")) {
    s.plant = parse_plant(*p, s.base.machine);
    s.faults = parse_faults(*p);
    p->finish();
  }
  if (auto mo = root.optional_map("motion")) {
    if (auto b = mo->optional_map("benchmark")) {
      s.benchmark = parse_benchmark(*b);
      b->finish();
    }
    mo->finish();
  }
  s.supervision.core.period = 1.0 / rate;
  if (auto sv = root.optional_map("supervision")) {
    s.supervision = parse_supervision(*sv, rate);
    sv->finish();
  }
  if (auto fr = root.optional_map("flight_recorder")) {
    // Bounded so that the ring (allocated at start-up, one sample per cycle) stays tens of MB.
    s.flight_recorder.before_s =
        fr->number_or("before_s", s.flight_recorder.before_s, "s", yaml::Range::closed(0.0, 30.0));
    s.flight_recorder.after_s = fr->number_or("after_s", s.flight_recorder.after_s, "s", yaml::Range::closed(0.0, 5.0));
    s.flight_recorder.max_files = static_cast<std::uint32_t>(
        fr->integer_or("max_files", s.flight_recorder.max_files, "", yaml::Range::closed(1, 1000)));
    fr->finish();
  }
  check_encoder_resolution(doc, file, s);
  check_holding_force(doc, file, s);
  check_constant_gain_loops(doc, file, s);
  // The bus section has its own parser (canopen floor), reading the raw node. Required: the
  // in-process emulated drives and plant run only where the file asks for loopback buses.
  if (!root.has("can"))
    root.fail("can",
              "missing; expected the CAN buses (can.buses, each with its spec: \"socketcan:IFNAME\" for "
              "the drives, or \"loopback:NAME\" for the in-process emulated drives and plant, as in "
              "config/palida.yaml)");
  (void)root.map("can");
  s.can = canopen::parse_buses(doc["can"], file);
  refuse_mixed_transports(doc, file, s.can);
  // One drive per strut: the CAN layer takes any count, the machine has six (five drives
  // started, then faulted forward kinematics at the first enable).
  if (s.can.drives.size() != static_cast<std::size_t>(kNumStruts)) {
    const YAML::Node can = doc["can"];
    const int line = can["drives"] ? can["drives"].Mark().line + 1 : root.line_of("can");
    throw ConfigError(file, line, "can.drives",
                      "the machine has " + std::to_string(kNumStruts) + " struts, one drive each; got " +
                          std::to_string(s.can.drives.size()) + " drives");
  }
  check_current_limit(doc, file, s);
  check_enable_timeout(doc, file, s);
  // What commissioning writes of the machine: its peak current as the drives' limits, the
  // cycle as their communication cycle period.
  for (canopen::DriveConfig& d : s.can.drives) d.peak_current = s.base.machine.drives.current_limit;
  s.can.cycle_period_ns = std::llround(1e9 / rate);
  if (const std::string err = canopen::validate_layout(s.can); !err.empty())
    throw ConfigError(file, root.line_of("can"), "can", err);
  for (std::size_t j = 0; j < s.can.drives.size(); ++j) {
    const canopen::CommissioningPlan plan = canopen::build_commissioning_plan(s.can, j);
    if (plan.error.empty()) continue;
    const YAML::Node drives = doc["can"]["drives"];
    const YAML::Node at = drives && drives.IsSequence() && j < drives.size() ? drives[j] : doc["can"];
    // At the key the value came from where the file has it (a rated current, an identity),
    // else at the drive.
    // A key outside the drive's entry (machine.drives.current_limit) is said with the drive.
    const std::string drive = "can.drives[" + std::to_string(j) + "]";
    const std::string what = plan.error_key.empty() || plan.error_key.rfind(drive + ".", 0) == 0
                                 ? plan.error
                                 : drive + " (node " + std::to_string(s.can.drives[j].node_id) + "): " + plan.error;
    if (const int line = line_of_key(doc, plan.error_key); line > 0)
      throw ConfigError(file, line, plan.error_key, what);
    throw ConfigError(file, at.Mark().is_null() ? root.line_of("can") : at.Mark().line + 1,
                      plan.error_key.empty() ? drive : plan.error_key, what);
  }
  root.finish();
  return s;
}

}  // namespace

SystemConfig load_system_config(const std::string& path) {
  return read_system(yaml::parse_text(yaml::read_text_file(path), path), path);
}

bool overlay_key(const std::string& k) {
  auto under = [&](std::string_view prefix) {
    return k.size() > prefix.size() && k.compare(0, prefix.size(), prefix) == 0 && k[prefix.size()] == '.';
  };
  return under("machine.bodies") || under("controller.friction_estimate");
}

namespace {

// Copies the overlay's leaves into `merged` (a clone of the config), refusing keys an overlay
// may not set. The leaves keep their marks: an error found later in one names the overlay's line.
// The overlay's leaves by dotted key, with their lines in the overlay.
using OverlayKeys = std::vector<std::pair<std::string, int>>;
void merge_overlay(const YAML::Node& from, YAML::Node into, const std::string& prefix, const std::string& file,
                   OverlayKeys& keys) {
  std::vector<std::pair<std::string, int>> seen;  // this mapping's keys, for duplicates
  for (const auto& kv : from) {
    const int line = kv.first.Mark().line + 1;
    // A key must be a plain name ("? [a, b]" is YAML, but no key of the config's): as<string>
    // would throw a yaml-cpp exception that names nothing (and aborted pkmd at start-up).
    if (!kv.first.IsScalar())
      throw ConfigError(file, line, prefix,
                        "a key must be a plain name (as in the config file), not a " +
                            std::string(kv.first.IsMap() ? "mapping" : "sequence"));
    const std::string key = kv.first.Scalar();
    const std::string dotted = prefix.empty() ? key : prefix + "." + key;
    // yaml-cpp keeps both of a duplicated key and the merge would take the last one silently;
    // the config refuses duplicates, and so does the overlay.
    for (const auto& [k, l] : seen)
      if (k == key)
        throw ConfigError(file, line, dotted,
                          "given twice (first on line " + std::to_string(l) + "): keep one of them");
    seen.emplace_back(key, line);
    if (prefix.empty() && key == "identified") continue;  // the overlay's own provenance
    const bool section = dotted == "machine" || dotted == "controller" || dotted == "machine.bodies" ||
                         dotted == "controller.friction_estimate";
    if (!section && !overlay_key(dotted))
      throw ConfigError(file, line, dotted,
                        "an overlay sets machine.bodies.* and controller.friction_estimate.* only (what "
                        "identification determines); set this key in the config file itself");
    if (section || (kv.second.IsMap() && into[key] && into[key].IsMap())) {
      if (!kv.second.IsMap()) throw ConfigError(file, line, dotted, "expected a mapping (as in the config file)");
      if (!into[key]) into[key] = YAML::Node(YAML::NodeType::Map);
      merge_overlay(kv.second, into[key], dotted, file, keys);
      continue;
    }
    into[key] = kv.second;
    keys.emplace_back(dotted, line);
  }
}

}  // namespace

SystemConfig read_system_config(const std::string& text, const std::string& name, const std::string& overlay_text,
                                const std::string& overlay_name, YAML::Node* merged_out) {
  SystemConfig own = read_system(yaml::parse_text(text, name), name);  // alone valid: it is the plant's machine
  const YAML::Node overlay = yaml::parse_text(overlay_text, overlay_name);
  // A second parse to merge into (YAML::Clone would lose every line number of the config).
  YAML::Node merged = yaml::parse_text(text, name);
  if (!overlay.IsMap() && !overlay.IsNull())
    throw ConfigError(overlay_name, overlay.Mark().line + 1, "", "an overlay is a YAML mapping");
  OverlayKeys keys;
  if (overlay.IsMap()) merge_overlay(overlay, merged, "", overlay_name, keys);
  // An overlay that sets nothing (truncated by a full disk, or a placeholder): refused rather
  // than silently leaving the config's values in effect under the overlay's name.
  if (keys.empty())
    throw ConfigError(overlay_name, 0, "",
                      "sets no value (no machine.bodies.* or controller.friction_estimate.* key): an overlay "
                      "that identifies nothing is refused; run without --overlay for the config's own values");
  try {
    SystemConfig s = read_system(merged, name);
    s.plant_nominal = own.plant_nominal;
    s.overlay = overlay_name;
    if (merged_out) *merged_out = merged;
    return s;
  } catch (const ConfigError& e) {
    // A key the overlay set (or one inside a mapping it set) is the overlay's error.
    // (Its line is the overlay's: the merged document's key nodes are the config's.)
    for (const auto& [k, line] : keys)
      if (e.key() == k || e.key().rfind(k + ".", 0) == 0 || e.key().rfind(k + "[", 0) == 0)
        throw ConfigError(overlay_name, line, e.key(), e.detail());
    // An error about a whole section the overlay set values in (machine.bodies: the machine
    // cannot hold itself with them) is the overlay's too, at its first such value.
    for (const auto& [k, line] : keys)
      if (!e.key().empty() && k.rfind(e.key() + ".", 0) == 0)
        throw ConfigError(overlay_name, line, e.key(), e.detail());
    // The gains' stability on the machine's modal inertias: with the overlay's bodies, those
    // inertias are the overlay's doing (a mass or a centre of gravity far off).
    if (e.key().rfind("controller.gains.", 0) == 0)
      for (const auto& [k, line] : keys)
        if (k.rfind("machine.bodies.", 0) == 0)
          throw ConfigError(overlay_name, line, k,
                            e.detail() + " (the config's " + e.key() + " on the modal inertias these bodies give)");
    throw ConfigError(e.file(), e.line(), e.key(), e.detail() + " (with the overlay " + overlay_name + ")");
  }
}

SystemConfig load_system_config(const std::string& path, const std::string& overlay_path) {
  const std::string text = yaml::read_text_file(path);
  if (overlay_path.empty()) return read_system(yaml::parse_text(text, path), path);
  return read_system_config(text, path, yaml::read_text_file(overlay_path, "the overlay"), overlay_path);
}

SystemConfig parse_system_config(const std::string& text, const std::string& name) {
  return read_system(yaml::parse_text(text, name), name);
}

SystemConfig read_system_config(const YAML::Node& doc, const std::string& name) { return read_system(doc, name); }

sim::SimOptions closed_loop_options(const SystemConfig& cfg, ControlMode mode) {
  sim::SimOptions o;
  o.mode = mode;
  o.gains = cfg.controller.gains;
  o.limits = cfg.controller.limits;
  o.plant = cfg.plant;
  o.circle = cfg.benchmark;
  o.rate_hz = cfg.base.control.rate_hz;
  o.plant_nominal = cfg.plant_nominal;  // the physical machine, whatever the controller believes
  return o;
}

}  // namespace pkmd
