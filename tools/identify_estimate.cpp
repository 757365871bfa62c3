// SPDX-License-Identifier: Apache-2.0
// pkm-identify estimate: identified.yaml from a recording of the excitation
// (identification/estimation.hpp, identified_yaml.hpp); pkm-identify validate: the measured
// drive forces of a recording against those the config's (and the overlay's) parameters predict.
#include <sys/stat.h>

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "identify_commands.hpp"
#include "plot.hpp"
#include "pkmd/common/escaped.hpp"
#include "pkmd/identification/estimation.hpp"
#include "pkmd/identification/identified_yaml.hpp"
#include "pkmd/model/config_error.hpp"
#include "pkmd/system/system_config.hpp"
#include "tool_support.hpp"

namespace pkmd::tools {

namespace {

// The estimate's view of the config (with `overlay` over it when not empty), as pkmd loads it.
// 0, or the exit code after saying why.
int load_setup(const char* cmd, const CommonArgs& c, const std::string& overlay, ident::EstimationSetup& s) {
  SystemConfig cfg;
  try {
    cfg = load_system_config(c.config, overlay);
  } catch (const ConfigError& e) {
    return config_failure(cmd, e, c, overlay);
  }
  s = ident::estimation_setup(cfg.base.machine, cfg.controller.gains, cfg.base.control.rate_hz,
                              cfg.controller.design.delay_periods, c.config);
  return 0;
}

std::string fmt(double v, int digits = 6) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

// printf when `on` (the table), nothing under --json (stdout is the JSON alone).
__attribute__((format(printf, 2, 3))) void say(bool on, const char* f, ...) {
  if (!on) return;
  va_list ap;
  va_start(ap, f);
  std::vprintf(f, ap);
  va_end(ap);
}

// The figures' files in --plot: force_driveN.csv (the data) and force_driveN.png.
std::string figure_base(const std::string& dir, int d) { return dir + "/force_drive" + std::to_string(d + 1); }

}  // namespace

int run_estimate(const EstimateArgs& a) {
  if (a.common.per_strut) {
    std::fprintf(stderr,
                 "pkm-identify estimate: --per-strut: identified.yaml holds the model's one set of strut bodies; "
                 "`pkm-identify base --per-strut` shows what a per-strut layout lumps\n");
    return 2;
  }
  struct stat st {};
  if (::lstat(a.out.c_str(), &st) == 0) {
    std::fprintf(stderr,
                 "pkm-identify estimate: --out %s: exists, %s: refused, identified.yaml is written to a new file "
                 "only\n",
                 escaped(a.out).c_str(), pkmd::file_kind(st.st_mode));
    return exit_code::cant_create;
  }
  if (const std::string why = check_output_file(a.out); !why.empty()) {
    std::fprintf(stderr, "pkm-identify estimate: --out %s: %s\n", escaped(a.out).c_str(), why.c_str());
    return exit_code::cant_create;
  }
  ident::EstimationSetup setup;
  // With an overlay, the prior (and the held values) are the overlay's.
  if (const int rc = load_setup("estimate", a.common, a.common.overlay, setup)) return rc;
  try {
    ident::RecordingOptions ro;
    ro.period = 1.0 / setup.rate_hz;
    const ident::Recording rec = ident::read_recording(a.record, ro);
    ident::EstimateOptions eo;
    eo.parameters.friction_offset = a.common.friction_offset;
    const ident::Estimate e = ident::estimate(rec, setup, eo);
    const ident::IdentifiedOverlay o = ident::make_overlay(e, a.record, a.common.config);
    ident::write_new_file(a.out, ident::overlay_yaml(o));

    std::map<std::string, double> v;
    for (const auto& en : o.entries) v[en.name] = en.value;
    if (a.common.json) {
      nlohmann::json j;
      j["condition_number"] = e.condition_number;
      j["base"] = nlohmann::json::array();
      for (int i = 0; i < e.base.rank; ++i)
        j["base"].push_back(
            {{"name", e.base.names[static_cast<std::size_t>(i)]}, {"value", e.base_wls(i)}, {"std", e.base_std(i)}});
      auto three = [&](const std::string& n) {
        return nlohmann::json::array({v[n + "[0]"], v[n + "[1]"], v[n + "[2]"]});
      };
      nlohmann::json pin = three("platform.inertia");
      for (int i = 0; i < 3; ++i) pin.push_back(v["platform.inertia_products[" + std::to_string(i) + "]"]);
      j["bodies"] = {{"platform", {{"mass", v["platform.mass"]}, {"com", three("platform.com")}, {"inertia", pin}}},
                     {"ring", {{"mass", v["ring.mass"]}, {"inertia", three("ring.inertia")}}},
                     {"stator",
                      {{"mass", v["stator.mass"]},
                       {"com_from_base_joint", v["stator.com_from_base_joint"]},
                       {"inertia", three("stator.inertia")}}},
                     {"slider",
                      {{"mass", v["slider.mass"]},
                       {"com_from_platform_joint", v["slider.com_from_platform_joint"]},
                       {"inertia", three("slider.inertia")}}}};
      j["friction"] = nlohmann::json::array();
      for (int d = 0; d < kNumStruts; ++d) {
        const std::string p = "drive[" + std::to_string(d) + "].";
        nlohmann::json f = {{"coulomb", v[p + "coulomb"]}, {"viscous", v[p + "viscous"]}};
        if (a.common.friction_offset) f["offset"] = v[p + "offset"];
        j["friction"].push_back(f);
      }
      std::printf("%s\n", json_line(j).c_str());
      return 0;
    }
    std::printf("estimate from %s: %d samples (%d drive equations, %.1f s of motion), condition number %.4g\n",
                escaped(a.record).c_str(), e.samples, e.equations, e.motion_time, e.condition_number);
    std::printf("filter: zero-phase 4th-order Butterworth, cut-off %g Hz; per-drive residual std (OLS) [N]:",
                e.cutoff_hz);
    for (int j = 0; j < kNumStruts; ++j) std::printf(" %.3g", e.sigma(j));
    std::printf("\n");
    for (const std::string& n : e.notes) std::printf("note: %s\n", n.c_str());
    std::printf("\n%-52s %14s %12s %10s\n", "base parameter", "value", "std", "rel std");
    for (int i = 0; i < e.base.rank; ++i)
      std::printf("%-52s %14.6g %12.4g %9.2g%%\n", e.base.names[static_cast<std::size_t>(i)].c_str(), e.base_wls(i),
                  e.base_std(i), 100 * e.base_std(i) / std::max(std::abs(e.base_wls(i)), 1e-300));
    std::printf("\n%-34s %12s %12s %10s %-7s\n", "physical value", "config", "identified", "std", "unit");
    for (const auto& en : o.entries)
      std::printf("%-34s %12.6g %12.6g %10s %-7s %s\n", en.name.c_str(), en.config, en.value,
                  en.at_bound     ? "bound"
                  : en.identified ? fmt(en.std, 3).c_str()
                                  : "held",
                  en.unit.c_str(),
                  en.at_bound     ? "at its physical-consistency bound"
                  : en.identified ? ""
                                  : en.comment.substr(en.comment.find(':') + 2).c_str());
    std::printf("\nforce residual rms per drive [N]: WLS");
    for (int j = 0; j < kNumStruts; ++j) std::printf(" %.4g", e.rms_wls(j));
    std::printf(", consistent");
    for (int j = 0; j < kNumStruts; ++j) std::printf(" %.4g", e.rms_consistent(j));
    std::printf("\nwritten: %s\n", escaped(a.out).c_str());
    return 0;
  } catch (const ident::Refusal& r) {
    std::fprintf(stderr, "pkm-identify estimate: %s\n", r.what());
    return recording_failure(a.record);
  }
}

int run_validate(const ValidateArgs& a) {
  // The directory and every file the figures will take, before the work (a bad name, a symlink
  // or a directory in the way costs nothing); the files are created new at the end, through
  // the tools' one helper (plot.hpp), which refuses them again, atomically.
  if (!a.plot_dir.empty()) {
    if (const std::string why = prepare_output_dir(a.plot_dir); !why.empty()) {
      std::fprintf(stderr, "pkm-identify validate: --plot %s: %s\n", escaped(a.plot_dir).c_str(), why.c_str());
      return exit_code::cant_create;
    }
    std::vector<PlannedOutput> outputs;
    for (int d = 0; d < kNumStruts; ++d)
      for (const char* ext : {".csv", ".png"}) {
        const std::string path = figure_base(a.plot_dir, d) + ext;
        if (const std::string why = check_output_file(path); !why.empty()) {
          std::fprintf(stderr, "pkm-identify validate: --plot: %s: %s\n", escaped(path).c_str(), why.c_str());
          return exit_code::cant_create;
        }
        outputs.push_back({path, "--plot " + a.plot_dir + ":"});
      }
    // The recording there as force_drive1.csv was replaced by the figure's data.
    if (const std::string why = planned_outputs_error(outputs); !why.empty()) {
      std::fprintf(stderr, "pkm-identify validate: %s\n", why.c_str());
      return exit_code::cant_create;
    }
  }
  const bool table = !a.common.json;
  ident::EstimationSetup setup;
  if (const int rc = load_setup("validate", a.common, "", setup)) return rc;
  ident::EstimationSetup identified;
  if (!a.common.overlay.empty())
    if (const int rc = load_setup("validate", a.common, a.common.overlay, identified)) return rc;
  try {
    ident::RecordingOptions ro;
    ro.period = 1.0 / setup.rate_hz;
    const ident::Recording rec = ident::read_recording(a.record, ro);
    const ident::EstimateOptions eo;
    const ident::PreparedData data = ident::prepare(rec, setup, eo, ident::PrepareFor::validation);
    // Prediction with the model's own layout (shared strut bodies, no offset: what the model runs).
    const ident::ParameterLayout layout;
    struct Model_ {
      std::string name;
      std::vector<StrutVec> f;
    };
    std::vector<Model_> models;
    models.push_back({"config", ident::predict_forces(data, setup, layout,
                                                      ident::pack(layout, setup.model.machine, setup.friction))});
    if (!a.common.overlay.empty()) {
      const Machine& m = identified.model.machine;
      const ident::DriveFriction& fr = identified.friction;
      models.push_back({"identified", ident::predict_forces(data, setup, layout, ident::pack(layout, m, fr))});
    }
    // Per drive: peak |measured|, and per model rms / max of measured - predicted.
    nlohmann::json j;
    j["samples"] = data.samples.size();
    j["drives"] = nlohmann::json::array();
    say(table, "validate on %s: %zu samples (every %d-th at %g Hz after the %g Hz zero-phase filter)\n",
        escaped(a.record).c_str(), data.samples.size(), data.step, setup.rate_hz / data.step, eo.cutoff_hz);
    for (const std::string& n : data.notes) say(table, "note: %s\n", n.c_str());
    // "moving": the samples where the drive moves (|q'| >= min_speed, as the estimate uses); at
    // a reversal a drive sticks, and its friction force is then anything within +-F_c.
    say(table, "%-6s %10s", "drive", "peak [N]");
    for (const auto& m : models)
      say(table, " | %-10s %9s %8s %9s %8s %10s", m.name.c_str(), "rms [N]", "rms [%]", "max [N]", "max [%]",
          "moving max");
    say(table, "\n");
    for (int d = 0; d < kNumStruts; ++d) {
      double peak = 0;
      for (const auto& s : data.samples)
        if ((s.use >> d) & 1) peak = std::max(peak, std::abs(s.force(d)));
      nlohmann::json jd = {{"drive", d + 1}, {"peak", peak}};
      say(table, "%-6d %10.4g", d + 1, peak);
      for (const auto& m : models) {
        double ss = 0, mx = 0, ss_moving = 0, mx_moving = 0;
        std::size_t n = 0, n_moving = 0;
        for (std::size_t k = 0; k < data.samples.size(); ++k) {
          if (!((data.samples[k].use >> d) & 1) || !std::isfinite(m.f[k](d))) continue;
          const double r = data.samples[k].force(d) - m.f[k](d);
          ss += r * r;
          mx = std::max(mx, std::abs(r));
          ++n;
          if (std::abs(data.samples[k].q_dot(d)) >= eo.min_speed) {
            ss_moving += r * r;
            mx_moving = std::max(mx_moving, std::abs(r));
            ++n_moving;
          }
        }
        const double rms = n ? std::sqrt(ss / static_cast<double>(n)) : 0.0;
        const double rms_moving = n_moving ? std::sqrt(ss_moving / static_cast<double>(n_moving)) : 0.0;
        const double pc = peak > 0 ? 100.0 / peak : 0.0;
        jd[m.name] = {{"rms", rms},
                      {"max", mx},
                      {"rms_percent", rms * pc},
                      {"max_percent", mx * pc},
                      {"moving",
                       {{"samples", n_moving},
                        {"rms", rms_moving},
                        {"max", mx_moving},
                        {"rms_percent", rms_moving * pc},
                        {"max_percent", mx_moving * pc}}}};
        say(table, " | %-10s %9.4g %8.3g %9.4g %8.3g %9.3g%%", "", rms, rms * pc, mx, mx * pc, mx_moving * pc);
      }
      say(table, "\n");
      j["drives"].push_back(jd);
    }
    if (!a.plot_dir.empty()) {
      for (int d = 0; d < kNumStruts; ++d) {
        const std::string base = figure_base(a.plot_dir, d);
        std::string csv = "t_s,measured_N";
        for (const auto& m : models) csv += "," + m.name + "_N";
        csv += "\n";
        for (std::size_t k = 0; k < data.samples.size(); ++k) {
          if (!((data.samples[k].use >> d) & 1)) continue;
          csv += fmt(data.samples[k].t, 9) + "," + fmt(data.samples[k].force(d), 9);
          for (const auto& m : models) csv += "," + fmt(m.f[k](d), 9);
          csv += "\n";
        }
        if (const std::string why = write_output_file(base + ".csv", csv); !why.empty()) {
          std::fprintf(stderr, "pkm-identify validate: --plot: %s.csv: %s\n", escaped(base).c_str(), why.c_str());
          return exit_code::cant_create;
        }
        Figure f;
        f.png = base + ".png";
        f.csv = base + ".csv";
        f.title = "drive " + std::to_string(d + 1) + ": measured k_F i against predicted force";
        f.xlabel = "t [s]";
        f.ylabel = "force [N]";
        f.series.push_back({"measured (filtered)", 2, "lines lw 2"});
        for (std::size_t i = 0; i < models.size(); ++i)
          f.series.push_back({"predicted, " + models[i].name, static_cast<int>(i) + 3, "lines lw 1"});
        if (const std::string why = draw(f); !why.empty()) {
          std::fprintf(stderr, "pkm-identify validate: figure %s not drawn (%s); the data is in %s\n",
                       escaped(f.png).c_str(), why.c_str(), escaped(f.csv).c_str());
          return 1;
        }
      }
    }
    if (a.common.json) std::printf("%s\n", json_line(j).c_str());
    return 0;
  } catch (const ident::Refusal& r) {
    std::fprintf(stderr, "pkm-identify validate: %s\n", r.what());
    return recording_failure(a.record);
  }
}

}  // namespace pkmd::tools
