// pkm-report: the comparison table (RMS and maximum tracking error per drive) and figures from
// telemetry recordings of pkmd (`pkmctl record start FILE` around each run).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "plot.hpp"

namespace {

struct Run {
  std::string file, mode;
  std::array<double, 6> sum_sq{}, max{};
  std::size_t n = 0;
  std::vector<std::array<double, 7>> trace;  // t, e1..e6 [s, um] while moving
};

// Reads pkmd's recording: t_s,state,mode,qd1..6,q1..6,e1..6,i1..6[,fresh]. Only cycles in state
// "moving" count: the motion itself, as pkm-sim measures it.
bool read_run(const std::string& path, Run& r, std::string& err) {
  std::ifstream f(path);
  if (!f) {
    err = "cannot read " + path;
    return false;
  }
  std::string line;
  std::getline(f, line);
  if (line.rfind("t_s,state,mode", 0) != 0) {
    err = path + ": not a pkmd recording (header " + line.substr(0, 40) + ")";
    return false;
  }
  double t0 = -1;
  while (std::getline(f, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<std::string> c;
    while (std::getline(ss, cell, ',')) c.push_back(cell);
    if (c.size() < 3 + 24) continue;
    if (c[1] != "moving") continue;
    r.mode = c[2];
    const double t = std::stod(c[0]);
    if (t0 < 0) t0 = t;
    std::array<double, 7> row{t - t0};
    for (int j = 0; j < 6; ++j) {
      const double e = std::stod(c[static_cast<std::size_t>(15 + j)]) * 1e6;  // e_j [um]
      r.sum_sq[static_cast<std::size_t>(j)] += e * e;
      r.max[static_cast<std::size_t>(j)] = std::max(r.max[static_cast<std::size_t>(j)], std::abs(e));
      row[static_cast<std::size_t>(j + 1)] = e;
    }
    r.trace.push_back(row);
    ++r.n;
  }
  if (r.n == 0) {
    err = path + ": no cycle in state moving";
    return false;
  }
  r.file = path;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"pkm-report: tracking-error table and figures from pkmd telemetry recordings (pkmctl record)."};
  std::vector<std::string> files;
  std::string plot_dir;
  bool as_json = false;
  app.add_option("recordings", files, "CSV recordings, one per run (e.g. pid, feedforward, decoupled)")->required();
  app.add_option("--plot", plot_dir, "write error figures (drives 1, 3, 6, as the paper's Figs. 6-7) here");
  app.add_flag("--json", as_json, "JSON output");
  CLI11_PARSE(app, argc, argv);

  std::vector<Run> runs;
  for (const auto& f : files) {
    Run r;
    std::string err;
    if (!read_run(f, r, err)) {
      std::cerr << "pkm-report: " << err << "\n";
      return 1;
    }
    runs.push_back(std::move(r));
  }
  if (as_json) {
    nlohmann::json arr = nlohmann::json::array();
    for (const auto& r : runs) {
      nlohmann::json rms = nlohmann::json::array(), mx = nlohmann::json::array();
      for (int j = 0; j < 6; ++j) {
        rms.push_back(std::sqrt(r.sum_sq[static_cast<std::size_t>(j)] / static_cast<double>(r.n)));
        mx.push_back(r.max[static_cast<std::size_t>(j)]);
      }
      arr.push_back({{"file", r.file}, {"mode", r.mode}, {"cycles", r.n}, {"rms_error_um", rms}, {"max_error_um", mx}});
    }
    std::cout << nlohmann::json{{"runs", arr}}.dump() << "\n";
  } else {
    std::printf("Tracking error per drive while moving (from pkmd's telemetry):\n%-12s %-7s", "mode", "");
    for (int j = 1; j <= 6; ++j) std::printf("  drive %d", j);
    std::printf("  sum|max\n");  // RMS rows: the sum over the drives; max rows: the largest
    for (const auto& r : runs) {
      double srms = 0, smax = 0;
      std::printf("%-12s %-7s", r.mode.c_str(), "RMS um");
      for (int j = 0; j < 6; ++j) {
        const double v = std::sqrt(r.sum_sq[static_cast<std::size_t>(j)] / static_cast<double>(r.n));
        srms += v;
        std::printf(" %8.1f", v);
      }
      std::printf(" %8.1f\n%-12s %-7s", srms, "", "max um");
      for (int j = 0; j < 6; ++j) {
        smax = std::max(smax, r.max[static_cast<std::size_t>(j)]);
        std::printf(" %8.1f", r.max[static_cast<std::size_t>(j)]);
      }
      std::printf(" %8.1f\n", smax);
    }
  }
  if (!plot_dir.empty()) {
    std::filesystem::create_directories(plot_dir);
    std::vector<std::string> csvs;
    for (const auto& r : runs) {
      const std::string out = plot_dir + "/errors-" + r.mode + ".csv";
      std::ofstream f(out);
      f << "t_s,e1_um,e2_um,e3_um,e4_um,e5_um,e6_um\n";
      for (const auto& row : r.trace) {
        for (std::size_t k = 0; k < row.size(); ++k) f << (k ? "," : "") << row[k];
        f << "\n";
      }
      csvs.push_back(out);
    }
    std::vector<std::pair<std::string, std::string>> series;
    for (std::size_t r = 0; r < runs.size(); ++r) series.emplace_back(csvs[r], runs[r].mode);
    for (int d : {1, 3, 6}) {
      const std::string png = plot_dir + "/errors-drive" + std::to_string(d) + ".png";
      const std::string title = "drive " + std::to_string(d) + ": tracking error, pkmd over CANopen (loopback plant)";
      if (std::string err = pkmd::tools::draw_files(png, title, "t [s] into the motion", "error [um]", series, d + 1);
          !err.empty()) {
        std::cerr << "pkm-report: no plot: " << err << "\n";
        return 1;
      }
    }
    if (!as_json) std::printf("figures in %s (errors-drive1/3/6.png)\n", plot_dir.c_str());
  }
  return 0;
}
