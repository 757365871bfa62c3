// SPDX-License-Identifier: Apache-2.0
#include "default_paths.hpp"

#include <fcntl.h>
#include <limits.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <filesystem>

namespace pkmd::tools {
namespace {

constexpr std::size_t kMaxMarkerBytes = 4096;  // three short lines; more is not a marker of ours

// The marker's text, or empty: read only if it is a regular file, at most kMaxMarkerBytes.
std::string read_marker(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) return {};
  std::string text;
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode)) {
    std::array<char, kMaxMarkerBytes> buf{};
    std::size_t got = 0;
    while (got < buf.size()) {
      const ssize_t n = ::read(fd, buf.data() + got, buf.size() - got);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      got += static_cast<std::size_t>(n);
    }
    text.assign(buf.data(), got);
  }
  ::close(fd);
  return text;
}

bool exists(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0;
}

}  // namespace

std::string marker_value(std::string_view text, std::string_view key) {
  while (!text.empty()) {
    const std::size_t nl = text.find('\n');
    std::string_view line = text.substr(0, nl);
    text = nl == std::string_view::npos ? std::string_view() : text.substr(nl + 1);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty() || line.front() == '#') continue;
    if (line.size() > key.size() && line.substr(0, key.size()) == key && line[key.size()] == '=')
      return std::string(line.substr(key.size() + 1));
  }
  return {};
}

std::string install_prefix(std::string_view exe, std::string_view bindir, std::string_view prefix) {
  namespace fs = std::filesystem;
  const fs::path bin(bindir);
  if (exe.empty() || bin.is_absolute()) return std::string(prefix);
  fs::path p = fs::path(exe).parent_path();
  for (const fs::path& part : bin.lexically_normal()) {
    if (part.empty() || part == ".") continue;
    p /= "..";
  }
  std::string s = p.lexically_normal().string();
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

std::string install_path(std::string_view prefix, std::string_view dir, bool sysconf) {
  namespace fs = std::filesystem;
  if (fs::path(dir).is_absolute()) return fs::path(dir).lexically_normal().string();
  std::string pre(prefix);
  while (!pre.empty() && pre.back() == '/') pre.pop_back();
  if (sysconf && (pre.empty() || pre == "/usr")) return (fs::path("/") / dir).lexically_normal().string();
  return (fs::path(pre.empty() ? "/" : pre) / dir).lexically_normal().string();
}

DefaultSpec config_spec(const build_info::InstallLayout& layout) {
  return {std::string(layout.sysconfdir) + "/pkmd", "pkmd.yaml", true, "config"};
}

DefaultSpec web_spec(const build_info::InstallLayout& layout) {
  return {std::string(layout.datadir) + "/pkmd/web", "", false, "web"};
}

std::vector<std::string> default_candidates(std::string_view exe, std::string_view build_tree_value,
                                            const build_info::InstallLayout& layout, const DefaultSpec& spec) {
  if (!exe.empty() && !build_tree_value.empty()) return {std::string(build_tree_value)};
  const std::string dir = install_path(install_prefix(exe, layout.bindir, layout.prefix), spec.dir, spec.sysconf);
  return {spec.name.empty() ? dir : (std::filesystem::path(dir) / spec.name).string()};
}

DefaultFile resolve_default(std::string_view exe, const build_info::InstallLayout& layout, const DefaultSpec& spec) {
  DefaultFile d;
  std::string marker;
  if (!exe.empty()) {
    const std::filesystem::path dir = std::filesystem::path(exe).parent_path();
    marker = marker_value(read_marker((dir / kBuildTreeMarker).string()), spec.key);
  }
  d.build_tree = !marker.empty();
  d.tried = default_candidates(exe, marker, layout, spec);
  d.path = d.tried.front();
  for (const std::string& c : d.tried) {
    if (exists(c)) {
      d.path = c;
      d.found = true;
      break;
    }
  }
  return d;
}

std::string self_exe() {
  std::array<char, PATH_MAX> buf{};
  const ssize_t n = ::readlink("/proc/self/exe", buf.data(), buf.size());
  // Truncated (== size) is as good as unknown.
  if (n <= 0 || static_cast<std::size_t>(n) >= buf.size()) return {};
  std::string p(buf.data(), static_cast<std::size_t>(n));
  constexpr std::string_view kDeleted = " (deleted)";
  if (p.size() > kDeleted.size() && p.compare(p.size() - kDeleted.size(), kDeleted.size(), kDeleted) == 0)
    p.resize(p.size() - kDeleted.size());
  return p;
}

DefaultFile default_config() {
  const build_info::InstallLayout l = build_info::install_layout();
  return resolve_default(self_exe(), l, config_spec(l));
}

DefaultFile default_web_assets() {
  const build_info::InstallLayout l = build_info::install_layout();
  return resolve_default(self_exe(), l, web_spec(l));
}

std::string describe_default(const DefaultFile& d) {
  std::string s = d.path;
  s += d.build_tree ? " (the source tree's: this runs from the build tree)" : " (installed)";
  if (!d.found) s += ", not found";
  return s;
}

std::string missing_default(const DefaultFile& d, std::string_view what, std::string_view option,
                            std::string_view metavar) {
  std::string s = "no ";
  s.append(option).append(" given, and the default ").append(what).append(" does not exist (tried ");
  for (std::size_t i = 0; i < d.tried.size(); ++i) s.append(i ? ", " : "").append(d.tried[i]);
  s.append("); give one with ").append(option).append(" ").append(metavar);
  return s;
}

}  // namespace pkmd::tools
