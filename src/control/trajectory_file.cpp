// SPDX-License-Identifier: Apache-2.0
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

#include "pkmd/common/quoted_text.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/model/regular_file.hpp"

namespace pkmd {

namespace {

constexpr std::array<const char*, 7> kColumns = {"t", "x", "y", "z", "a", "b", "c"};

std::string_view trim(std::string_view s) {
  const auto ws = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!s.empty() && ws(s.front())) s.remove_prefix(1);
  while (!s.empty() && ws(s.back())) s.remove_suffix(1);
  return s;
}

// The fields of a row; only called once the count is known to be right (a line of 16 million
// commas would otherwise be 16 million views).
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

constexpr std::string_view kBom = "\xEF\xBB\xBF";
// Bytes scanned between two keep_alive calls when a line is long (a 32 MiB line is one row).
constexpr std::size_t kKeepAliveBytes = 256 * 1024;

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

Expected<TrajectoryFile> TrajectoryFile::load(const Model& model, const std::string& path, const FileLimits& limits,
                                              const KeepAlive& keep_alive) {
  // The supervisor reads it between requests: a FIFO or a device would stall it (and its
  // watchdog) until someone writes, and /dev/zero would fill memory locked by mlockall.
  // The name as a client chose it: escaped and bounded in every message.
  const std::string shown = shown_path(path);
  const auto cannot_open = [&](int err) {
    return Expected<TrajectoryFile>::failure(
        shown + ": cannot open the trajectory file: " + std::generic_category().message(err));
  };
  // The system calls take the path up to its first NUL: another file than the one named.
  if (path.find('\0') != std::string::npos)
    return Expected<TrajectoryFile>::failure(shown + ": the file name contains a NUL byte: refused");
  // Judged on the opened descriptor, read without blocking and to at most the limit: a name
  // checked and then swapped for a FIFO or a link to /dev/zero, or /proc/kmsg (a "regular"
  // file whose read waits), must not hold the supervisor.
  RegularFileRead r = read_regular_file(path, kMaxFileBytes);
  const auto too_big = [&](const std::string& size) {
    return Expected<TrajectoryFile>::failure(shown + ": " + size + ", more than a trajectory file may have (" +
                                             std::to_string(kMaxFileBytes) +
                                             " bytes = " + std::to_string(kMaxFileBytes / (1024 * 1024)) + " MiB)");
  };
  switch (r.status) {
    case RegularFileRead::Status::ok: break;
    case RegularFileRead::Status::cannot_open: return cannot_open(r.err);
    case RegularFileRead::Status::not_regular:
      return Expected<TrajectoryFile>::failure(shown + ": not a regular file (it is " + file_kind(r.mode) +
                                               "; a FIFO, a device or a directory is refused)");
    case RegularFileRead::Status::too_big: {
      // In bytes: rounded to MiB, a file over the limit could read as the limit itself.
      char mib[32];
      std::snprintf(mib, sizeof mib, "%.1f", static_cast<double>(r.size) / (1024.0 * 1024.0));
      return too_big(std::to_string(r.size) + " bytes (" + mib + " MiB)");
    }
    case RegularFileRead::Status::grew: return too_big("more than the limit (it grew while being read)");
    case RegularFileRead::Status::read_error:
      return Expected<TrajectoryFile>::failure(
          shown + ": cannot read the trajectory file: " + std::generic_category().message(r.err) +
          (r.err == EAGAIN ? " (a special file that would block: refused)" : ""));
  }
  return parse(model, r.text, limits, path, keep_alive);
}

Expected<TrajectoryFile> TrajectoryFile::parse(const Model& model, std::string_view text, const FileLimits& lim,
                                               const std::string& name, const KeepAlive& keep_alive) {
  long work = 0;  // rows and samples since the start, for keep_alive
  const auto tick = [&] {
    if (keep_alive && ++work % kKeepAliveSamples == 0) keep_alive();
  };
  using R = Expected<TrajectoryFile>;
  const std::string shown = shown_path(name);
  const auto at_line = [&](int line, const std::string& what) {
    return R::failure(shown + ":" + std::to_string(line) + ": " + what);
  };
  const auto bad_limit = [](double x) { return !std::isfinite(x) || x <= 0.0; };
  if (bad_limit(lim.max_linear_velocity) || bad_limit(lim.max_linear_acceleration) ||
      bad_limit(lim.max_angular_velocity) || bad_limit(lim.max_angular_acceleration) || bad_limit(lim.check_period) ||
      bad_limit(lim.max_duration))
    return R::failure(shown + ": file limits must be finite and > 0");
  // What the check below may sample, bounded before anything is parsed: the span is at most
  // max_duration and rows are at least check_period apart (two samples each at least).
  if (!(lim.max_duration / lim.check_period <= static_cast<double>(kMaxCheckSamples) / 3.0))
    return R::failure(shown + ": file limits: a " + g(lim.max_duration) + " s span checked every " +
                      g(lim.check_period) + " s would take more than the " + std::to_string(kMaxCheckSamples) +
                      " samples a check may take");
  if (text.size() > kMaxFileBytes)
    return R::failure(shown + ": " + std::to_string(text.size()) + " bytes, more than a trajectory file may have (" +
                      std::to_string(kMaxFileBytes) + " bytes)");
  // A byte order mark (editors on Windows write one) is no part of the first field.
  const bool bom = text.substr(0, kBom.size()) == kBom;
  if (bom) text.remove_prefix(kBom.size());

  TrajectoryFile f;
  f.model_ = model;
  std::vector<int> lines;  // source line of each row, for messages
  std::vector<double> t_raw;
  // Rows beyond what the span and spacing limits allow are refused before they are stored:
  // reserved for no more of them (a file of 32 million empty lines would otherwise reserve 2 GB).
  const double allowed_rows = std::floor(lim.max_duration / (lim.check_period * (1.0 - 1e-9))) + 2.0;
  const std::size_t max_rows = std::min(static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) + 1,
                                        static_cast<std::size_t>(allowed_rows));
  lines.reserve(max_rows);
  t_raw.reserve(max_rows);
  f.poses_.reserve(max_rows);
  bool first = true;
  int line_no = 0;
  while (!text.empty()) {
    ++line_no;
    tick();
    const std::size_t nl = text.find('\n');
    std::string_view line = text.substr(0, nl);
    text.remove_prefix(nl == std::string_view::npos ? text.size() : nl + 1);
    // Named by line and column (1-based, bytes, as in the file), never copied into the message.
    const std::size_t col0 = line_no == 1 && bom ? kBom.size() + 1 : 1;
    for (std::size_t i = 0; i < line.size(); ++i) {
      if (keep_alive && i % kKeepAliveBytes == kKeepAliveBytes - 1) keep_alive();
      const auto c = static_cast<unsigned char>(line[i]);
      const auto where = [&] { return shown + ":" + std::to_string(line_no) + ":" + std::to_string(i + col0) + ": "; };
      if ((c < 0x20 && c != '\t' && c != '\r') || c == 0x7f) {
        char byte[8];
        std::snprintf(byte, sizeof byte, "0x%02X", static_cast<unsigned>(c));
        return R::failure(where() + "control byte " + byte + (c == 0 ? " (NUL)" : "") +
                          " in the file: a trajectory file is text");
      }
      if (c == 0xEF && line.substr(i, kBom.size()) == kBom)
        return R::failure(where() + "UTF-8 byte order mark, allowed only at the start of the file");
    }
    if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    line = trim(line);
    if (line.empty()) continue;
    // Counted before anything is split: a line of commas is refused without storing its fields.
    const std::size_t n_fields = static_cast<std::size_t>(std::count(line.begin(), line.end(), ',')) + 1;
    const bool was_first = first;
    first = false;
    // A header is allowed as the first line; a line starting with a letter is taken as one.
    const char c0 = line.front();
    if (was_first && ((c0 >= 'a' && c0 <= 'z') || (c0 >= 'A' && c0 <= 'Z'))) {
      bool ok = n_fields == kColumns.size();
      const std::vector<std::string_view> names = ok ? split_commas(line) : std::vector<std::string_view>{};
      for (std::size_t i = 0; ok && i < kColumns.size(); ++i) ok = equals_ci(names[i], kColumns[i]);
      if (!ok) return at_line(line_no, "header must be 't,x,y,z,a,b,c', got '" + quoted_text(line) + "'");
      continue;
    }
    if (n_fields != kColumns.size())
      return at_line(line_no, "expected 7 columns t,x,y,z,a,b,c, found " + std::to_string(n_fields));
    const std::vector<std::string_view> fields = split_commas(line);
    std::array<double, 7> v{};
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (!parse_double(fields[i], v[i]))
        return at_line(line_no,
                       std::string("column '") + kColumns[i] + "': not a number: '" + quoted_text(fields[i]) + "'");
      if (!std::isfinite(v[i]))
        return at_line(line_no,
                       std::string("column '") + kColumns[i] + "': not finite: '" + quoted_text(fields[i]) + "'");
    }
    if (!t_raw.empty()) {
      if (!(v[0] > t_raw.back()))
        return at_line(line_no, "time " + g(v[0], 9) + " s is not after the previous row's " + g(t_raw.back(), 9) +
                                    " s" + " (line " + std::to_string(lines.back()) + ")");
      // Before any row is sampled: the span bounds the work of the check below.
      const double span = v[0] - t_raw.front();
      if (!(span <= lim.max_duration))
        return at_line(line_no, "time " + g(v[0], 9) + " s is " + g(span, 9) + " s after the first row (line " +
                                    std::to_string(lines.front()) + "), more than the " + g(lim.max_duration) +
                                    " s a motion may last (split the file)");
      // Closer rows leave the interpolant between them unchecked (and a step of 1e-300 s
      // overflows the rates to NaN).
      // (Decimal time stamps a check period apart differ from it by round-off.)
      const double step = v[0] - t_raw.back();
      if (!(step >= lim.check_period * (1.0 - 1e-9))) {
        const auto [shown_step, period] = format_apart(step, lim.check_period);
        return at_line(line_no, "time step " + shown_step + " s after line " + std::to_string(lines.back()) +
                                    " is shorter than the check period " + period +
                                    " s: the motion between the rows could not be checked");
      }
    }
    Pose p;
    p << v[1], v[2], v[3], v[4], v[5], v[6];
    if (const std::string why = pose_refusal(model, p); !why.empty())
      return at_line(line_no, "pose unreachable: " + why);
    t_raw.push_back(v[0]);
    f.poses_.push_back(p);
    lines.push_back(line_no);
  }
  const std::size_t n = t_raw.size();
  if (n < 2) return R::failure(shown + ": needs at least two rows, found " + std::to_string(n));
  f.times_.resize(n);
  for (std::size_t i = 0; i < n; ++i) f.times_[i] = t_raw[i] - t_raw[0];
  for (std::size_t i = 1; i < n; ++i)
    if (!(f.times_[i] - f.times_[i - 1] >= lim.check_period * (1.0 - 1e-6)))  // shifting loses digits of huge times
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
  // Appended, not resize()d: value-initialising half a million segments zero-filled
  // 140 MB first (a third of a worst-case file's check time).
  f.segments_.reserve(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    Segment s;  // default-initialised: filled below
    const double h = f.times_[i + 1] - f.times_[i];
    s.h = h;
    const Vec6 d = f.poses_[i + 1] - f.poses_[i];
    const Vec6 v0 = vel[i] * h, v1 = vel[i + 1] * h;  // scaled to tau
    const Vec6 a0 = acc[i] * (h * h), a1 = acc[i + 1] * (h * h);
    s.c.col(0) = f.poses_[i];
    s.c.col(1) = v0;
    s.c.col(2) = 0.5 * a0;
    s.c.col(3) = 10.0 * d - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1;
    s.c.col(4) = -15.0 * d + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1;
    s.c.col(5) = 6.0 * d - 3.0 * (v0 + v1) - 0.5 * (a0 - a1);
    f.segments_.push_back(s);
  }

  // Limits of the interpolated motion, at check_period inside every segment (its middle at
  // least: a segment between rows at rest is fastest there) and at its ends. The rows'
  // spacing and span, checked above, bound the samples: at most 3 max_duration / check_period.
  TrajectorySample smp;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double h = f.segments_[i].h;
    const long steps = std::max(2L, static_cast<long>(std::ceil(h / lim.check_period)));
    for (long k = 0; k <= steps; ++k) {
      const double tau = static_cast<double>(k) / static_cast<double>(steps);
      tick();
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
          const auto [value, limit] = format_apart(c.value, c.limit);
          return R::failure(shown + ":" + std::to_string(lines[i]) + "-" + std::to_string(lines[i + 1]) + ": " +
                            c.what + " " + value + " " + c.unit + " at t = " + f4(t) + " s exceeds the limit " + limit +
                            " " + c.unit + " (rows at t = " + f4(f.times_[i]) + " and " + f4(f.times_[i + 1]) + " s)");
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
