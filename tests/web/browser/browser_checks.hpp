// SPDX-License-Identifier: Apache-2.0
#pragma once
// The browser test's judgements as pure functions, so that each is tested on made-up input
// (browser_checks_test.cpp) apart from the browser: the time stamp of a pkmd log line, the
// sample count of a decimated stream, a platform track against the benchmark circle, and the
// fault banner's latency with the page's own stalls accounted.
#include <time.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace pkmd::web_test {

// Milliseconds since the epoch of a log line's spdlog stamp, "[YYYY-MM-DD HH:MM:SS.mmm] ..."
// (spdlog's default pattern, which pkmd keeps when its stderr is not the journal), read as
// local time as spdlog writes it; nullopt when the line does not start with one.
inline std::optional<long long> log_stamp_ms(const std::string& line) {
  int y = 0, mo = 0, d = 0, h = 0, mi = 0, s = 0, ms = 0;
  char close = 0;
  int used = 0;
  if (std::sscanf(line.c_str(), "[%4d-%2d-%2d %2d:%2d:%2d.%3d%c%n", &y, &mo, &d, &h, &mi, &s, &ms, &close, &used) !=
          8 ||
      close != ']' || used != 25)
    return std::nullopt;
  if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || s > 60 || ms < 0 || ms > 999) return std::nullopt;
  std::tm tm{};
  tm.tm_year = y - 1900;
  tm.tm_mon = mo - 1;
  tm.tm_mday = d;
  tm.tm_hour = h;
  tm.tm_min = mi;
  tm.tm_sec = s;
  tm.tm_isdst = -1;  // as the local zone has it on that date
  const time_t t = ::mktime(&tm);
  if (t == static_cast<time_t>(-1)) return std::nullopt;
  return static_cast<long long>(t) * 1000 + ms;
}

// The first line of `text` that contains `needle` (without its '\n').
inline std::optional<std::string> line_with(const std::string& text, const std::string& needle) {
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);)
    if (l.find(needle) != std::string::npos) return l;
  return std::nullopt;
}

// Samples a page counted against the cycles it saw: with decimation d and none lost, every
// cycle that is a multiple of d from the first to the last one came, (last - first) / d + 1.
struct SampleCount {
  long long samples = 0, first = 0, last = 0, decimation = 0;
  long long expected() const { return decimation > 0 ? (last - first) / decimation + 1 : -1; }
  bool aligned() const { return decimation > 0 && first % decimation == 0 && last % decimation == 0; }
  bool complete() const { return aligned() && samples == expected(); }
  std::string describe() const {
    return std::to_string(samples) + " samples from cycle " + std::to_string(first) + " to " + std::to_string(last) +
           " at decimation " + std::to_string(decimation) +
           ": expected (last - first) / d + 1 = " + std::to_string(expected()) +
           (aligned() ? "" : " (cycles not multiples of d)");
  }
};

// The benchmark circle: centre c, radius R, in the plane of the unit axes e1, e2 (base frame).
struct Circle {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX(), e2 = Eigen::Vector3d::UnitY();
  double radius = 0.0;  // [m]
};

// Track points [cycle, x, y, z] with cycle in [from, to] against the circle: each point's
// distance from the circle's axis minus R (radial) and from its plane; the angle swept
// (unwrapped, from point to point) and how many of 12 sectors of 30 deg were visited.
struct TrackFit {
  std::size_t points = 0;
  double max_radial = 0.0;  // [m] max | |p - c|_in-plane - R |
  double max_plane = 0.0;   // [m] max |(p - c) . n|
  double swept = 0.0;       // [rad] |phi_last - phi_first|, unwrapped
  double max_step = 0.0;    // [rad] largest angle between consecutive points
  int sectors = 0;          // of 12
  std::string describe() const {
    char b[256];
    std::snprintf(b, sizeof b,
                  "%zu points: radial error max %.3f mm, out of plane max %.3f mm, swept %.1f deg (%.2f turns), "
                  "%d of 12 sectors, largest step %.1f deg",
                  points, max_radial * 1e3, max_plane * 1e3, swept * 180 / std::numbers::pi,
                  swept / (2 * std::numbers::pi), sectors, max_step * 180 / std::numbers::pi);
    return b;
  }
};

inline TrackFit fit_track(const std::vector<std::array<double, 4>>& track, const Circle& c, double from_cycle,
                          double to_cycle) {
  TrackFit f;
  const Eigen::Vector3d n = c.e1.cross(c.e2).normalized();
  bool have = false;
  double prev = 0.0, unwrapped = 0.0, first = 0.0;
  std::array<bool, 12> hit{};
  for (const auto& p : track) {
    if (!(p[0] >= from_cycle && p[0] <= to_cycle)) continue;
    const Eigen::Vector3d d = Eigen::Vector3d(p[1], p[2], p[3]) - c.centre;
    const double u = d.dot(c.e1), v = d.dot(c.e2);
    f.max_radial = std::max(f.max_radial, std::abs(std::hypot(u, v) - c.radius));
    f.max_plane = std::max(f.max_plane, std::abs(d.dot(n)));
    const double phi = std::atan2(v, u);
    if (!have) {
      first = unwrapped = phi;
      have = true;
    } else {
      double step = phi - prev;
      while (step > std::numbers::pi) step -= 2 * std::numbers::pi;
      while (step < -std::numbers::pi) step += 2 * std::numbers::pi;
      unwrapped += step;
      f.max_step = std::max(f.max_step, std::abs(step));
    }
    prev = phi;
    const double a = phi < 0 ? phi + 2 * std::numbers::pi : phi;
    hit[std::min<std::size_t>(11, static_cast<std::size_t>(a / (std::numbers::pi / 6)))] = true;
    ++f.points;
  }
  f.swept = std::abs(unwrapped - first);
  f.sectors = static_cast<int>(std::count(hit.begin(), hit.end(), true));
  return f;
}

// The banner's latency from pkmd's log line (all Date.now()-style milliseconds, one clock):
// the log line's stamp, when the page's main thread dispatched the fault (the event or the
// first sample that carried it, whichever came first) and when the banner appeared. What the
// page could not help: `backlog`, how late the page already dispatched the last sample before
// the fault (behind the stream: a host that starves it, or a page too slow for it), and `gaps`,
// [start, end] intervals in which the page's main thread ran none of its timers.
struct BannerLatency {
  double log_ms = 0, received_ms = 0, shown_ms = 0;
  double backlog = 0;  // [ms]
  std::vector<std::array<double, 2>> gaps;

  double total() const { return shown_ms - log_ms; }        // what the contract bounds
  double delivery() const { return received_ms - log_ms; }  // pkmd -> pkm-web -> the page's thread
  double page() const { return shown_ms - received_ms; }    // the page's own reaction
  // How long, between the log line and the page's dispatch, the page's main thread ran no
  // timer.
  double stalled() const {
    double s = 0;
    for (const auto& g : gaps) s += std::max(0.0, std::min(g[1], received_ms) - std::max(g[0], log_ms));
    return s;
  }
  // The page's lag behind the stream when the fault came (either measure: they overlap).
  double lag() const { return std::max(std::max(0.0, backlog), stalled()); }
  // What the fault itself took beyond that lag: pkmd, pkm-web and the page's handling of it.
  double beyond_lag() const { return total() - lag(); }
  std::string describe() const {
    char b[400];
    std::snprintf(b, sizeof b,
                  "banner %.0f ms after pkmd's log line: delivery to the page's thread %.0f ms, the page's own "
                  "reaction %.0f ms; the page was %.0f ms behind the stream before the fault and its thread ran no "
                  "timer for %.0f ms of the delivery: %.0f ms beyond that lag",
                  total(), delivery(), page(), backlog, stalled(), std::round(beyond_lag()) + 0.0);  // never "-0"
    return b;
  }
};

// The share of wall time in which some runnable task waited for a CPU (Linux PSI,
// /proc/pressure/cpu "some"), between two readings of its total [us]; nullopt without PSI.
inline std::optional<double> cpu_pressure_total_us() {
  std::FILE* f = std::fopen("/proc/pressure/cpu", "r");
  if (f == nullptr) return std::nullopt;
  char line[256];
  std::optional<double> total;
  while (std::fgets(line, sizeof line, f) != nullptr) {
    const std::string l(line);
    if (l.rfind("some ", 0) != 0) continue;
    const auto at = l.find("total=");
    if (at != std::string::npos) total = std::strtod(l.c_str() + at + 6, nullptr);
  }
  std::fclose(f);
  return total;
}

}  // namespace pkmd::web_test
