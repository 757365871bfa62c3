// SPDX-License-Identifier: Apache-2.0
// pkm-sim: the paper's experiment (section 5) in simulated time. The controller the daemon
// runs, stepped against the plant (truth = the config's machine plus its `plant:` errors),
// on the approach + benchmark circle, or on a trajectory file; deterministic, as fast as it
// computes. --record writes the run as pkmd's recorder does (identification data).
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "pkmd/common/escaped.hpp"
#include "pkmd/control/motion_check.hpp"
#include "pkmd/control/recording_format.hpp"
#include "pkmd/control/trajectory_file.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/sim/closed_loop.hpp"
#include "pkmd/sim/error_budget.hpp"
#include "pkmd/system/system_config.hpp"
#include "default_paths.hpp"
#include "pkmd/exit_codes.hpp"
#include "plot.hpp"
#include "tool_support.hpp"

namespace {
using namespace pkmd;
using nlohmann::json;

// Exit codes, stated in --help (docs/exit-codes.md).
constexpr int kExitFault = exit_code::failed;        // a run faulted (reported in the output), or another failure
constexpr int kExitUsage = exit_code::usage;         // options that do not go together
constexpr int kExitOutput = exit_code::cant_create;  // an output file or directory cannot be created or written

// A trajectory file refused: 66 when it cannot be read at all, else 1 (its content; the
// message says why).
int trajectory_exit(const std::string& path) {
  return exit_code::readable_regular_file(path) ? exit_code::failed : exit_code::no_input;
}

// The figures of --plot, in its directory.
constexpr std::array<const char*, 3> kFigureNames = {"fig5-effective-inertia.png", "fig6-pid-vs-decoupled.png",
                                                     "fig7-feedforward-vs-decoupled.png"};

// A trajectory file must start this close to home [m]: the simulated machine starts there and
// pkm-sim plays the file without an approach.
constexpr double kHomeTolerance = 10e-6;

sim::SimOptions options_from(const SystemConfig& cfg, ControlMode mode, bool record) {
  sim::SimOptions o = closed_loop_options(cfg, mode);
  o.record = record;
  return o;
}

// The controller's model and the run's options: the config's parameters, or (exact) the
// plant's truth itself, the best any identification could give.
struct Loop {
  Machine controller;
  sim::SimOptions options;
};
Loop loop_for(const SystemConfig& cfg, ControlMode mode, bool record, bool exact) {
  Loop l{cfg.base.machine, options_from(cfg, mode, record)};
  if (exact) l.controller = sim::exact_controller(cfg.base.machine, l.options);
  return l;
}

// The file as pkmd would run it from home, or why not: pkmd's limits for the file and for the
// motion check, and its first pose at home (pkm-sim has no approach).
Expected<TrajectoryFile> load_trajectory(const Machine& controller, const std::string& path) {
  const Model model = make_model(controller);
  const MotionLimits limits = motion_limits_for(model);
  FileLimits file_limits;
  file_limits.max_duration = limits.max_duration;
  auto f = TrajectoryFile::load(model, path, file_limits);
  if (!f) return Expected<TrajectoryFile>::failure(f.error());
  TrajectorySample first, home;
  f->sample(0.0, first);
  set_at_rest(model, controller.home_pose, home);
  const double dr = (first.pose.head<3>() - home.pose.head<3>()).norm();
  const double dq = (first.q - home.q).cwiseAbs().maxCoeff();
  if (!(dr <= kHomeTolerance && dq <= kHomeTolerance)) {
    char why[320];
    std::snprintf(why, sizeof why,
                  "%s: does not start at the home pose: its first row is %.1f um from it (TCP), a strut %.1f um; "
                  "pkm-sim starts the machine at home and plays the file without an approach (within %.0f um)",
                  path.c_str(), dr * 1e6, dq * 1e6, kHomeTolerance * 1e6);
    return Expected<TrajectoryFile>::failure(why);
  }
  const MotionCheckResult chk = check_motion(model, *f, limits);
  if (!chk.ok()) return Expected<TrajectoryFile>::failure(path + ": refused by the motion check: " + chk.message);
  return f;
}

// The recording file (or the truth overlay: `noun` says which), created new: an existing file
// or a symlink is refused, as pkmd's recorder refuses them (never overwritten, never followed).
// -1 and `why` on refusal.
int create_recording(const std::string& path, std::string& why, const char* noun = "a recording") {
  if (why = tools::output_name_error(path); !why.empty()) return -1;
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd >= 0) return fd;
  const int e = errno;
  struct stat st {};
  if (e == EEXIST && ::lstat(path.c_str(), &st) == 0) {
    why = S_ISLNK(st.st_mode) ? std::string("it is a symbolic link (") + noun + " never follows one)"
          : S_ISREG(st.st_mode)
              ? std::string("the file exists (") + noun + " never overwrites a file: choose a new name)"
              : std::string("it exists and is ") + pkmd::file_kind(st.st_mode) + " (" + noun + " is a new file)";
  } else {
    why = std::strerror(e);
  }
  return -1;
}

// The ways pkm-sim runs, each with the options it takes: one given that the way would not use
// is refused (it was accepted and ignored: --design --csv wrote no CSV, --compare --mode pid
// ran every mode). The first way given wins, as the code below runs them; the plain run (one
// mode or --compare) takes the rest.
struct Way {
  const char* flag;
  const char* does;
  std::vector<std::string> takes;
};
const std::vector<Way>& ways() {
  static const std::vector<Way> w = {
      {"--truth-overlay", "writes the plant's truth as an overlay and exits", {"--config", "--json"}},
      {"--compare-parameters",
       "runs one mode with the config's, the overlay's and the exact parameters, and writes nothing",
       {"--config", "--overlay", "--mode", "--trajectory", "--current-noise", "--json"}},
      {"--design", "prints the design rule's gains and the loop margins only", {"--config", "--json"}},
      {"--budget",
       "runs the benchmark once per effect and writes no trace",
       {"--config", "--overlay", "--mode", "--current-noise", "--json", "--controller-params"}},
  };
  return w;
}

// "" or why the options given do not go together (a usage error).
std::string ways_error(const CLI::App& app) {
  const Way* way = nullptr;
  for (const Way& w : ways())
    if (app.count(w.flag) > 0) {
      way = &w;
      break;
    }
  for (const CLI::Option* o : app.get_options()) {
    if (o->count() == 0 || o->get_lnames().empty()) continue;
    const std::string name = "--" + o->get_lnames().front();
    if (name == "--help" || name == "--version") continue;
    if (way == nullptr) {
      if (name == "--mode" && app.count("--compare") > 0)
        return "--mode does nothing with --compare, which runs every mode (leave out one of them)";
      continue;
    }
    if (name == way->flag) continue;
    if (std::find(way->takes.begin(), way->takes.end(), name) == way->takes.end())
      return name + " does nothing with " + way->flag + ", which " + way->does + " (leave out one of them)";
  }
  return {};
}

// Writes all of `data`; false (and errno) on an error.
bool write_all(int fd, std::string_view data) {
  while (!data.empty()) {
    const ssize_t n = ::write(fd, data.data(), data.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data.remove_prefix(static_cast<std::size_t>(n));
  }
  return true;
}

json result_json(const sim::SimResult& r) {
  json j{{"mode", to_string(r.mode)}};
  json rms = json::array(), mx = json::array(), cur = json::array();
  for (int i = 0; i < kNumStruts; ++i) {
    rms.push_back(r.rms_error(i) * 1e6);
    mx.push_back(r.max_error(i) * 1e6);
    cur.push_back(r.max_current(i));
  }
  j["rms_error_um"] = rms;
  j["max_error_um"] = mx;
  j["max_current_a"] = cur;
  j["faults"] = r.faults;
  j["duration_s"] = r.duration;
  j["cycles"] = r.cycles;            // of the motion and settling (the error statistics')
  j["hold_cycles"] = r.hold_cycles;  // holding home before it (recorded, not counted)
  return j;
}

void print_result(const sim::SimResult& r) {
  std::printf("%-12s", to_string(r.mode));
  std::printf(" rms [um]");
  for (int i = 0; i < kNumStruts; ++i) std::printf(" %7.1f", r.rms_error(i) * 1e6);
  std::printf("   max [um]");
  for (int i = 0; i < kNumStruts; ++i) std::printf(" %7.1f", r.max_error(i) * 1e6);
  std::printf("   I_max %5.2f A   %s\n", r.max_current.maxCoeff(),
              r.faults.empty() ? "no faults" : r.faults[0].c_str());
}

void print_table(const std::vector<sim::SimResult>& runs, const std::string& motion) {
  std::printf("Tracking error per drive on %s:\n", motion.c_str());
  std::printf("%-12s %-8s", "mode", "");
  for (int i = 0; i < kNumStruts; ++i) std::printf("  drive %d", i + 1);
  std::printf("  sum|max\n");  // RMS rows: the sum (the paper's comparison); max rows: the largest
  for (const auto& r : runs) {
    for (int k = 0; k < 2; ++k) {
      const StrutVec& v = k == 0 ? r.rms_error : r.max_error;
      std::printf("%-12s %-8s", k == 0 ? to_string(r.mode) : "", k == 0 ? "RMS um" : "max um");
      for (int i = 0; i < kNumStruts; ++i) std::printf(" %8.1f", v(i) * 1e6);
      std::printf(" %8.1f\n", (k == 0 ? v.sum() : v.maxCoeff()) * 1e6);
    }
    std::printf("%-12s %-8s %s; max current %.2f A\n", "", "", r.faults.empty() ? "fault-free" : r.faults[0].c_str(),
                r.max_current.maxCoeff());
  }
}

// Built in memory, written as a new file (a symlink planted after the check is refused, never
// followed). "" or why not.
std::string write_trace_csv(const std::string& path, const std::vector<sim::SimResult>& runs) {
  std::ostringstream f;
  f << "t_s,speed_mps";
  for (const auto& r : runs)
    for (int i = 0; i < kNumStruts; ++i) f << "," << to_string(r.mode) << "_e" << i + 1 << "_um";
  for (int i = 0; i < kNumStruts; ++i) f << ",inertia" << i + 1 << "_kg";
  for (int i = 0; i < kNumStruts; ++i) f << ",current" << i + 1 << "_a";
  f << "\n";
  std::size_t n = runs[0].trace.size();
  for (const auto& r : runs) n = std::min(n, r.trace.size());
  for (std::size_t k = 0; k < n; ++k) {
    const auto& p0 = runs.back().trace[k];
    f << p0.t << "," << p0.path_speed;
    for (const auto& r : runs)
      for (int i = 0; i < kNumStruts; ++i) f << "," << r.trace[k].error(i) * 1e6;
    for (int i = 0; i < kNumStruts; ++i) f << "," << p0.inertia(i);
    for (int i = 0; i < kNumStruts; ++i) f << "," << p0.current(i);
    f << "\n";
  }
  return tools::write_output_file(path, f.str());
}

// The budget as a table: each row's figures for this controller and the previous one, and
// the ratio to the row "none" (what is left of the error with that effect off).
void print_budget(ControlMode mode, const std::vector<sim::BudgetLine>& lines) {
  const sim::BudgetLine& base = lines.front();
  std::printf("Error budget of mode %s on the benchmark: RMS error summed over the drives and the largest error,\n",
              to_string(mode));
  std::printf("with one effect switched off per row (ratio: to the first row of the same controller).\n");
  std::printf("%-58s %26s   %26s\n", "", "this controller", "previous controller");
  std::printf("%-58s %9s %6s %9s %6s   %9s %6s %9s %6s\n", "switched off", "RMS um", "ratio", "max um", "ratio",
              "RMS um", "ratio", "max um", "ratio");
  const auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  for (const sim::BudgetLine& l : lines) {
    const char* what = sim::kBudgetEffects[static_cast<std::size_t>(l.effect)].what;
    if (!l.current.unavailable.empty() || !l.previous.unavailable.empty()) {
      std::printf("%-58s %s\n", what,
                  (!l.current.unavailable.empty() ? "this controller: " + l.current.unavailable
                                                  : "previous controller: " + l.previous.unavailable)
                      .c_str());
      continue;
    }
    std::printf("%-58s %9.1f %6.2f %9.1f %6.2f   %9.1f %6.2f %9.1f %6.2f%s\n", what, l.current.rms_sum * 1e6,
                ratio(l.current.rms_sum, base.current.rms_sum), l.current.max * 1e6,
                ratio(l.current.max, base.current.max), l.previous.rms_sum * 1e6,
                ratio(l.previous.rms_sum, base.previous.rms_sum), l.previous.max * 1e6,
                ratio(l.previous.max, base.previous.max), l.current.faulted || l.previous.faulted ? "  (faulted)" : "");
  }
  std::printf("this controller / previous, as configured: RMS %.3f, max %.3f\n",
              ratio(base.current.rms_sum, base.previous.rms_sum), ratio(base.current.max, base.previous.max));
}

json budget_json(ControlMode mode, const std::vector<sim::BudgetLine>& lines) {
  json rows = json::array();
  for (const sim::BudgetLine& l : lines) {
    const auto fig = [](const sim::BudgetFigures& f) {
      if (!f.unavailable.empty()) return json{{"unavailable", f.unavailable}};
      return json{{"rms_sum_um", f.rms_sum * 1e6}, {"max_um", f.max * 1e6}, {"faulted", f.faulted}};
    };
    rows.push_back({{"effect", sim::kBudgetEffects[static_cast<std::size_t>(l.effect)].name},
                    {"current", fig(l.current)},
                    {"previous", fig(l.previous)}});
  }
  return json{{"mode", to_string(mode)}, {"budget", rows}};
}

// The plant's truth as an overlay (the bodies with the payload merged, the friction per drive):
// pkmd --overlay on it runs the controller on the exact parameters through the whole daemon, the
// floor identification aims for.
std::string truth_overlay(const SystemConfig& cfg) {
  const Machine t = sim::truth_machine(cfg.plant_nominal, cfg.plant);
  const sim::DriveTruth d = sim::truth_drives(cfg.plant_nominal, cfg.plant);
  std::string y =
      "# The simulated plant's truth (pkm-sim --truth-overlay): what a perfect identification would give.\n"
      "# An overlay of the config (pkmd --overlay): machine.bodies and controller.friction_estimate.\n"
      "identified: {from: plant truth}\nmachine:\n  bodies:\n";
  const auto v3 = [](const Vec3& v) {
    std::string s = "[";
    for (int i = 0; i < 3; ++i) {
      if (i) s += ", ";
      recording::append(s, v(i));
    }
    return s + "]";
  };
  const auto num = [](double x) {
    std::string s;
    recording::append(s, x);
    return s;
  };
  y += "    platform: {mass: " + num(t.platform.mass) + ", com: " + v3(t.platform.com) +
       ", inertia: " + v3(t.platform.inertia) + ", inertia_products: " + v3(t.platform.products) + "}\n";
  y += "    ring: {mass: " + num(t.ring.mass) + ", inertia: " + v3(t.ring.inertia) + "}\n";
  y += "    stator: {mass: " + num(t.stator.mass) + ", com_from_base_joint: " + num(t.stator.com_from_base_joint) +
       ", inertia: " + v3(t.stator.inertia) + "}\n";
  y += "    slider: {mass: " + num(t.slider.mass) +
       ", com_from_platform_joint: " + num(t.slider.com_from_platform_joint) + ", inertia: " + v3(t.slider.inertia) +
       "}\n";
  const auto six = [&](const StrutVec& v) {
    std::string s = "[";
    for (int i = 0; i < kNumStruts; ++i) s += (i ? ", " : "") + num(v(i));
    return s + "]";
  };
  y += "controller:\n  friction_estimate:\n    coulomb: " + six(d.coulomb) + "\n    viscous: " + six(d.viscous) + "\n";
  return y;
}

// --design as JSON: the rule's inputs, its gains per mode, the configured gains' margins.
json design_json(const SystemConfig& cfg) {
  const LoopDesign& d = cfg.controller.design;
  json rule = json::array(), configured = json::array();
  for (const ControlModeRow& row : kControlModes) {
    const double ratio = cfg.controller.integral_ratio_of(row.mode);
    const PidGains g = design_gains(d, ratio);
    rule.push_back({{"mode", row.name}, {"integral_ratio", ratio}, {"kp", g.kp}, {"ki", g.ki}, {"kd", g.kd}});
    const PidGains* c = cfg.controller.gains.of(row.mode);
    if (c == nullptr) continue;
    json margins = json::array();
    for (double scale : {1.0, 0.5, 0.1}) {
      const LoopMargins m = loop_margins(d, *c, scale);
      margins.push_back({{"inertia_scale", scale},
                         {"crossover_hz", m.crossover_hz},
                         {"phase_margin_deg", m.phase_margin_deg},
                         {"gain_margin_db", m.gain_margin_db}});
    }
    configured.push_back({{"mode", row.name}, {"margins", margins}});
  }
  return {{"design",
           {{"crossover_hz", d.bandwidth_hz},
            {"phase_margin_deg", d.phase_margin_deg},
            {"period_s", d.period},
            {"delay_periods", d.delay_periods},
            {"velocity_filter_hz", d.velocity_filter_hz}}},
          {"rule", rule},
          {"configured", configured}};
}

// --compare-parameters: one motion, the controller on three parameter sets, the plant the same.
int compare_parameter_sets(const SystemConfig& plain, const SystemConfig& identified, const std::string& mode_name,
                           const std::string& trajectory, bool as_json) {
  const auto mode = parse_control_mode(mode_name);
  if (!mode) {
    std::cerr << "pkm-sim: " << unknown_control_mode(mode_name) << "\n";
    return kExitUsage;
  }
  struct Set {
    const char* name;
    Loop loop;
  };
  std::vector<Set> sets{{"config", loop_for(plain, *mode, false, false)},
                        {"identified", loop_for(identified, *mode, false, false)},
                        {"exact", loop_for(plain, *mode, false, true)}};
  std::optional<TrajectoryFile> file;
  if (!trajectory.empty()) {
    auto f = load_trajectory(sets[0].loop.controller, trajectory);
    if (!f) {
      std::cerr << "pkm-sim: --trajectory " << f.error() << "\n";
      return trajectory_exit(trajectory);
    }
    file.emplace(std::move(*f));
  }
  std::vector<sim::SimResult> runs;
  bool faulted = false;
  for (Set& s : sets) {
    runs.push_back(file ? sim::run_trajectory(s.loop.controller, *file, s.loop.options)
                        : sim::run_benchmark(s.loop.controller, s.loop.options));
    if (!runs.back().setup_error.empty()) {
      std::cerr << "pkm-sim: " << runs.back().setup_error << "\n";
      return 1;
    }
    faulted = faulted || !runs.back().faults.empty();
  }
  const auto rms = [](const sim::SimResult& r) { return r.rms_error.sum(); };
  const auto mx = [](const sim::SimResult& r) { return r.max_error.maxCoeff(); };
  const std::string motion = file ? trajectory : std::string("benchmark");
  if (as_json) {
    json arr = json::array();
    for (std::size_t k = 0; k < sets.size(); ++k) {
      json j = result_json(runs[k]);
      j["controller_params"] = sets[k].name;
      arr.push_back(j);
    }
    std::cout << tools::json_line(json{{"mode", to_string(*mode)},
                                       {"motion", motion},
                                       {"current_noise", plain.plant.current_noise},
                                       {"overlay", identified.overlay},
                                       {"runs", arr}})
              << "\n";
  } else {
    std::printf("%s in mode %s, the same plant (current noise %g of the peak current); the controller on:\n",
                motion.c_str(), to_string(*mode), plain.plant.current_noise);
    std::printf("%-34s %12s %10s %14s %14s\n", "parameters", "RMS sum um", "max um", "RMS / config", "RMS / exact");
    for (std::size_t k = 0; k < sets.size(); ++k) {
      const std::string label = k == 1 ? std::string("identified (") + identified.overlay + ")" : sets[k].name;
      std::printf("%-34s %12.1f %10.1f %14.3f %14.3f%s\n", label.c_str(), rms(runs[k]) * 1e6, mx(runs[k]) * 1e6,
                  rms(runs[k]) / rms(runs[0]), rms(runs[k]) / rms(runs[2]),
                  runs[k].faults.empty() ? "" : ("  " + runs[k].faults[0]).c_str());
    }
  }
  return faulted ? kExitFault : 0;
}

}  // namespace

int simulate(int argc, char** argv) {
  CLI::App app{
      "pkm-sim: the controller against the simulated plant on the paper's benchmark motion (approach from\n"
      "home, 0.3 m circle inclined 45 deg, 1 m/s), or on a trajectory file (--trajectory), in simulated time.\n"
      "Reports per drive the RMS and maximum tracking error q_d - q; --record writes the run as pkmd records."};
  tools::add_version_flag(app, "pkm-sim");
  tools::set_footer(app, "",
                    {{exit_code::ok, "ok"},
                     {kExitFault, "a run faulted (reported in the output), or it could not run (the message says why)"},
                     {kExitUsage, "usage: an unknown option, a bad value, options that do not go together"},
                     {exit_code::no_input, "the config, the overlay or the trajectory file cannot be read"},
                     {exit_code::software, "internal error"},
                     {kExitOutput,
                      "an output (--csv, --plot, --record, --truth-overlay) cannot be created or written, or "
                      "would replace an input or another output of the run"},
                     {exit_code::config, "invalid config or overlay (file, line and key named)"}});
  const tools::DefaultFile default_config = tools::default_config();
  std::string config = default_config.path, mode_name = to_string(ControlMode::decoupled), csv, plot_dir;
  std::string trajectory, record_file, params = "config", overlay;
  bool compare_parameters = false;
  std::string truth_overlay_file;
  std::optional<double> current_noise;
  bool as_json = false, compare = false, design = false, budget = false;
  app.add_option("--config", config,
                 "config YAML (machine, controller, plant, motion); default " + tools::describe_default(default_config))
      ->check(tools::a_path());
  app.add_option("--mode", mode_name, control_mode_list(" | "))
      ->check(CLI::IsMember(control_mode_names()))
      ->capture_default_str();
  app.add_flag("--compare", compare, "run every mode and print the comparison table");
  app.add_flag("--json", as_json, "JSON output");
  app.add_option("--csv", csv,
                 "write the per-cycle trace (errors of every mode run, inertias, currents); an existing regular\n"
                 "file of the name is replaced (never an input, the --record file, a symlink or a non-file)")
      ->check(tools::a_path());
  app.add_option("--plot", plot_dir,
                 "write PNG figures like the paper's Figs. 5-7 into this directory (with --compare), and their\n"
                 "data as trace.csv unless --csv names it; earlier figures of the same names are replaced")
      ->check(tools::a_path());
  app.add_flag("--design", design, "print the gains the config's design rule gives, and the loop margins");
  app.add_flag("--budget", budget,
               "the error budget of --mode: the benchmark with each effect switched off in turn (parameter error,\n"
               "friction, command delay, velocity estimation, encoder quantisation, plant integration, PD design),\n"
               "for this controller and the previous one (docs/tracking.md)")
      ->excludes("--compare");
  app.add_option("--trajectory", trajectory,
                 "run this trajectory file (t,x,y,z,a,b,c; as pkmd plays it, starting at the home pose) instead of\n"
                 "the benchmark: hold at home, the file, settle")
      ->check(tools::a_path())
      ->excludes("--budget");
  app.add_option("--record", record_file,
                 "write the run's per-cycle recording in pkmd's recorder format (pkmctl record), the hold before\n"
                 "the motion included; a new file (an existing file or a symlink is refused)")
      ->check(tools::a_path())
      ->excludes("--budget")
      ->excludes("--compare");
  CLI::Option* controller_params =
      app.add_option("--controller-params", params,
                     "config: the controller's model is the config's machine and friction estimate; exact: the\n"
                     "plant's truth (its masses, payload and per-drive friction), what a perfect identification\n"
                     "would give")
          ->check(CLI::IsMember({"config", "exact"}))
          ->capture_default_str();
  CLI::Option* truth_overlay_opt =
      app.add_option("--truth-overlay", truth_overlay_file,
                     "write the plant's truth (bodies with the payload, friction per drive) as an overlay for\n"
                     "pkmd --overlay (a new file), and exit: the exact parameters through the whole daemon")
          ->check(tools::a_path());
  app.add_option("--overlay", overlay,
                 "identified.yaml (pkm-identify estimate) over the config: the controller's bodies and friction\n"
                 "estimate from it; the plant stays the config's machine. Not with --controller-params (exact\n"
                 "replaces the controller's parameters and would drop the overlay's; --compare-parameters runs\n"
                 "the exact set itself) nor with --truth-overlay (the plant's truth does not depend on it)")
      ->check(tools::a_path())
      ->excludes(controller_params)
      ->excludes(truth_overlay_opt);
  app.add_flag("--compare-parameters", compare_parameters,
               "with --overlay: the run (--mode, benchmark or --trajectory) with the controller on the config's, the\n"
               "overlay's (identified) and the plant's exact parameters, in one table")
      ->needs("--overlay")
      ->excludes("--compare")
      ->excludes("--budget")
      ->excludes("--record");
  app.add_option("--current-noise", current_noise,
                 "plant.current_noise instead of the config's: white current noise per drive and period, standard\n"
                 "deviation as a share of the peak current [-], 0..0.1")
      ->check(tools::finite_in(0.0, 0.1));
  if (const auto rc = tools::parse_command_line(app, argc, argv)) return *rc;
  if (const std::string why = ways_error(app); !why.empty()) {
    std::cerr << "pkm-sim: " << why << "\n";
    return kExitUsage;
  }
  // What this run reads: no output of it may replace one of them.
  tools::note_input(config, "--config");
  tools::note_input(overlay, "--overlay");
  tools::note_input(trajectory, "--trajectory");
  const bool exact = params == "exact";
  if (app.count("--config") == 0 && !default_config.found) {
    std::cerr << "pkm-sim: " << tools::missing_default(default_config, "config") << "\n";
    return exit_code::no_input;
  }

  SystemConfig cfg, plain;
  try {
    cfg = load_system_config(config, overlay);
    if (compare_parameters) plain = load_system_config(config);
  } catch (const ConfigError& e) {
    const int rc = exit_code::for_config_error({e.file(), config, overlay});
    std::cerr << "pkm-sim: " << exit_code::config_error_words(rc, e.file(), overlay) << ": " << e.what() << "\n";
    return rc;
  }
  if (current_noise) cfg.plant.current_noise = plain.plant.current_noise = *current_noise;
  if (!truth_overlay_file.empty()) {
    std::string why;
    const int fd = create_recording(truth_overlay_file, why, "the truth overlay");
    if (fd < 0) {
      std::cerr << "pkm-sim: --truth-overlay " << escaped(truth_overlay_file) << ": " << why << "\n";
      return kExitOutput;
    }
    const bool ok = write_all(fd, truth_overlay(cfg));
    if (::close(fd) != 0 || !ok) {
      std::cerr << "pkm-sim: --truth-overlay " << escaped(truth_overlay_file) << ": writing failed\n";
      return kExitOutput;
    }
    if (as_json)
      std::cout << tools::json_line(json{{"truth_overlay", truth_overlay_file}}) << "\n";
    else
      std::printf("the plant's truth written to %s (an overlay: pkmd --overlay %s)\n", truth_overlay_file.c_str(),
                  truth_overlay_file.c_str());
    return 0;
  }
  if (compare_parameters) {
    return compare_parameter_sets(plain, cfg, mode_name, trajectory, as_json);
  }

  if (design) {
    if (as_json) {
      std::cout << tools::json_line(design_json(cfg)) << "\n";
      return 0;
    }
    const LoopDesign& d = cfg.controller.design;
    std::printf(
        "design: crossover %.1f Hz, phase margin %.1f deg, T = %.0f us, delay %.2f T, velocity filter %.0f Hz\n",
        d.bandwidth_hz, d.phase_margin_deg, d.period * 1e6, d.delay_periods, d.velocity_filter_hz);
    for (const ControlModeRow& row : kControlModes) {
      const double ratio = cfg.controller.integral_ratio_of(row.mode);
      const PidGains g = design_gains(d, ratio);
      std::printf("%-12s integral ratio %5.1f: kp %.1f 1/s^2, ki %.1f 1/s^3, kd %.3f 1/s\n", row.name, ratio, g.kp,
                  g.ki, g.kd);
    }
    for (const ControlModeRow& row : kControlModes) {
      const PidGains* g = cfg.controller.gains.of(row.mode);
      if (g == nullptr) continue;  // never for a row of the table
      std::printf("configured %-12s", row.name);
      for (double ratio : {1.0, 0.5, 0.1}) {
        const LoopMargins m = loop_margins(d, *g, ratio);
        std::printf(" | x%.2f: %5.1f Hz PM %5.1f deg GM %5.1f dB", ratio, m.crossover_hz, m.phase_margin_deg,
                    m.gain_margin_db);
      }
      std::printf("\n");
    }
    return 0;
  }

  if (budget) {
    if (exact) {
      std::cerr << "pkm-sim: --budget runs the config's controller (its parameter error row is the exact one)\n";
      return kExitUsage;
    }
    const auto m = parse_control_mode(mode_name);
    if (!m) {
      std::cerr << "pkm-sim: " << unknown_control_mode(mode_name) << "\n";
      return kExitUsage;
    }
    std::string why;
    const auto lines = sim::error_budget(cfg.base.machine, options_from(cfg, *m, false), cfg.controller, why);
    if (lines.empty()) {
      std::cerr << "pkm-sim: " << why << "\n";
      return 1;
    }
    if (as_json)
      std::cout << tools::json_line(budget_json(*m, lines)) << "\n";
    else
      print_budget(*m, lines);
    for (const sim::BudgetLine& l : lines)
      if (l.current.faulted || l.previous.faulted) return kExitFault;
    return 0;
  }

  std::vector<ControlMode> modes;
  if (compare) {
    for (const ControlModeRow& r : kControlModes) modes.push_back(r.mode);
  } else if (const auto m = parse_control_mode(mode_name)) {
    modes = {*m};
  } else {  // IsMember has refused it already; no mode is ever guessed
    std::cerr << "pkm-sim: " << unknown_control_mode(mode_name) << "\n";
    return kExitUsage;
  }

  // The trajectory file, checked as pkmd checks it, before any output is created.
  std::optional<TrajectoryFile> file;
  if (!trajectory.empty()) {
    auto f = load_trajectory(loop_for(cfg, modes.front(), false, exact).controller, trajectory);
    if (!f) {
      std::cerr << "pkm-sim: --trajectory " << f.error() << "\n";
      return trajectory_exit(trajectory);
    }
    file.emplace(std::move(*f));
  }
  const std::string motion_name =
      file ? "the trajectory " + trajectory : std::string("the benchmark motion (approach + circle at 1 m/s)");

  // Outputs are checked before the simulation (a bad path must not cost a whole run) and
  // after the config (a bad config creates nothing); --design writes none.
  std::string trace = csv;
  if (!plot_dir.empty()) {
    if (!compare) {
      std::cerr << "pkm-sim: --plot needs --compare (the figures compare modes)\n";
      return kExitUsage;
    }
    if (std::string why = tools::prepare_output_dir(plot_dir); !why.empty()) {
      std::cerr << "pkm-sim: --plot " << escaped(plot_dir) << ": " << why << "\n";
      return kExitOutput;
    }
    if (trace.empty()) trace = plot_dir + "/trace.csv";
  }
  if (!trace.empty()) {
    if (std::string why = tools::check_output_file(trace); !why.empty()) {
      std::cerr << "pkm-sim: " << (csv.empty() ? "--plot " + escaped(plot_dir) + ": " : "--csv ") << escaped(trace)
                << ": " << why << "\n";
      return kExitOutput;
    }
  }
  // Every output of the run, checked together: none is an input (--csv naming the trajectory
  // replaced it), none shares a file with another (--record x --csv x: the trace replaced the
  // recording), and the figures' names are free.
  std::vector<tools::PlannedOutput> outputs;
  if (!trace.empty()) outputs.push_back({trace, csv.empty() ? "--plot " + plot_dir + ":" : "--csv"});
  if (!plot_dir.empty())
    for (const char* name : kFigureNames) {
      const std::string png = plot_dir + "/" + name;
      if (std::string why = tools::check_output_file(png); !why.empty()) {
        std::cerr << "pkm-sim: --plot " << escaped(plot_dir) << ": " << escaped(png) << ": " << why << "\n";
        return kExitOutput;
      }
      outputs.push_back({png, "--plot " + plot_dir + ":"});
    }
  if (!record_file.empty()) outputs.push_back({record_file, "--record"});
  if (const std::string why = tools::planned_outputs_error(outputs); !why.empty()) {
    std::cerr << "pkm-sim: " << why << "\n";
    return kExitOutput;
  }

  // The recording: created last of the outputs, removed again if the run cannot start.
  int rec_fd = -1;
  std::size_t rec_rows = 0;
  int rec_errno = 0;
  if (!record_file.empty()) {
    std::string why;
    rec_fd = create_recording(record_file, why);
    if (rec_fd < 0) {
      std::cerr << "pkm-sim: --record " << escaped(record_file) << ": " << why << "\n";
      return kExitOutput;
    }
    tools::note_output(rec_fd, record_file, "--record");
    if (!write_all(rec_fd, recording::header() + "\n")) rec_errno = errno;
  }
  const auto drop_recording = [&] {
    if (rec_fd < 0) return;
    ::close(rec_fd);
    ::unlink(record_file.c_str());
    rec_fd = -1;
  };

  const bool keep_trace = !csv.empty() || !plot_dir.empty();
  std::vector<sim::SimResult> runs;
  bool faulted = false;
  for (ControlMode m : modes) {
    Loop l = loop_for(cfg, m, keep_trace, exact);
    if (rec_fd >= 0) {
      l.options.recording = [&](std::string_view rows) {
        rec_rows += static_cast<std::size_t>(std::count(rows.begin(), rows.end(), '\n'));
        if (rec_errno == 0 && !write_all(rec_fd, rows)) rec_errno = errno;
      };
    }
    runs.push_back(file ? sim::run_trajectory(l.controller, *file, l.options)
                        : sim::run_benchmark(l.controller, l.options));
    if (!runs.back().setup_error.empty()) {
      drop_recording();
      std::cerr << "pkm-sim: " << runs.back().setup_error << "\n";
      return 1;
    }
    faulted = faulted || !runs.back().faults.empty();
  }
  if (rec_fd >= 0) {
    if (::close(rec_fd) != 0 && rec_errno == 0) rec_errno = errno;
    rec_fd = -1;
    if (rec_errno != 0) {
      std::cerr << "pkm-sim: --record " << escaped(record_file) << ": writing failed (" << std::strerror(rec_errno)
                << "): the file is incomplete\n";
      return kExitOutput;
    }
  }

  if (as_json) {
    const auto annotated = [&](const sim::SimResult& r) {
      json j = result_json(r);
      j["motion"] = file ? trajectory : std::string("benchmark");
      j["controller_params"] = params;
      j["current_noise"] = cfg.plant.current_noise;
      if (!record_file.empty()) j["recording"] = {{"file", record_file}, {"rows", rec_rows}};
      return j;
    };
    if (runs.size() == 1) {
      std::cout << tools::json_line(annotated(runs[0])) << "\n";
    } else {
      json arr = json::array();
      for (const auto& r : runs) arr.push_back(annotated(r));
      std::cout << tools::json_line(json{{"runs", arr}}) << "\n";
    }
  } else {
    if (file || exact || cfg.plant.current_noise > 0)
      std::printf("%s; controller parameters: %s; current noise %g of the peak current\n", motion_name.c_str(),
                  params.c_str(), cfg.plant.current_noise);
    if (compare)
      print_table(runs, motion_name);
    else
      print_result(runs[0]);
    if (!record_file.empty()) std::printf("recording: %s, %zu rows\n", record_file.c_str(), rec_rows);
  }

  if (!trace.empty())
    if (const std::string why = write_trace_csv(trace, runs); !why.empty()) {
      std::cerr << "pkm-sim: " << escaped(trace) << ": " << why << "\n";
      return kExitOutput;
    }
  if (!plot_dir.empty()) {
    const int n = kNumStruts;
    // Columns: 1 t, 2 speed, then 6 per run (pid, ff, dec), then 6 inertias, 6 currents.
    auto col = [&](int run, int drive) { return 3 + run * n + drive; };
    const int inertia0 = 3 + 3 * n;
    tools::Figure f5{plot_dir + "/" + kFigureNames[0],
                     trace,
                     "Effective inertia of the drives along the benchmark motion (cf. paper Fig. 5)",
                     "t [s]",
                     "(M_q)_jj [kg]",
                     1,
                     {}};
    for (int i = 0; i < n; ++i) f5.series.push_back({"drive " + std::to_string(i + 1), inertia0 + i, ""});
    std::vector<tools::Figure> f6, f7;
    for (int d : {0, 2, 5}) {
      const std::string dn = "drive " + std::to_string(d + 1);
      f6.push_back({"",
                    trace,
                    dn + ": PID (thick) vs decoupled (thin) (cf. paper Fig. 6)",
                    "t [s]",
                    "error [um]",
                    1,
                    {{to_string(ControlMode::pid), col(0, d), "lines lw 3"},
                     {to_string(ControlMode::decoupled), col(2, d), "lines lw 1"}}});
      f7.push_back({"",
                    trace,
                    dn + ": feedforward (thick) vs decoupled (thin) (cf. paper Fig. 7)",
                    "t [s]",
                    "error [um]",
                    1,
                    {{to_string(ControlMode::feedforward), col(1, d), "lines lw 3"},
                     {to_string(ControlMode::decoupled), col(2, d), "lines lw 1"}}});
    }
    for (const auto& [err, what] :
         {std::pair{tools::draw(f5), f5.png},
          std::pair{tools::draw_stacked(plot_dir + "/" + kFigureNames[1], f6), std::string("fig6")},
          std::pair{tools::draw_stacked(plot_dir + "/" + kFigureNames[2], f7), std::string("fig7")}}) {
      if (!err.empty()) {
        std::cerr << "pkm-sim: no plot " << what << ": " << err << " (the CSV is in " << trace << ")\n";
        return 1;
      }
    }
    if (!as_json) std::printf("figures in %s (fig5, fig6, fig7), data in %s\n", plot_dir.c_str(), trace.c_str());
  }
  return faulted ? kExitFault : 0;
}

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkm-sim", [&] { return simulate(argc, argv); });
}
