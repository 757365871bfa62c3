// SPDX-License-Identifier: Apache-2.0
// pkm-model: the model core from the command line. Mass matrix, inverse dynamics, operation
// counts and the effective-inertia path, for checking the model against other tools and for
// the README's headline figures.
#include <CLI/CLI.hpp>
#include <sstream>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "pkmd/common/escaped.hpp"
#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/dynamics/opcount_report.hpp"
#include "pkmd/model/config.hpp"
#include "pkmd/exit_codes.hpp"
#include "plot.hpp"
#include "tool_support.hpp"

namespace {

using namespace pkmd;
using nlohmann::json;

// Twist and acceleration: far beyond any hexapod, yet small enough that the velocity-squared
// terms stay finite (at 1e300 they overflow to nan).
constexpr std::array<const char*, 6> kTwistNames = {"VX", "VY", "VZ", "WX", "WY", "WZ"};
constexpr std::array<double, 6> kTwistLimits = {100, 100, 100, 100, 100, 100};  // [m/s, rad/s]
constexpr std::array<const char*, 6> kTwistUnits = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"};
constexpr std::array<const char*, 6> kAccelNames = {"AX", "AY", "AZ", "BX", "BY", "BZ"};
constexpr std::array<double, 6> kAccelLimits = {1e4, 1e4, 1e4, 1e4, 1e4, 1e4};  // [m/s^2, rad/s^2]
constexpr std::array<const char*, 6> kAccelUnits = {"m/s^2", "m/s^2", "m/s^2", "rad/s^2", "rad/s^2", "rad/s^2"};
constexpr const char* kPoseHelp = "X Y Z A B C [m, rad]; |X|, |Y|, |Z| <= 10 m, |A|, |B|, |C| <= pi";

// Exit codes, stated in --help (docs/exit-codes.md).
constexpr int kExitPose = exit_code::failed;         // the pose is unreachable or singular
constexpr int kExitOutput = exit_code::cant_create;  // --csv or --png cannot be created or written

json to_json(const Mat6& m) {
  json rows = json::array();
  for (int i = 0; i < 6; ++i) {
    json row = json::array();
    for (int c = 0; c < 6; ++c) row.push_back(m(i, c));
    rows.push_back(row);
  }
  return rows;
}
json to_json(const Vec6& v) {
  json a = json::array();
  for (int i = 0; i < 6; ++i) a.push_back(v(i));
  return a;
}

struct Loaded {
  Model model;
};

Model load_model(const std::string& path) {
  if (path.empty()) return make_model(default_machine());
  return make_model(load_config(path).machine);
}

// IK, checks and J_q factorisation for a commanded pose; prints why and exits when refused.
struct PoseState {
  IkData<double> ik;
  Mat6 Jq;
  ActuatorSpace as;
};

int prepare_pose(const Model& model, const std::vector<double>& p, PoseState& st) {
  Pose pose;
  for (int i = 0; i < 6; ++i) pose(i) = p[i];
  KinStatus s = inverse_kinematics_checked(model, pose, st.ik);
  if (s == KinStatus::ok) {
    st.Jq = actuator_jacobian(st.ik);
    s = st.as.compute(st.Jq, model.machine.min_jacobian_rcond);
  }
  if (s != KinStatus::ok) {
    std::cerr << "pkm-model: pose [" << pose.transpose() << "] refused: " << to_string(s);
    if (s == KinStatus::stroke_below_min || s == KinStatus::stroke_above_max)
      std::cerr << " (q = [" << st.ik.q.transpose() << "] m, limits [" << model.machine.stroke_min << ", "
                << model.machine.stroke_max << "] m)";
    if (s == KinStatus::jacobian_singular) std::cerr << " (rcond " << st.as.rcond() << ")";
    std::cerr << "\n";
    return kExitPose;
  }
  return 0;
}

void print_matrix(const char* name, const Mat6& m) {
  std::printf("%s =\n", name);
  for (int i = 0; i < 6; ++i) {
    for (int c = 0; c < 6; ++c) std::printf(" %11.5f", m(i, c));
    std::printf("\n");
  }
}

// Poses on the benchmark circle of model.md: 0.15 m radius about home, plane inclined 45°
// about the base x-axis, orientation constant. phi [rad] is the angle on the circle.
Pose circle_pose(const Model& model, double phi) {
  const double r = 0.15, incl = std::numbers::pi / 4;
  Pose p = model.machine.home_pose;
  p(0) += r * std::cos(phi);
  p(1) += r * std::sin(phi) * std::cos(incl);
  p(2) += r * std::sin(phi) * std::sin(incl);
  return p;
}

void print_opcount_table(const char* title, const OpReport& rep) {
  std::printf("%s\n  %-32s %7s %7s %7s %7s %7s %9s\n", title, "stage", "+/-", "x", "/", "sqrt", "trig", "+,x,/");
  for (const auto& s : rep.stages)
    std::printf("  %-32s %7lu %7lu %7lu %7lu %7lu %9lu\n", s.name.c_str(), s.counts.add, s.counts.mul, s.counts.div,
                s.counts.sqrt, s.counts.trig, s.counts.arithmetic());
  const auto& t = rep.total;
  std::printf("  %-32s %7lu %7lu %7lu %7lu %7lu %9lu\n", "total", t.add, t.mul, t.div, t.sqrt, t.trig, t.arithmetic());
}

json opcount_json(const OpReport& rep) {
  auto one = [](const std::string& name, const OpCounts& c) {
    return json{{"name", name}, {"add", c.add}, {"mul", c.mul}, {"div", c.div}, {"sqrt", c.sqrt}, {"trig", c.trig}};
  };
  json stages = json::array();
  for (const auto& s : rep.stages) stages.push_back(one(s.name, s.counts));
  json total = one("total", rep.total);
  total.erase("name");
  return {{"stages", stages}, {"total", total}};
}

struct InertiaPath {
  std::vector<double> phi;
  std::vector<StrutVec> inertia;
};

int inertia_path(const Model& model, int samples, InertiaPath& out) {
  PoseState st;
  Mat6 M;
  for (int i = 0; i <= samples; ++i) {
    const double phi = 2 * std::numbers::pi * i / samples;
    const Pose p = circle_pose(model, phi);
    std::vector<double> pv(p.data(), p.data() + 6);
    if (int rc = prepare_pose(model, pv, st)) return rc;
    mass_matrix(model, st.ik, M);
    out.phi.push_back(phi);
    out.inertia.push_back(effective_inertias(st.as.mass_matrix(M)));
  }
  return 0;
}

StrutVec variation(const InertiaPath& path) {  // (max - min) / min per drive
  StrutVec lo = StrutVec::Constant(1e300), hi = StrutVec::Constant(-1e300);
  for (const auto& v : path.inertia) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  return (hi - lo).cwiseQuotient(lo);
}

}  // namespace

int model_tool(int argc, char** argv) {
  CLI::App app{
      "pkm-model: the hexapod model of pkmd (kinematics, chain-decomposition mass matrix, inverse dynamics).\n"
      "Units SI, angles in rad; pose = X Y Z A B C with R = Rz(C) Ry(B) Rx(A); twist and acceleration in\n"
      "the base frame (v_E, omega_E). Without --config the embedded default machine is used."};
  tools::add_version_flag(app, "pkm-model");
  tools::set_footer(app, "",
                    {{exit_code::ok, "ok"},
                     {kExitPose, "the pose is unreachable or singular, or another failure (the message says which)"},
                     {exit_code::usage, "usage: an unknown command or option, a value out of range"},
                     {exit_code::no_input, "the config cannot be read"},
                     {exit_code::software, "internal error"},
                     {kExitOutput, "--csv or --png cannot be created or written, or they name one file, or the config"},
                     {exit_code::config, "invalid config (file, line and key named)"}});
  app.require_subcommand(1);
  std::string config;
  bool as_json = false;
  std::vector<double> pose, twist, accel;

  auto add_common = [&](CLI::App* sub) {
    sub->add_option("--config", config, "machine config YAML (default: the embedded default machine)")
        ->check(tools::a_path());
    sub->add_flag("--json", as_json, "print JSON instead of text");
  };
  auto pose_option = [&](CLI::App* sub, const char* help) {
    auto* o = sub->add_option("--pose", pose, help)->expected(6);
    tools::finite_each(o, tools::kPoseNames, tools::kPoseLimits, tools::kPoseUnits);
    return o;
  };
  auto* mm = app.add_subcommand("mass-matrix", "q, J_q, M (theta_dot coordinates) and M_q at a pose");
  add_common(mm);
  pose_option(mm, kPoseHelp)->required();

  auto* id = app.add_subcommand("inverse-dynamics", "generalised force Q and strut forces f = J_q^-T Q");
  add_common(id);
  pose_option(id, kPoseHelp)->required();
  tools::finite_each(id->add_option("--twist", twist, "VX VY VZ WX WY WZ [m/s, rad/s], base frame, each within +-100")
                         ->expected(6)
                         ->required(),
                     kTwistNames, kTwistLimits, kTwistUnits);
  tools::finite_each(
      id->add_option("--accel", accel, "AX AY AZ BX BY BZ [m/s^2, rad/s^2], base frame, each within +-1e4")
          ->expected(6)
          ->required(),
      kAccelNames, kAccelLimits, kAccelUnits);

  auto* oc = app.add_subcommand("opcount", "operation counts of pose -> M, chain method vs direct (Table 1)");
  add_common(oc);
  pose_option(oc, "pose to count at (default: home; limits as for mass-matrix); counts do not depend on it");

  std::string csv = "inertia-path.csv", png = "inertia-path.png";
  int samples = 360;
  auto* ip = app.add_subcommand("inertia-path", "effective drive inertias along the benchmark circle (Fig. 5)");
  add_common(ip);
  ip->add_option("--csv", csv,
                 "CSV output; an existing regular file of the name is replaced (never the config, a symbolic\n"
                 "link or anything that is not a regular file)")
      ->capture_default_str()
      ->check(tools::a_path());
  ip->add_option("--png", png, "PNG plot output (needs gnuplot); an existing regular file is replaced, as --csv")
      ->capture_default_str()
      ->check(tools::a_path());
  ip->add_option("--samples", samples, "points on the circle")->capture_default_str()->check(CLI::Range(8, 100000));

  auto* sm = app.add_subcommand("summary", "headline figures: op counts, M at home, inertia variation");
  add_common(sm);

  if (const auto rc = tools::parse_command_line(app, argc, argv)) return *rc;

  tools::note_input(config, "--config");
  Model model;
  try {
    model = load_model(config);
  } catch (const ConfigError& e) {
    const int rc = exit_code::for_config_error({e.file(), config});
    std::cerr << "pkm-model: " << (rc == exit_code::no_input ? "cannot read the config: " : "invalid config: ")
              << e.what() << "\n";
    return rc;
  }

  if (*mm) {
    PoseState st;
    if (int rc = prepare_pose(model, pose, st)) return rc;
    Mat6 M;
    mass_matrix(model, st.ik, M);
    const Mat6 Mq = st.as.mass_matrix(M);
    if (as_json) {
      std::cout << tools::json_line(
                       {{"q", to_json(st.ik.q)}, {"Jq", to_json(st.Jq)}, {"M", to_json(M)}, {"Mq", to_json(Mq)}})
                << "\n";
    } else {
      std::printf("q [m] = ");
      for (int j = 0; j < 6; ++j) std::printf(" %.6f", st.ik.q(j));
      std::printf("\n");
      print_matrix("J_q", st.Jq);
      print_matrix("M [kg, kg m, kg m^2]", M);
      print_matrix("M_q [kg]", Mq);
    }
    return 0;
  }
  if (*id) {
    PoseState st;
    if (int rc = prepare_pose(model, pose, st)) return rc;
    Twist tw;
    Vec6 acc;
    for (int i = 0; i < 6; ++i) {
      tw(i) = twist[i];
      acc(i) = accel[i];
    }
    const Vec6 Q = inverse_dynamics(model, st.ik, tw, acc);
    const StrutVec f = st.as.strut_forces(Q);
    if (!Q.allFinite() || !f.allFinite()) {  // the option ranges should make this unreachable
      std::cerr << "pkm-model: inverse dynamics gave a non-finite result; refused\n";
      return 1;
    }
    if (as_json) {
      std::cout << tools::json_line({{"Q", to_json(Q)}, {"f", to_json(f)}}) << "\n";
    } else {
      std::printf("Q [N, N m] =");
      for (int i = 0; i < 6; ++i) std::printf(" %.4f", Q(i));
      std::printf("\nf [N]      =");
      for (int i = 0; i < 6; ++i) std::printf(" %.4f", f(i));
      std::printf("\n");
    }
    return 0;
  }
  if (*oc) {
    Pose p = model.machine.home_pose;
    if (!pose.empty())
      for (int i = 0; i < 6; ++i) p(i) = pose[i];
    const OpReport chain = chain_method_opcount(model, p), direct = direct_method_opcount(model, p);
    if (as_json) {
      json j = opcount_json(chain);
      j["direct"] = opcount_json(direct);
      std::cout << tools::json_line(j) << "\n";
    } else {
      print_opcount_table("Chain-decomposition method (paper eqs. 5-7), pose -> M:", chain);
      print_opcount_table("Direct method (paper eq. 1 over 19 bodies), pose -> M:", direct);
      std::printf("Paper's Table 1 for comparison: 699 +/-, 761 x/÷, 1460 in all.\n");
    }
    return 0;
  }
  if (*ip) {
    // Both outputs before the work, and gnuplot not blamed for a missing directory; neither
    // the config nor each other (the PNG replaced the CSV gnuplot was to read: both gone).
    for (const auto& [opt, path] : {std::pair{"--csv", csv}, std::pair{"--png", png}}) {
      if (std::string why = tools::check_output_file(path); !why.empty()) {
        std::cerr << "pkm-model: " << opt << " " << escaped(path) << ": " << why << "\n";
        return kExitOutput;
      }
    }
    if (const std::string why = tools::planned_outputs_error({{csv, "--csv"}, {png, "--png"}}); !why.empty()) {
      std::cerr << "pkm-model: " << why << "\n";
      return kExitOutput;
    }
    InertiaPath path;
    if (int rc = inertia_path(model, samples, path)) return rc;
    // Built in memory, written as a new file (a planted symlink is refused, never followed).
    std::ostringstream f;
    f << "phi_rad,m1_kg,m2_kg,m3_kg,m4_kg,m5_kg,m6_kg\n";
    for (std::size_t i = 0; i < path.phi.size(); ++i) {
      f << path.phi[i];
      for (int j = 0; j < 6; ++j) f << "," << path.inertia[i](j);
      f << "\n";
    }
    if (const std::string why = tools::write_output_file(csv, f.str()); !why.empty()) {
      std::cerr << "pkm-model: " << escaped(csv) << ": " << why << "\n";
      return kExitOutput;
    }
    const StrutVec var = variation(path);
    if (!as_json) {
      std::printf("wrote %s; effective inertia variation (max-min)/min per drive:", csv.c_str());
      for (int j = 0; j < 6; ++j) std::printf(" %.0f%%", 100 * var(j));
      std::printf("\n");
    }
    tools::Figure fig{png,
                      csv,
                      "Effective drive inertia along the benchmark circle (cf. paper Fig. 5)",
                      "angle on the circle [rad]",
                      "(M_q)_jj [kg]",
                      1,
                      {}};
    for (int j = 0; j < 6; ++j) fig.series.push_back({"drive " + std::to_string(j + 1), j + 2, ""});
    if (std::string err = tools::draw(fig); !err.empty()) {
      std::cerr << "pkm-model: no plot: " << err << " (the CSV is in " << escaped(csv) << ")\n";
      return 1;
    }
    if (as_json)
      std::cout << tools::json_line(
                       {{"csv", csv}, {"png", png}, {"samples", samples}, {"inertia_variation", to_json(var)}})
                << "\n";
    else
      std::printf("wrote %s\n", png.c_str());
    return 0;
  }
  if (*sm) {
    const OpReport chain = chain_method_opcount(model, model.machine.home_pose);
    const OpReport direct = direct_method_opcount(model, model.machine.home_pose);
    PoseState st;
    std::vector<double> home(model.machine.home_pose.data(), model.machine.home_pose.data() + 6);
    if (int rc = prepare_pose(model, home, st)) return rc;
    Mat6 M;
    mass_matrix(model, st.ik, M);
    InertiaPath path;
    if (int rc = inertia_path(model, 360, path)) return rc;
    const StrutVec var = variation(path);
    if (as_json) {
      json j = opcount_json(chain);
      j["direct"] = opcount_json(direct);
      std::cout << tools::json_line(
                       {{"opcount", j},
                        {"home", {{"q", to_json(st.ik.q)}, {"rcond_jq", st.as.rcond()}, {"M", to_json(M)}}},
                        {"inertia_variation", to_json(var)}})
                << "\n";
      return 0;
    }
    print_opcount_table("Operation counts, chain-decomposition method, pose -> M:", chain);
    std::printf("  direct method (eq. 1, 19 bodies): %lu +,x,/ (%.1fx the chain method)\n\n", direct.total.arithmetic(),
                static_cast<double>(direct.total.arithmetic()) / static_cast<double>(chain.total.arithmetic()));
    std::printf("At home: q = [%.4f .. %.4f] m, rcond(J_q) = %.4f\n", st.ik.q.minCoeff(), st.ik.q.maxCoeff(),
                st.as.rcond());
    print_matrix("M at home [kg, kg m, kg m^2]", M);
    std::printf("\nEffective inertia variation along the benchmark circle (paper: about 60 %%):");
    for (int j = 0; j < 6; ++j) std::printf(" %.0f%%", 100 * var(j));
    std::printf("\n");
    return 0;
  }
  return 1;
}

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkm-model", [&] { return model_tool(argc, argv); });
}
