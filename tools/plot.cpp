// SPDX-License-Identifier: Apache-2.0
#include "plot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <system_error>

extern char** environ;

namespace pkmd::tools {
namespace {

bool is_control(char c) {
  const auto u = static_cast<unsigned char>(c);
  return u < 0x20 || u == 0x7f;
}

// A gnuplot single-quoted string: '' is a quote; nothing else is special in it except the end
// of the line, which ends the command. File names with a control character are refused before
// they get here (output_name_error, draw's checks); in titles one becomes '?'.
std::string quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("''") : std::string(1, is_control(c) ? '?' : c);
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

std::string errno_text(int e) { return std::generic_category().message(e); }

// The file names a script reads: refused with a control character (see quote).
std::string input_name_error(const std::string& path) {
  for (char c : path)
    if (is_control(c)) return "the data file name " + path + " has a control character";
  return {};
}

// Runs gnuplot on `script` with the PNG `png`, created here (create_output_file), as its
// standard output: the pngcairo terminal writes there when no `set output` names a file.
// gnuplot's warnings and errors are on its stderr, which is ours: never on stdout, where
// --json goes. On a failure the PNG just created is removed again.
std::string run(const std::string& png, const std::string& script) {
  std::string why;
  const int out = create_output_file(png, why);
  if (out < 0) return png + ": " + why;
  int in[2];
  if (::pipe2(in, O_CLOEXEC) != 0) {
    why = "cannot start gnuplot: " + errno_text(errno);
    ::close(out);
    ::unlink(png.c_str());
    return why;
  }
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, in[0], STDIN_FILENO);  // dup2 clears O_CLOEXEC on 0 and 1
  posix_spawn_file_actions_adddup2(&fa, out, STDOUT_FILENO);
  char arg0[] = "gnuplot";
  char* argv[] = {arg0, nullptr};
  pid_t pid = -1;
  const int spawned = ::posix_spawnp(&pid, "gnuplot", &fa, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  ::close(in[0]);
  ::close(out);
  int status = 0;
  if (spawned == 0) {
    // A gnuplot that exits early must be an error message, not a SIGPIPE.
    struct sigaction ignore {
    }, before{};
    ignore.sa_handler = SIG_IGN;
    ::sigaction(SIGPIPE, &ignore, &before);
    std::string_view left = script;
    while (!left.empty()) {
      const ssize_t n = ::write(in[1], left.data(), left.size());
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;  // gnuplot is gone: its exit status says why
      left.remove_prefix(static_cast<std::size_t>(n));
    }
    ::close(in[1]);
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    ::sigaction(SIGPIPE, &before, nullptr);
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return {};
  } else {
    ::close(in[1]);
  }
  ::unlink(png.c_str());  // ours, created above: half a figure is no figure
  if (spawned == ENOENT || (spawned == 0 && WIFEXITED(status) && WEXITSTATUS(status) == 127))
    return "gnuplot not found (apt-get install gnuplot-nox)";
  if (spawned != 0) return "cannot start gnuplot: " + errno_text(spawned);
  return "gnuplot failed (its messages are above)";
}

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

std::string output_name_error(const std::string& path) {
  for (char c : path)
    if (is_control(c)) {
      char b[8];
      std::snprintf(b, sizeof b, "0x%02x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      return std::string("the name has a control character (") + b + "): refused, an output file's name must have none";
    }
  return {};
}

std::string prepare_output_dir(const std::string& dir) {
  namespace fs = std::filesystem;
  if (dir.empty()) return "empty directory name";
  if (std::string why = output_name_error(dir); !why.empty()) return why;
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
  if (std::string why = output_name_error(path); !why.empty()) return why;
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) return "is a directory";
    if (S_ISLNK(st.st_mode)) return "is a symbolic link: refused, an output file never follows one";
    if (!S_ISREG(st.st_mode)) return "exists and is not a regular file: refused";
  }
  const fs::path parent = fs::path(path).has_parent_path() ? fs::path(path).parent_path() : fs::path(".");
  if (std::string why = blocked_by_file(parent); !why.empty()) return why;
  if (!fs::exists(parent, ec)) return "no such directory " + parent.string();
  if (fs::exists(path, ec) ? ::access(path.c_str(), W_OK) != 0 : ::access(parent.c_str(), W_OK | X_OK) != 0)
    return "cannot write it: " + errno_text(errno);
  return {};
}

int create_output_file(const std::string& path, std::string& why) {
  if (path.empty()) {
    why = "empty file name";
    return -1;
  }
  if (why = output_name_error(path); !why.empty()) return -1;
  // An earlier regular file of the name: replaced (see plot.hpp); anything else: refused.
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (S_ISLNK(st.st_mode)) {
      why = "is a symbolic link: refused, an output file never follows one";
      return -1;
    }
    if (!S_ISREG(st.st_mode)) {
      why = S_ISDIR(st.st_mode) ? "is a directory" : "exists and is not a regular file: refused";
      return -1;
    }
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
      why = "cannot replace the earlier file: " + errno_text(errno);
      return -1;
    }
  }
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd >= 0) return fd;
  const int e = errno;
  why = e == EEXIST ? "something was created at the name meanwhile (a file or a symbolic link): refused"
                    : "cannot create it: " + errno_text(e);
  return -1;
}

std::string write_output_file(const std::string& path, std::string_view text) {
  std::string why;
  const int fd = create_output_file(path, why);
  if (fd < 0) return why;
  while (!text.empty() && why.empty()) {
    const ssize_t n = ::write(fd, text.data(), text.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      why = "write failed: " + errno_text(n < 0 ? errno : EIO);
    else
      text.remove_prefix(static_cast<std::size_t>(n));
  }
  if (::close(fd) != 0 && why.empty()) why = "close failed: " + errno_text(errno);
  if (!why.empty()) ::unlink(path.c_str());  // ours, created above: an incomplete file is no data
  return why;
}

std::string draw(const Figure& f) {
  if (std::string why = input_name_error(f.csv); !why.empty()) return why;
  std::ostringstream gp;
  gp << "set terminal pngcairo size " << f.width << "," << f.height
     << " noenhanced\nset datafile separator ','\nset key autotitle columnhead\n";
  panel(gp, f);
  return run(f.png, gp.str());
}

std::string draw_stacked(const std::string& png, const std::vector<Figure>& panels, int width, int panel_height) {
  for (const auto& f : panels)
    if (std::string why = input_name_error(f.csv); !why.empty()) return why;
  std::ostringstream gp;
  gp << "set terminal pngcairo size " << width << "," << panel_height * static_cast<int>(panels.size())
     << " noenhanced\nset datafile separator ','\nset multiplot layout " << panels.size() << ",1\n";
  for (const auto& f : panels) panel(gp, f);
  gp << "unset multiplot\n";
  return run(png, gp.str());
}

std::string draw_files(const std::string& png, const std::string& title, const std::string& xlabel,
                       const std::string& ylabel, const std::vector<std::pair<std::string, std::string>>& series,
                       int column, int width, int height) {
  for (const auto& s : series)
    if (std::string why = input_name_error(s.first); !why.empty()) return why;
  std::ostringstream gp;
  gp << "set terminal pngcairo size " << width << "," << height << " noenhanced\nset datafile separator ','\nset title "
     << quote(title) << "\nset xlabel " << quote(xlabel) << "\nset ylabel " << quote(ylabel)
     << "\nset grid\nset key outside right\nplot ";
  for (std::size_t i = 0; i < series.size(); ++i)
    gp << (i ? ", " : "") << quote(series[i].first) << " every ::1 using 1:" << column << " with lines lw "
       << (i + 1 == series.size() ? 1 : 2) << " title " << quote(series[i].second);
  gp << "\n";
  return run(png, gp.str());
}

}  // namespace pkmd::tools
