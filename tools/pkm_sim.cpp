// pkm-sim: the paper's experiment (section 5) in simulated time. The controller the daemon
// runs, stepped against the plant (truth = the config's machine plus its `plant:` errors),
// on the approach + benchmark circle; deterministic, as fast as it computes.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "pkmd/sim/closed_loop.hpp"
#include "pkmd/sim/error_budget.hpp"
#include "pkmd/system/system_config.hpp"
#include "plot.hpp"
#include "tool_support.hpp"

namespace {
using namespace pkmd;
using nlohmann::json;

constexpr int kExitConfig = 2;  // invalid config file
constexpr int kExitFault = 4;   // a run faulted (reported in the output)

sim::SimOptions options_from(const SystemConfig& cfg, ControlMode mode, bool record) {
  sim::SimOptions o = closed_loop_options(cfg, mode);
  o.record = record;
  return o;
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
  j["cycles"] = r.cycles;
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

void print_table(const std::vector<sim::SimResult>& runs) {
  std::printf("Tracking error per drive on the benchmark motion (approach + circle at 1 m/s):\n");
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

bool write_trace_csv(const std::string& path, const std::vector<sim::SimResult>& runs) {
  std::ofstream f(path);
  if (!f) return false;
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
  return static_cast<bool>(f);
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

}  // namespace

int simulate(int argc, char** argv) {
  CLI::App app{
      "pkm-sim: the controller against the simulated plant on the paper's benchmark motion (approach from\n"
      "home, 0.3 m circle inclined 45 deg, 1 m/s), in simulated time. Reports per drive the RMS and maximum\n"
      "tracking error q_d - q. Exit codes: 0 ok, 2 invalid config, 4 a run faulted, 1 other errors."};
  std::string config = "config/palida.yaml", mode_name = to_string(ControlMode::decoupled), csv, plot_dir;
  bool as_json = false, compare = false, design = false, budget = false;
  app.add_option("--config", config, "config YAML (machine, controller, plant, motion)")->capture_default_str();
  app.add_option("--mode", mode_name, control_mode_list(" | "))
      ->check(CLI::IsMember(control_mode_names()))
      ->capture_default_str();
  app.add_flag("--compare", compare, "run every mode and print the comparison table");
  app.add_flag("--json", as_json, "JSON output");
  app.add_option("--csv", csv, "write the per-cycle trace (errors of every mode run, inertias, currents)");
  app.add_option("--plot", plot_dir,
                 "write PNG figures like the paper's Figs. 5-7 into this directory (with --compare)");
  app.add_flag("--design", design, "print the gains the config's design rule gives, and the loop margins");
  app.add_flag("--budget", budget,
               "the error budget of --mode: the benchmark with each effect switched off in turn (parameter error,\n"
               "friction, command delay, velocity estimation, encoder quantisation, plant integration, PD design),\n"
               "for this controller and the previous one (docs/tracking.md)")
      ->excludes("--compare");
  if (const auto rc = tools::parse_command_line(app, argc, argv)) return *rc;

  SystemConfig cfg;
  try {
    cfg = load_system_config(config);
  } catch (const ConfigError& e) {
    std::cerr << "pkm-sim: invalid config: " << e.what() << "\n";
    return kExitConfig;
  }

  if (design) {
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
    if (!csv.empty() || !plot_dir.empty()) {
      std::cerr << "pkm-sim: --budget writes no trace (--csv, --plot)\n";
      return 1;
    }
    const auto m = parse_control_mode(mode_name);
    if (!m) {
      std::cerr << "pkm-sim: " << unknown_control_mode(mode_name) << "\n";
      return 1;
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

  // Outputs are checked before the simulation (a bad path must not cost a whole run) and
  // after the config (a bad config creates nothing); --design writes none.
  std::string trace = csv;
  if (!plot_dir.empty()) {
    if (!compare) {
      std::cerr << "pkm-sim: --plot needs --compare (the figures compare modes)\n";
      return 1;
    }
    if (std::string why = tools::prepare_output_dir(plot_dir); !why.empty()) {
      std::cerr << "pkm-sim: --plot " << plot_dir << ": " << why << "\n";
      return 1;
    }
    if (trace.empty()) trace = plot_dir + "/trace.csv";
  }
  if (!trace.empty()) {
    if (std::string why = tools::check_output_file(trace); !why.empty()) {
      std::cerr << "pkm-sim: " << (csv.empty() ? "--plot " + plot_dir + ": " : "--csv ") << trace << ": " << why
                << "\n";
      return 1;
    }
  }

  std::vector<ControlMode> modes;
  if (compare) {
    for (const ControlModeRow& r : kControlModes) modes.push_back(r.mode);
  } else if (const auto m = parse_control_mode(mode_name)) {
    modes = {*m};
  } else {  // IsMember has refused it already; no mode is ever guessed
    std::cerr << "pkm-sim: " << unknown_control_mode(mode_name) << "\n";
    return 1;
  }
  const bool record = !csv.empty() || !plot_dir.empty();
  std::vector<sim::SimResult> runs;
  bool faulted = false;
  for (ControlMode m : modes) {
    runs.push_back(sim::run_benchmark(cfg.base.machine, options_from(cfg, m, record)));
    if (!runs.back().setup_error.empty()) {
      std::cerr << "pkm-sim: " << runs.back().setup_error << "\n";
      return 1;
    }
    faulted = faulted || !runs.back().faults.empty();
  }

  if (as_json) {
    if (runs.size() == 1) {
      std::cout << tools::json_line(result_json(runs[0])) << "\n";
    } else {
      json arr = json::array();
      for (const auto& r : runs) arr.push_back(result_json(r));
      std::cout << tools::json_line(json{{"runs", arr}}) << "\n";
    }
  } else if (compare) {
    print_table(runs);
  } else {
    print_result(runs[0]);
  }

  if (!trace.empty() && !write_trace_csv(trace, runs)) {
    std::cerr << "pkm-sim: cannot write " << trace << "\n";
    return 1;
  }
  if (!plot_dir.empty()) {
    const int n = kNumStruts;
    // Columns: 1 t, 2 speed, then 6 per run (pid, ff, dec), then 6 inertias, 6 currents.
    auto col = [&](int run, int drive) { return 3 + run * n + drive; };
    const int inertia0 = 3 + 3 * n;
    tools::Figure f5{plot_dir + "/fig5-effective-inertia.png",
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
          std::pair{tools::draw_stacked(plot_dir + "/fig6-pid-vs-decoupled.png", f6), std::string("fig6")},
          std::pair{tools::draw_stacked(plot_dir + "/fig7-feedforward-vs-decoupled.png", f7), std::string("fig7")}}) {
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
