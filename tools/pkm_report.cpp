// pkm-report: the comparison table (RMS and maximum tracking error per drive) and figures from
// telemetry recordings of pkmd (`pkmctl record start FILE` around each run).
#include <sys/stat.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "plot.hpp"
#include "tool_support.hpp"

#include "pkmd/control/control_mode.hpp"

namespace {

struct Run {
  std::string file, mode;
  std::array<double, 6> sum_sq{}, max{};
  std::size_t n = 0;
  std::vector<std::array<double, 7>> trace;  // t, e1..e6 [s, um] while moving
};

// Where each column the report needs is, by its header name: the recorder may reorder or add
// columns. Numeric columns it knows (t_s, qd, q, e, i) are checked in every row.
struct Layout {
  std::vector<std::string> names;
  std::size_t t = 0, state = 0, mode = 0;
  std::array<std::size_t, 6> e{};
  std::vector<std::size_t> numeric;
};

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> cells;
  for (;;) {
    const std::size_t comma = line.find(',');
    cells.push_back(line.substr(0, comma));
    if (comma == std::string_view::npos) return cells;
    line.remove_prefix(comma + 1);
  }
}

bool known_numeric(const std::string& name) {
  if (name == "t_s") return true;
  for (const char* family : {"qd", "q", "e", "i"}) {
    const std::string f = family;
    if (name.size() == f.size() + 1 && name.compare(0, f.size(), f) == 0 && name.back() >= '1' && name.back() <= '6')
      return true;
  }
  return false;
}

// The recording's header: the columns needed, or why not (message without the location).
std::string read_layout(std::string_view header, Layout& l) {
  std::map<std::string, std::size_t> at;
  for (std::string_view c : split(header)) {
    const std::string name(c);
    if (!at.emplace(name, l.names.size()).second) return "column '" + name + "' twice in the header";
    if (known_numeric(name)) l.numeric.push_back(l.names.size());
    l.names.push_back(name);
  }
  auto need = [&](const std::string& name, std::size_t& where) {
    const auto it = at.find(name);
    if (it == at.end()) return false;
    where = it->second;
    return true;
  };
  for (const char* name : {"t_s", "state", "mode"})
    if (!need(name, name[0] == 't' ? l.t : name[0] == 's' ? l.state : l.mode))
      return std::string("no column '") + name + "' in the header (not a pkmd recording?)";
  for (std::size_t j = 0; j < 6; ++j)
    if (!need("e" + std::to_string(j + 1), l.e[j])) return "no column 'e" + std::to_string(j + 1) + "' in the header";
  return {};
}

// A whole cell as a finite number, or why not.
std::string parse_finite(std::string_view cell, double& v) {
  const std::string quoted = "'" + std::string(cell) + "'";
  std::string_view digits = cell;
  if (!digits.empty() && digits.front() == '+') digits.remove_prefix(1);  // from_chars takes no '+'
  const char* end = digits.data() + digits.size();
  const auto r = std::from_chars(digits.data(), end, v);
  if (r.ec == std::errc::result_out_of_range) return "out of the range of a double: " + quoted;
  if (r.ec != std::errc() || r.ptr != end || digits.empty()) return "not a number: " + quoted;
  if (!std::isfinite(v)) return "not finite: " + quoted;
  return {};
}

// Reads pkmd's recording (columns by name: t_s, state, mode, e1..e6 needed). Only cycles in
// state "moving" count: the motion itself, as pkm-sim measures it. A bad cell, a row of the
// wrong length or a missing column refuses the file, naming file, line and column.
bool read_run(const std::string& path, Run& r, std::string& err) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    err = path + ": cannot read: " + std::generic_category().message(errno);
    return false;
  }
  // A FIFO or /dev/zero would never end; a directory is no recording.
  if (!S_ISREG(st.st_mode)) {
    err = path + ": not a regular file";
    return false;
  }
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    err = path + ": cannot read: " + std::generic_category().message(errno);
    return false;
  }
  const auto at = [&](std::size_t line, const std::string& what) {
    err = path + ":" + std::to_string(line) + ": " + what;
    return false;
  };
  const auto strip_cr = [](std::string& s) {
    if (!s.empty() && s.back() == '\r') s.pop_back();
  };
  std::string line;
  std::getline(f, line);
  strip_cr(line);
  Layout l;
  if (std::string why = read_layout(line, l); !why.empty()) return at(1, why);
  double t0 = -1;
  for (std::size_t line_no = 2; std::getline(f, line); ++line_no) {
    strip_cr(line);
    const std::vector<std::string_view> c = split(line);
    if (c.size() != l.names.size())
      return at(line_no, std::to_string(c.size()) + " cells; the header has " + std::to_string(l.names.size()));
    const auto cell_error = [&](std::size_t k, const std::string& why) {
      return at(line_no, "column " + std::to_string(k + 1) + " (" + l.names[k] + "): " + why);
    };
    std::vector<double> v(c.size(), 0.0);
    for (std::size_t k : l.numeric)
      if (std::string why = parse_finite(c[k], v[k]); !why.empty()) return cell_error(k, why);
    if (!pkmd::parse_control_mode(c[l.mode]))
      return cell_error(l.mode,
                        "unknown mode '" + std::string(c[l.mode]) + "' (" + pkmd::control_mode_list(", ") + ")");
    if (c[l.state] != "moving") continue;
    r.mode = std::string(c[l.mode]);
    const double t = v[l.t];
    if (t0 < 0) t0 = t;
    std::array<double, 7> row{t - t0};
    for (std::size_t j = 0; j < 6; ++j) {
      const double e = v[l.e[j]] * 1e6;  // e_j [um]
      r.sum_sq[j] += e * e;
      r.max[j] = std::max(r.max[j], std::abs(e));
      row[j + 1] = e;
    }
    r.trace.push_back(row);
    ++r.n;
  }
  if (f.bad()) {
    err = path + ": read error";
    return false;
  }
  if (r.n == 0) {
    err = path + ": no cycle in state moving";
    return false;
  }
  r.file = path;
  return true;
}

}  // namespace

int report(int argc, char** argv) {
  CLI::App app{
      "pkm-report: tracking-error table and figures from pkmd telemetry recordings (pkmctl record).\n"
      "Exit codes: 0 ok, 1 a bad command line, recording or output path (the message says which)."};
  std::vector<std::string> files;
  std::string plot_dir;
  bool as_json = false;
  app.add_option("recordings", files, "CSV recordings, one per run (e.g. pid, feedforward, decoupled)")->required();
  app.add_option("--plot", plot_dir, "write error figures (drives 1, 3, 6, as the paper's Figs. 6-7) here");
  app.add_flag("--json", as_json, "JSON output");
  if (const auto rc = pkmd::tools::parse_command_line(app, argc, argv)) return *rc;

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
  // Before anything is printed, after the input is known good (a bad recording creates
  // nothing): a bad output path is an error, not half a report.
  if (!plot_dir.empty()) {
    if (std::string why = pkmd::tools::prepare_output_dir(plot_dir); !why.empty()) {
      std::cerr << "pkm-report: --plot " << plot_dir << ": " << why << "\n";
      return 1;
    }
  }
  if (as_json) {
    nlohmann::json arr = nlohmann::json::array();
    for (const auto& r : runs) {
      nlohmann::json rms = nlohmann::json::array(), mx = nlohmann::json::array();
      for (std::size_t j = 0; j < 6; ++j) {
        rms.push_back(std::sqrt(r.sum_sq[j] / static_cast<double>(r.n)));
        mx.push_back(r.max[j]);
      }
      arr.push_back({{"file", r.file}, {"mode", r.mode}, {"cycles", r.n}, {"rms_error_um", rms}, {"max_error_um", mx}});
    }
    std::cout << pkmd::tools::json_line(nlohmann::json{{"runs", arr}}) << "\n";
  } else {
    std::printf("Tracking error per drive while moving (from pkmd's telemetry):\n%-12s %-7s", "mode", "");
    for (int j = 1; j <= 6; ++j) std::printf("  drive %d", j);
    std::printf("  sum|max\n");  // RMS rows: the sum over the drives; max rows: the largest
    for (const auto& r : runs) {
      double srms = 0, smax = 0;
      std::printf("%-12s %-7s", r.mode.c_str(), "RMS um");
      for (std::size_t j = 0; j < 6; ++j) {
        const double v = std::sqrt(r.sum_sq[j] / static_cast<double>(r.n));
        srms += v;
        std::printf(" %8.1f", v);
      }
      std::printf(" %8.1f\n%-12s %-7s", srms, "", "max um");
      for (std::size_t j = 0; j < 6; ++j) {
        smax = std::max(smax, r.max[j]);
        std::printf(" %8.1f", r.max[j]);
      }
      std::printf(" %8.1f\n", smax);
    }
  }
  if (!plot_dir.empty()) {
    std::vector<std::string> csvs;
    for (std::size_t k = 0; k < runs.size(); ++k) {
      // Two runs in one mode must not share (and overwrite) one data file.
      const auto& r = runs[k];
      const auto same = std::count_if(runs.begin(), runs.begin() + static_cast<std::ptrdiff_t>(k),
                                      [&](const Run& o) { return o.mode == r.mode; });
      const std::string out =
          plot_dir + "/errors-" + r.mode + (same ? "-" + std::to_string(same + 1) : std::string()) + ".csv";
      // Built in memory, written as a new file (a planted symlink is refused, never followed).
      std::ostringstream f;
      f << "t_s,e1_um,e2_um,e3_um,e4_um,e5_um,e6_um\n";
      for (const auto& row : r.trace) {
        for (std::size_t c = 0; c < row.size(); ++c) f << (c ? "," : "") << row[c];
        f << "\n";
      }
      if (const std::string why = pkmd::tools::write_output_file(out, f.str()); !why.empty()) {
        std::cerr << "pkm-report: " << out << ": " << why << "\n";
        return 1;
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

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkm-report", [&] { return report(argc, argv); });
}
