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
#include <vector>

// The project's one escaping of outside text for messages (header-only; this library has no
// include path of its own to the project's headers).
#include "pkmd/common/escaped.hpp"

extern char** environ;

namespace pkmd::tools {
namespace {

// A file as the run knows it: by identity when it exists (dev, ino; name empty), else by its
// directory's identity and the name in it, else (nothing of it there) by its absolute, normal
// path (dev = ino = 0).
struct FileKey {
  dev_t dev = 0;
  ino_t ino = 0;
  std::string name;
  bool operator==(const FileKey&) const = default;
};

FileKey key_of(const std::string& path) {
  namespace fs = std::filesystem;
  struct stat st {};
  // Through a symbolic link: the file it names is the one that would be replaced or read.
  if (::stat(path.c_str(), &st) == 0 || ::lstat(path.c_str(), &st) == 0) return {st.st_dev, st.st_ino, {}};
  const fs::path p(path);
  const std::string name = p.filename().string();
  const fs::path parent = p.has_parent_path() ? p.parent_path() : fs::path(".");
  if (!name.empty() && name != "." && name != ".." && ::stat(parent.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    return {st.st_dev, st.st_ino, name};
  std::error_code ec;
  fs::path a = fs::absolute(p, ec);
  if (ec) a = p;
  return {0, 0, a.lexically_normal().string()};
}

// The inputs and the outputs written so far (the tools are single-threaded, one run each).
struct Known {
  FileKey key;
  std::string path, label;
};
std::vector<Known>& inputs() {
  static std::vector<Known> v;
  return v;
}
std::vector<Known>& written() {
  static std::vector<Known> v;
  return v;
}

std::string shown(const Known& k) { return k.label + " " + pkmd::escaped(k.path); }

// Removes an output this run created and failed to complete (a figure gnuplot did not draw):
// its name, and its entry (the inode may be reused by a file that is not ours).
void remove_own(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0)
    std::erase_if(written(), [&](const Known& k) { return k.key == FileKey{st.st_dev, st.st_ino, {}}; });
  ::unlink(path.c_str());
}

// Why the existing file `key` may not be replaced, or empty.
std::string taken_by(const FileKey& key) {
  for (const Known& k : inputs())
    if (k.key == key)
      return "is the same file as the input " + shown(k) + ": refused, an output never replaces an input of its run";
  for (const Known& k : written())
    if (k.key == key)
      return "is the same file as " + shown(k) +
             ", written earlier in this run: refused, one run never writes a file twice";
  return {};
}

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
    remove_own(png);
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
  remove_own(png);  // ours, created above: half a figure is no figure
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

void note_input(const std::string& path, const std::string& label) {
  struct stat st {};
  if (path.empty() || ::stat(path.c_str(), &st) != 0) return;
  inputs().push_back({{st.st_dev, st.st_ino, {}}, path, label});
}

void note_output(int fd, const std::string& path, const std::string& label) {
  struct stat st {};
  if (::fstat(fd, &st) == 0) written().push_back({{st.st_dev, st.st_ino, {}}, path, label});
}

std::string planned_outputs_error(const std::vector<PlannedOutput>& planned) {
  std::vector<FileKey> keys;
  keys.reserve(planned.size());
  for (std::size_t i = 0; i < planned.size(); ++i) {
    const PlannedOutput& o = planned[i];
    FileKey key = key_of(o.path);
    if (key.name.empty())  // it exists: an input's or an earlier output's?
      if (std::string why = taken_by(key); !why.empty()) return o.label + " " + pkmd::escaped(o.path) + ": " + why;
    for (std::size_t j = 0; j < i; ++j)
      if (keys[j] == key)
        return o.label + " " + pkmd::escaped(o.path) + ": is the same file as " + planned[j].label + " " +
               pkmd::escaped(planned[j].path) +
               ": refused, two outputs of one run never share a file (choose another name)";
    keys.push_back(std::move(key));
  }
  return {};
}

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
    if (!S_ISREG(st.st_mode))
      return std::string("exists and is ") + file_kind(st.st_mode) + ", not a regular file: refused";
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
      why = S_ISDIR(st.st_mode)
                ? std::string("is a directory")
                : std::string("exists and is ") + file_kind(st.st_mode) + ", not a regular file: refused";
      return -1;
    }
    if (why = taken_by({st.st_dev, st.st_ino, {}}); !why.empty()) return -1;
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
      why = "cannot replace the earlier file: " + errno_text(errno);
      return -1;
    }
  }
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd >= 0) {
    note_output(fd, path, "the output");
    return fd;
  }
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
  if (!why.empty()) remove_own(path);  // ours, created above: an incomplete file is no data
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
