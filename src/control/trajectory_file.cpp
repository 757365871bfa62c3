#include "pkmd/control/trajectory_file.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <system_error>

#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd {

namespace {

constexpr std::array<const char*, 7> kColumns = {"t", "x", "y", "z", "a", "b", "c"};

std::string_view trim(std::string_view s) {
  const auto ws = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!s.empty() && ws(s.front())) s.remove_prefix(1);
  while (!s.empty() && ws(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_commas(std::string_view s) {
  std::vector<std::string_view> out;
  for (;;) {
    const std::size_t pos = s.find(',');
    out.push_back(trim(s.substr(0, pos)));
    if (pos == std::string_view::npos) return out;
    s.remove_prefix(pos + 1);
  }
}

bool equals_ci(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto lower = [](char c) { return c >= 'A' && c <= 'Z' ? static_cast<char>(c - 'A' + 'a') : c; };
    if (lower(a[i]) != lower(b[i])) return false;
  }
  return true;
}

// A field that is a whole number, or nothing: "1.5x" and "" are errors.
bool parse_double(std::string_view s, double& v) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);  // from_chars does not take a leading '+'
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v);
  return r.ec == std::errc() && r.ptr == end;
}

// Numbers for messages: `digits` significant (g) or after the point (f).
std::string g(double v, int digits = 6) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}
std::string f4(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4f", v);
  return buf;
}

}  // namespace

Expected<TrajectoryFile> TrajectoryFile::load(const Model& model, const std::string& path,
                                              const FileLimits& limits) {
  // The supervisor reads it between requests: a FIFO or a device would stall it (and its
  // watchdog) until someone writes, and /dev/zero would fill memory locked by mlockall.
  const auto cannot_open = [&](int err) {
    return Expected<TrajectoryFile>::failure(path + ": cannot open the trajectory file: " +
                                             std::generic_category().message(err));
  };
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return cannot_open(errno);
  if (!S_ISREG(st.st_mode))
    return Expected<TrajectoryFile>::failure(path + ": not a regular file (a FIFO, a device or a directory): refused");
  if (st.st_size > static_cast<off_t>(kMaxFileBytes))
    return Expected<TrajectoryFile>::failure(path + ": " + std::to_string(st.st_size / (1024 * 1024)) +
                                             " MiB, more than a trajectory file may have (" +
                                             std::to_string(kMaxFileBytes / (1024 * 1024)) + " MiB)");
  std::ifstream in(path, std::ios::binary);
  if (!in) return cannot_open(errno);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return Expected<TrajectoryFile>::failure(path + ": read error");
  return parse(model, ss.str(), limits, path);
}

Expected<TrajectoryFile> TrajectoryFile::parse(const Model& model, std::string_view text,
                                               const FileLimits& lim, const std::string& name) {
  using R = Expected<TrajectoryFile>;
  const auto at_line = [&](int line, const std::string& what) {
    return R::failure(name + ":" + std::to_string(line) + ": " + what);
  };
  const auto bad_limit = [](double x) { return !std::isfinite(x) || x <= 0.0; };
  if (bad_limit(lim.max_linear_velocity) || bad_limit(lim.max_linear_acceleration) ||
      bad_limit(lim.max_angular_velocity) || bad_limit(lim.max_angular_acceleration) ||
      bad_limit(lim.check_period))
    return R::failure(name + ": file limits must be finite and > 0");

  TrajectoryFile f;
  f.model_ = model;
  std::vector<int> lines;  // source line of each row, for messages
  std::vector<double> t_raw;
  bool first = true;
  int line_no = 0;
  IkData<double> ik;
  while (!text.empty()) {
    ++line_no;
    const std::size_t nl = text.find('\n');
    std::string_view line = text.substr(0, nl);
    text.remove_prefix(nl == std::string_view::npos ? text.size() : nl + 1);
    if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    line = trim(line);
    if (line.empty()) continue;
    const std::vector<std::string_view> fields = split_commas(line);
    const bool was_first = first;
    first = false;
    // A header is allowed as the first line; a line starting with a letter is taken as one.
    const char c0 = fields[0].empty() ? '\0' : fields[0].front();
    if (was_first && ((c0 >= 'a' && c0 <= 'z') || (c0 >= 'A' && c0 <= 'Z'))) {
      bool ok = fields.size() == kColumns.size();
      for (std::size_t i = 0; ok && i < kColumns.size(); ++i) ok = equals_ci(fields[i], kColumns[i]);
      if (!ok) return at_line(line_no, "header must be 't,x,y,z,a,b,c', got '" + std::string(line) + "'");
      continue;
    }
    if (fields.size() != kColumns.size())
      return at_line(line_no, "expected 7 columns t,x,y,z,a,b,c, found " + std::to_string(fields.size()));
    std::array<double, 7> v{};
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (!parse_double(fields[i], v[i]))
        return at_line(line_no, std::string("column '") + kColumns[i] + "': not a number: '" +
                                    std::string(fields[i]) + "'");
      if (!std::isfinite(v[i]))
        return at_line(line_no, std::string("column '") + kColumns[i] + "': not finite: '" +
                                    std::string(fields[i]) + "'");
    }
    if (!t_raw.empty() && !(v[0] > t_raw.back()))
      return at_line(line_no, "time " + g(v[0], 9) + " s is not after the previous row's " + g(t_raw.back(), 9) + " s" +
                                  " (line " + std::to_string(lines.back()) + ")");
    Pose p;
    p << v[1], v[2], v[3], v[4], v[5], v[6];
    const KinStatus ks = inverse_kinematics_checked(model, p, ik);
    if (ks != KinStatus::ok) {
      std::string why = std::string("pose unreachable: ") + to_string(ks);
      const Machine& m = model.machine;
      for (int j = 0; j < kNumStruts; ++j) {
        const double q = ik.q(j);
        if (q < m.stroke_min || q > m.stroke_max) {
          why += " (strut " + std::to_string(j) + ": q = " + f4(q) + " m, stroke [" + g(m.stroke_min) + ", " +
                 g(m.stroke_max) + "] m)";
          break;
        }
      }
      return at_line(line_no, why);
    }
    t_raw.push_back(v[0]);
    f.poses_.push_back(p);
    lines.push_back(line_no);
  }
  const std::size_t n = t_raw.size();
  if (n < 2) return R::failure(name + ": needs at least two rows, found " + std::to_string(n));
  f.times_.resize(n);
  for (std::size_t i = 0; i < n; ++i) f.times_[i] = t_raw[i] - t_raw[0];
  for (std::size_t i = 1; i < n; ++i)
    if (!(f.times_[i] > f.times_[i - 1]))  // shifting can merge nearly equal huge times
      return at_line(lines[i], "time step too small to resolve after shifting to the first row");

  // Rates at the rows: three-point estimates inside, rest at the ends.
  std::vector<Vec6> vel(n, Vec6::Zero()), acc(n, Vec6::Zero());
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double h0 = f.times_[i] - f.times_[i - 1], h1 = f.times_[i + 1] - f.times_[i];
    const Vec6 d0 = (f.poses_[i] - f.poses_[i - 1]) / h0;
    const Vec6 d1 = (f.poses_[i + 1] - f.poses_[i]) / h1;
    vel[i] = (h1 * d0 + h0 * d1) / (h0 + h1);
    acc[i] = 2.0 * (d1 - d0) / (h0 + h1);
  }
  f.segments_.resize(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    Segment& s = f.segments_[i];
    const double h = f.times_[i + 1] - f.times_[i];
    s.h = h;
    const Vec6 d = f.poses_[i + 1] - f.poses_[i];
    const Vec6 v0 = vel[i] * h, v1 = vel[i + 1] * h;             // scaled to tau
    const Vec6 a0 = acc[i] * (h * h), a1 = acc[i + 1] * (h * h);
    s.c.col(0) = f.poses_[i];
    s.c.col(1) = v0;
    s.c.col(2) = 0.5 * a0;
    s.c.col(3) = 10.0 * d - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1;
    s.c.col(4) = -15.0 * d + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1;
    s.c.col(5) = 6.0 * d - 3.0 * (v0 + v1) - 0.5 * (a0 - a1);
  }

  // Limits of the interpolated motion, at check_period inside every segment and at its ends.
  TrajectorySample smp;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double h = f.segments_[i].h;
    const long steps = std::max(1L, static_cast<long>(std::ceil(h / lim.check_period)));
    for (long k = 0; k <= steps; ++k) {
      const double tau = static_cast<double>(k) / static_cast<double>(steps);
      Pose p;
      Vec6 v, a;
      f.evaluate(i, tau, p, v, a);
      set_from_pose_rates(model, p, v, a, smp);
      const double t = f.times_[i] + tau * h;
      const struct {
        double value, limit;
        const char* what;
        const char* unit;
      } checks[] = {{smp.twist.head<3>().norm(), lim.max_linear_velocity, "TCP speed", "m/s"},
                    {smp.accel.head<3>().norm(), lim.max_linear_acceleration, "TCP acceleration", "m/s^2"},
                    {smp.twist.tail<3>().norm(), lim.max_angular_velocity, "angular velocity", "rad/s"},
                    {smp.accel.tail<3>().norm(), lim.max_angular_acceleration, "angular acceleration", "rad/s^2"}};
      for (const auto& c : checks) {
        if (!(c.value <= c.limit)) {
          return R::failure(name + ":" + std::to_string(lines[i]) + "-" + std::to_string(lines[i + 1]) + ": " +
                            c.what + " " + g(c.value, 4) + " " + c.unit + " at t = " + f4(t) + " s exceeds the limit " +
                            g(c.limit, 4) + " " + c.unit + " (rows at t = " + f4(f.times_[i]) + " and " +
                            f4(f.times_[i + 1]) + " s)");
        }
      }
    }
  }
  return f;
}

void TrajectoryFile::evaluate(std::size_t seg, double tau, Pose& p, Vec6& v, Vec6& a) const noexcept {
  const Segment& s = segments_[seg];
  // Horner in tau for the polynomial and its first two derivatives.
  p = s.c.col(5);
  v = 5.0 * s.c.col(5);
  a = 20.0 * s.c.col(5);
  for (int k = 4; k >= 0; --k) {
    p = p * tau + s.c.col(k);
    if (k >= 1) v = v * tau + static_cast<double>(k) * s.c.col(k);
    if (k >= 2) a = a * tau + static_cast<double>(k * (k - 1)) * s.c.col(k);
  }
  v /= s.h;
  a /= s.h * s.h;
}

void TrajectoryFile::sample(double t, TrajectorySample& out) const noexcept {
  if (times_.empty()) return;
  if (!(t > 0.0)) {
    set_at_rest(model_, poses_.front(), out);
    return;
  }
  if (t >= times_.back()) {
    set_at_rest(model_, poses_.back(), out);
    return;
  }
  // The segment [t_i, t_{i+1}) holding t.
  const auto it = std::upper_bound(times_.begin(), times_.end(), t);
  const std::size_t i = static_cast<std::size_t>(it - times_.begin()) - 1;
  Pose p;
  Vec6 v, a;
  evaluate(i, (t - times_[i]) / segments_[i].h, p, v, a);
  set_from_pose_rates(model_, p, v, a, out);
}

}  // namespace pkmd
