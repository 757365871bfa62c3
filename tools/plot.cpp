#include "plot.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <system_error>

namespace pkmd::tools {
namespace {

std::string quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("''") : std::string(1, c);
  return out + "'";
}

void panel(std::ostringstream& gp, const Figure& f) {
  gp << "set title " << quote(f.title) << "\nset xlabel " << quote(f.xlabel) << "\nset ylabel " << quote(f.ylabel)
     << "\nset grid\nset key outside right\nplot ";
  for (std::size_t i = 0; i < f.series.size(); ++i) {
    const auto& s = f.series[i];
    gp << (i ? ", " : "") << quote(f.csv) << " using " << f.x_column << ":" << s.column << " with "
       << (s.style.empty() ? "lines lw 2" : s.style) << " title " << quote(s.title);
  }
  gp << "\n";
}

std::string run(const std::string& script) {
  // gnuplot's warnings and errors are on its stderr, which is ours: never on stdout, where
  // --json goes. Its stdout carries only a plot whose output file did not open: dropped.
  FILE* p = popen("gnuplot >/dev/null", "w");
  if (!p) return "cannot start gnuplot";
  // A gnuplot that is missing or exits early must be an error message, not a SIGPIPE.
  struct sigaction ignore {
  }, before{};
  ignore.sa_handler = SIG_IGN;
  ::sigaction(SIGPIPE, &ignore, &before);
  std::fputs(script.c_str(), p);
  const int rc = pclose(p);
  ::sigaction(SIGPIPE, &before, nullptr);
  if (rc == 0) return {};
  if (WIFEXITED(rc) && WEXITSTATUS(rc) == 127) return "gnuplot not found (apt-get install gnuplot-nox)";
  return "gnuplot failed (its messages are above)";
}

std::string errno_text(int e) { return std::generic_category().message(e); }

// The nearest existing ancestor of p must be a directory: names the file in the way.
std::string blocked_by_file(const std::filesystem::path& p) {
  std::error_code ec;
  for (auto a = p; !a.empty() && a != a.parent_path(); a = a.parent_path()) {
    if (!std::filesystem::exists(a, ec)) continue;
    if (!std::filesystem::is_directory(a, ec)) return a.string() + " is not a directory";
    return {};
  }
  return {};
}

}  // namespace

std::string prepare_output_dir(const std::string& dir) {
  namespace fs = std::filesystem;
  if (dir.empty()) return "empty directory name";
  if (std::string why = blocked_by_file(dir); !why.empty()) return why;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return "cannot create the directory: " + ec.message();
  if (::access(dir.c_str(), W_OK | X_OK) != 0) return "cannot write in it: " + errno_text(errno);
  return {};
}

std::string check_output_file(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (path.empty()) return "empty file name";
  if (fs::is_directory(path, ec)) return "is a directory";
  const fs::path parent = fs::path(path).has_parent_path() ? fs::path(path).parent_path() : fs::path(".");
  if (std::string why = blocked_by_file(parent); !why.empty()) return why;
  if (!fs::exists(parent, ec)) return "no such directory " + parent.string();
  if (fs::exists(path, ec) ? ::access(path.c_str(), W_OK) != 0 : ::access(parent.c_str(), W_OK | X_OK) != 0)
    return "cannot write it: " + errno_text(errno);
  return {};
}

std::string draw(const Figure& f) {
  std::ostringstream gp;
  gp << "set terminal pngcairo size " << f.width << "," << f.height << " noenhanced\nset output " << quote(f.png)
     << "\nset datafile separator ','\nset key autotitle columnhead\n";
  panel(gp, f);
  return run(gp.str());
}

std::string draw_stacked(const std::string& png, const std::vector<Figure>& panels, int width, int panel_height) {
  std::ostringstream gp;
  gp << "set terminal pngcairo size " << width << "," << panel_height * static_cast<int>(panels.size())
     << " noenhanced\nset output " << quote(png) << "\nset datafile separator ','\nset multiplot layout "
     << panels.size() << ",1\n";
  for (const auto& f : panels) panel(gp, f);
  gp << "unset multiplot\n";
  return run(gp.str());
}

std::string draw_files(const std::string& png, const std::string& title, const std::string& xlabel,
                       const std::string& ylabel, const std::vector<std::pair<std::string, std::string>>& series,
                       int column, int width, int height) {
  std::ostringstream gp;
  gp << "set terminal pngcairo size " << width << "," << height << " noenhanced\nset output " << quote(png)
     << "\nset datafile separator ','\nset title " << quote(title) << "\nset xlabel " << quote(xlabel)
     << "\nset ylabel " << quote(ylabel) << "\nset grid\nset key outside right\nplot ";
  for (std::size_t i = 0; i < series.size(); ++i)
    gp << (i ? ", " : "") << quote(series[i].first) << " every ::1 using 1:" << column << " with lines lw "
       << (i + 1 == series.size() ? 1 : 2) << " title " << quote(series[i].second);
  gp << "\n";
  return run(gp.str());
}

}  // namespace pkmd::tools
