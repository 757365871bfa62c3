// SPDX-License-Identifier: Apache-2.0
// pkm-identify excite: an optimised periodic excitation trajectory file (identification/excitation.hpp),
// checked as pkmd's `run --file` checks it, written only as a new file.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>

#include "identify_commands.hpp"
#include "pkmd/common/escaped.hpp"
#include "pkmd/common/unique_fd.hpp"
#include "pkmd/identification/excitation.hpp"
#include "pkmd/model/model.hpp"
#include "pkmd/system/system_config.hpp"
#include "plot.hpp"
#include "tool_support.hpp"

namespace pkmd::tools {

namespace {

// Writes text to a file that must not exist yet: O_EXCL refuses an existing file, O_NOFOLLOW
// (with O_EXCL, a symlink counts as existing) one planted in its place. "" or the reason.
std::string write_new_file(const std::string& path, const std::string& text) {
  UniqueFd fd(::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644));
  if (!fd) {
    const int err = errno;
    struct stat st {};
    if (err == EEXIST)
      return escaped(path) + ": exists, " +
             (::lstat(path.c_str(), &st) == 0 ? pkmd::file_kind(st.st_mode) : "a file or a symbolic link") +
             ": refused, the excitation is written only as a new file";
    return escaped(path) + ": cannot create: " + std::strerror(err);
  }
  const char* p = text.data();
  std::size_t left = text.size();
  std::string why;
  while (left > 0 && why.empty()) {
    const ssize_t n = ::write(fd.get(), p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      why = escaped(path) + ": write failed: " + std::strerror(n < 0 ? errno : EIO);
    else
      p += n, left -= static_cast<std::size_t>(n);
  }
  if (why.empty() && ::fsync(fd.get()) != 0) why = escaped(path) + ": fsync failed: " + std::strerror(errno);
  if (why.empty() && ::close(fd.release()) != 0) why = escaped(path) + ": close failed: " + std::strerror(errno);
  if (!why.empty()) ::unlink(path.c_str());  // ours: created above, never a file someone else had
  return why;
}

}  // namespace

int run_excite(const ExciteArgs& a) {
  if (a.out.empty()) {
    std::fprintf(stderr, "pkm-identify excite: --out is required\n");
    return 2;
  }
  // Refused before the search's seconds: the write below refuses it again, atomically.
  struct stat st {};
  if (::lstat(a.out.c_str(), &st) == 0) {
    std::fprintf(stderr, "pkm-identify excite: --out %s: exists, %s: refused, --out must be a new file\n",
                 escaped(a.out).c_str(), pkmd::file_kind(st.st_mode));
    return exit_code::cant_create;
  }
  // The rest of what the write needs (its directory exists and is writable, no control character
  // in the name), also before the search, as estimate checks its --out.
  if (const std::string why = check_output_file(a.out); !why.empty()) {
    std::fprintf(stderr, "pkm-identify excite: --out %s: %s\n", escaped(a.out).c_str(), why.c_str());
    return exit_code::cant_create;
  }
  // With an overlay, designed and checked on the identified bodies (the current check uses them).
  SystemConfig cfg;
  try {
    cfg = load_system_config(a.common.config, a.common.overlay);
  } catch (const ConfigError& e) {
    return config_failure("excite", e, a.common, a.common.overlay);
  }
  const Model model = make_model(cfg.base.machine);
  const ident::ParameterLayout layout(ident::ParameterOptions{a.common.per_strut, a.common.friction_offset});

  ident::ExcitationOptions o;
  o.duration = a.duration;
  o.seed = a.seed;
  o.coulomb_velocity = cfg.controller.gains.friction_velocity;
  auto r = ident::design_excitation(model, layout, o);
  if (!r) {
    std::fprintf(stderr, "pkm-identify excite: %s\n", r.error().c_str());
    return 1;
  }
  if (const std::string why = write_new_file(a.out, r->csv); !why.empty()) {
    std::fprintf(stderr, "pkm-identify excite: %s\n", why.c_str());
    return exit_code::cant_create;
  }

  const ident::Excitation& e = r->excitation;
  const MotionFigures& f = r->playback.figures;
  const MotionLimits& ml = r->limits.motion;
  const double bandwidth = cfg.controller.design.bandwidth_hz;
  const int h = e.coefficients().harmonics();
  const double q_min = f.q_min.minCoeff(), q_max = f.q_max.maxCoeff();
  const std::string next = "pkmctl record start rec.csv; pkmctl run --file " + a.out + " --wait; pkmctl record stop";
  if (a.common.json) {
    nlohmann::json j;
    j["out"] = a.out;
    j["condition_number"] = r->condition_number;
    j["initial_condition_number"] = r->initial_condition_number;
    j["first_random_condition_number"] = r->first_random_condition_number;
    j["duration"] = e.duration();
    j["periods"] = e.periods();
    j["fundamental_hz"] = e.fundamental_hz();
    j["harmonics"] = h;
    j["highest_harmonic_hz"] = h * e.fundamental_hz();
    j["controller_bandwidth_hz"] = bandwidth;
    j["rows"] = r->playback.file ? r->playback.file->rows() : 0;
    j["row_period"] = o.row_period;
    j["base_parameters"] = r->base.rank;
    j["parameters"] = layout.size();
    j["max_strut_speed"] = f.q_dot_max.maxCoeff();
    j["strut_speed_limit"] = ml.max_strut_velocity;
    j["max_strut_acceleration"] = f.q_ddot_max.maxCoeff();
    j["strut_acceleration_limit"] = ml.max_strut_acceleration;
    j["max_force"] = f.force_max.maxCoeff();
    j["force_limit"] = ml.max_strut_force;
    j["max_current"] = r->max_current;
    j["peak_current"] = r->peak_current;
    j["stroke_used"] = {q_min, q_max};
    j["stroke_limits"] = {model.machine.stroke_min + ml.stroke_margin, model.machine.stroke_max - ml.stroke_margin};
    j["min_jacobian_rcond"] = f.min_rcond;
    j["min_cardan_sigma"] = f.min_sigma;
    j["max_tcp_speed"] = r->max_tcp_speed;
    j["max_tcp_acceleration"] = r->max_tcp_acceleration;
    j["playback_error_m"] = r->playback.max_position_error;
    j["playback_error_rad"] = r->playback.max_angle_error;
    j["evaluations"] = r->evaluations;
    j["seconds"] = r->seconds;
    j["time_limited"] = r->time_limited;
    j["seed"] = a.seed;
    j["next_steps"] = next;
    std::printf("%s\n", json_line(j).c_str());
    return 0;
  }
  std::printf("excitation written to %s (%zu rows every %g s, checked as `pkmd run --file` checks it)\n", a.out.c_str(),
              r->playback.file ? r->playback.file->rows() : std::size_t{0}, o.row_period);
  std::printf("  series            f0 %.4g Hz, %d harmonics (highest %.3g Hz, %.0f times below the %.3g Hz loop)\n",
              e.fundamental_hz(), h, h * e.fundamental_hz(), bandwidth / (h * e.fundamental_hz()), bandwidth);
  std::printf("                    %d periods of %.4g s in %.4g s: ramp up, %d steady, ramp down\n", e.periods(),
              e.period(), e.duration(), e.periods() - 2);
  std::printf("  base parameters   %d of %d\n", r->base.rank, layout.size());
  std::printf("  condition number  %.4g (start of the search %.4g; one random series %.4g)\n", r->condition_number,
              r->initial_condition_number, r->first_random_condition_number);
  std::printf("  strut speed       %.3g m/s of %.3g m/s\n", f.q_dot_max.maxCoeff(), ml.max_strut_velocity);
  std::printf("  strut accel.      %.3g m/s^2 of %.3g m/s^2\n", f.q_ddot_max.maxCoeff(), ml.max_strut_acceleration);
  std::printf("  drive current     %.3g A of %.3g A peak (%.0f %%; motion check's limit %.0f %%)\n", r->max_current,
              r->peak_current, 100.0 * r->max_current / r->peak_current, 100.0 * kForceBudget);
  std::printf("  stroke            %.4f .. %.4f m of %.4f .. %.4f m\n", q_min, q_max,
              model.machine.stroke_min + ml.stroke_margin, model.machine.stroke_max - ml.stroke_margin);
  std::printf("  conditioning      rcond(J_q) >= %.3g (limit %.3g), sigma >= %.3g (limit %.3g)\n", f.min_rcond,
              ml.min_jacobian_rcond, f.min_sigma, ml.min_cardan_sigma);
  std::printf("  TCP               %.3g m/s, %.3g m/s^2\n", r->max_tcp_speed, r->max_tcp_acceleration);
  std::printf("  playback error    %.2g m, %.2g rad (file against the series)\n", r->playback.max_position_error,
              r->playback.max_angle_error);
  std::printf("  search            %d candidates, %.1f s%s\n", r->evaluations, r->seconds,
              r->time_limited ? " (stopped at the time limit: the result depends on this machine's speed)" : "");
  std::printf("next, at home with the drives enabled:\n  %s\n", next.c_str());
  return 0;
}

}  // namespace pkmd::tools
