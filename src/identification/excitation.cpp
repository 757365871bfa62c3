// SPDX-License-Identifier: Apache-2.0
#include "pkmd/identification/excitation.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <random>

#include <Eigen/Eigenvalues>

#include "pkmd/control/point_to_point.hpp"
#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/identification/regressor.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd::ident {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kMaxHarmonics = 20;

// Quintic smoothstep and its derivatives in u: S(0) = 0, S(1) = 1, S' = S'' = 0 at both ends.
void smoothstep(double u, double& s, double& ds, double& dds) {
  s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
  ds = 30.0 * u * u * (1.0 - u) * (1.0 - u);
  dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u);
}

std::string g(double v, int digits = 4) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

}  // namespace

// --- the series --------------------------------------------------------------------------

Expected<Excitation> make_excitation(const Model& model, double duration, double fundamental_hz,
                                     const FourierCoefficients& c) {
  using R = Expected<Excitation>;
  if (!std::isfinite(duration) || duration <= 0.0) return R::failure("excitation: duration must be finite and > 0 s");
  if (!std::isfinite(fundamental_hz) || fundamental_hz <= 0.0)
    return R::failure("excitation: fundamental frequency must be finite and > 0 Hz");
  const int h = c.harmonics();
  if (h < 1 || h > kMaxHarmonics || c.cos.cols() != h)
    return R::failure("excitation: 1 to " + std::to_string(kMaxHarmonics) +
                      " harmonics, the same number of sine and cosine coefficients");
  if (!c.sin.allFinite() || !c.cos.allFinite()) return R::failure("excitation: coefficients must be finite");
  // Whole periods fill the duration: the ramps each take one, so the steady part is periodic.
  const double n = std::round(duration * fundamental_hz);
  if (n < 2.0)
    return R::failure("excitation refused: " + g(duration) + " s is too short for two periods of the " +
                      g(fundamental_hz) + " Hz fundamental (" + g(2.0 / fundamental_hz) +
                      " s: one to ramp up from home, one to ramp down to it)");
  Excitation e;
  e.model_ = model;
  e.home_ = model.machine.home_pose;
  e.c_ = c;
  e.duration_ = duration;
  e.periods_ = static_cast<int>(n);
  e.f0_ = n / duration;
  return e;
}

void Excitation::pose_rates(double t, Pose& p, Vec6& v, Vec6& a) const noexcept {
  p = home_;
  v.setZero();
  a.setZero();
  if (!(t > 0.0) || !(t < duration_)) return;
  const double w = 2.0 * std::numbers::pi * f0_;  // [rad/s]
  const double th = w * t;
  const double s1 = std::sin(th), c1 = std::cos(th);
  Vec6 s = Vec6::Zero(), ds = Vec6::Zero(), dds = Vec6::Zero();
  double sk = s1, ck = c1;  // sin(k th), cos(k th) by the angle-addition recurrence
  for (int k = 1; k <= c_.harmonics(); ++k) {
    const double wk = w * k;
    const auto A = c_.sin.col(k - 1), B = c_.cos.col(k - 1);
    s += A * sk + B * ck;
    ds += wk * (A * ck - B * sk);
    dds -= (wk * wk) * (A * sk + B * ck);
    const double sn = sk * c1 + ck * s1;
    ck = ck * c1 - sk * s1;
    sk = sn;
  }
  // Envelope: up over the first period, down over the last, 1 between.
  const double T0 = 1.0 / f0_;
  double e = 1.0, de = 0.0, dde = 0.0;
  if (t < T0) {
    smoothstep(t / T0, e, de, dde);
    de /= T0;
    dde /= T0 * T0;
  } else if (t > duration_ - T0) {
    smoothstep((duration_ - t) / T0, e, de, dde);
    de = -de / T0;
    dde /= T0 * T0;
  }
  p += e * s;
  v = de * s + e * ds;
  a = dde * s + 2.0 * de * ds + e * dds;
}

void Excitation::sample(double t, TrajectorySample& out) const noexcept {
  Pose p;
  Vec6 v, a;
  pose_rates(t, p, v, a);
  set_from_pose_rates(model_, p, v, a, out);
}

// --- limits and checks -------------------------------------------------------------------

RunFileLimits run_file_limits(const Model& model) {
  RunFileLimits l;
  l.motion = motion_limits_for(model);
  l.file.max_duration = l.motion.max_duration;  // as file_motion() in src/daemon/motion_plan.cpp
  return l;
}

namespace {

struct RateFigures {
  double v = 0, a = 0, w = 0, al = 0;  // max |v_E|, |a_E|, |omega_E|, |alpha_E|
};

// The TCP rate limits of a trajectory file, on the analytic motion; "" when within.
std::string file_rate_refusal(const Excitation& e, const FileLimits& lim, double fraction, RateFigures* fig) {
  const double T = e.duration(), dt = lim.check_period;
  const long n = static_cast<long>(std::ceil(T / dt));
  TrajectorySample s;
  for (long k = 0; k <= n; ++k) {
    const double t = std::min(static_cast<double>(k) * dt, T);
    e.sample(t, s);
    const struct {
      double value, limit;
      const char *what, *unit;
    } c[] = {{s.twist.head<3>().norm(), lim.max_linear_velocity * fraction, "TCP speed", "m/s"},
             {s.accel.head<3>().norm(), lim.max_linear_acceleration * fraction, "TCP acceleration", "m/s^2"},
             {s.twist.tail<3>().norm(), lim.max_angular_velocity * fraction, "angular velocity", "rad/s"},
             {s.accel.tail<3>().norm(), lim.max_angular_acceleration * fraction, "angular acceleration", "rad/s^2"}};
    if (fig) {
      fig->v = std::max(fig->v, c[0].value);
      fig->a = std::max(fig->a, c[1].value);
      fig->w = std::max(fig->w, c[2].value);
      fig->al = std::max(fig->al, c[3].value);
    }
    for (const auto& x : c)
      if (!(x.value <= x.limit)) {
        const auto [value, limit] = format_apart(x.value, x.limit);
        char at[64];
        std::snprintf(at, sizeof at, " at t = %.4f s", t);
        return std::string(x.what) + " " + value + " " + x.unit + at + " exceeds the trajectory file's limit " + limit +
               " " + x.unit;
      }
  }
  return {};
}

}  // namespace

Status check_excitation(const Model& model, const Excitation& e, const RunFileLimits& limits) {
  if (!(e.duration() > 0.0)) return Status::failure("excitation refused: empty");
  const MotionCheckResult chk = check_motion(model, e, limits.motion);
  if (!chk.ok()) return Status::failure("excitation refused: " + chk.message);
  if (const std::string why = file_rate_refusal(e, limits.file, 1.0, nullptr); !why.empty())
    return Status::failure("excitation refused: " + why);
  return Status::success();
}

std::string excitation_csv(const Excitation& e, double row_period, const std::vector<std::string>& comment) {
  std::string out;
  for (const std::string& c : comment) out += "# " + c + "\n";
  out += "t,x,y,z,a,b,c\n";
  const double T = e.duration();
  // Evenly spaced rows, the last at T exactly (home at rest: e(T) = 0).
  const long n = std::max(1L, static_cast<long>(std::ceil(T / row_period - 1e-9)));
  out.reserve(out.size() + static_cast<std::size_t>(n + 1) * 140);
  char buf[40];
  const auto put = [&](double v) {
    // Shortest text that reads back as the same double: the rows are the series exactly.
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    out.append(buf, r.ptr);
  };
  Pose p;
  Vec6 v, a;
  for (long k = 0; k <= n; ++k) {
    const double t = k == n ? T : T * static_cast<double>(k) / static_cast<double>(n);
    e.pose_rates(t, p, v, a);
    put(t);
    for (int i = 0; i < 6; ++i) {
      out += ',';
      put(p(i));
    }
    out += '\n';
  }
  return out;
}

Expected<FilePlayback> check_excitation_file(const Model& model, std::string_view csv, const Excitation& e,
                                             const RunFileLimits& limits, double compare_period) {
  using R = Expected<FilePlayback>;
  auto f = TrajectoryFile::parse(model, csv, limits.file, "excitation.csv");
  if (!f) return R::failure(f.error());
  // As pkmd's file_motion(): the approach from the pose held (home) to the first row, then the file.
  TrajectorySample first;
  f->sample(0.0, first);
  auto approach = PointToPoint::create(model, model.machine.home_pose, first.pose);
  if (!approach) return R::failure(approach.error());
  Sequence seq;
  if (auto st = seq.append(std::make_unique<PointToPoint>(std::move(*approach))); !st) return R::failure(st.error());
  if (auto st = seq.append(std::make_unique<TrajectoryFile>(*f)); !st) return R::failure(st.error());
  const MotionCheckResult chk = check_motion(model, seq, limits.motion);
  if (!chk.ok()) return R::failure("pkmd would refuse the file: " + chk.message);
  FilePlayback pb;
  pb.figures = chk.figures;
  const double T = e.duration();
  if (std::abs(f->duration() - T) > 1e-9)
    return R::failure("the file lasts " + g(f->duration(), 9) + " s, the series " + g(T, 9) + " s");
  const long n = static_cast<long>(std::ceil(T / compare_period));
  TrajectorySample s;
  Pose p;
  Vec6 v, a;
  for (long k = 0; k <= n; ++k) {
    const double t = std::min(static_cast<double>(k) * compare_period, T);
    f->sample(t, s);
    e.pose_rates(t, p, v, a);
    pb.max_position_error = std::max(pb.max_position_error, (s.pose.head<3>() - p.head<3>()).norm());
    pb.max_angle_error = std::max(pb.max_angle_error, (s.pose.tail<3>() - p.tail<3>()).cwiseAbs().maxCoeff());
  }
  pb.file = std::make_shared<const TrajectoryFile>(std::move(*f));
  return pb;
}

// --- the condition number ----------------------------------------------------------------

double regressor_condition(const Model& model, const ParameterLayout& layout, const BaseParameters& base,
                           const Trajectory& traj, const std::vector<double>& times, double coulomb_velocity) {
  const int b = base.rank;
  if (b < 1 || times.empty()) return kInf;
  // The Gram matrix W^T W of the stacked W (6 N x b): b x b, accumulated state by state, so
  // nothing of size N is stored. Its eigenvalues are the squared singular values of W; the
  // conditions reached here (< 1e4) are far inside what squaring leaves of double precision.
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(b, b);
  Regressor Y(6, layout.size());
  TrajectorySample s;
  IkData<double> ik;
  for (double t : times) {
    traj.sample(t, s);
    inverse_kinematics(model, s.pose, ik);
    if (!drive_regressor(model, layout, ik, s.twist, s.accel, s.q_dot, coulomb_velocity, Y)) return kInf;
    const Eigen::MatrixXd Yb = base_columns(base, Y);
    G.selfadjointView<Eigen::Lower>().rankUpdate(Yb.transpose());
  }
  G = G.selfadjointView<Eigen::Lower>();
  // Columns scaled to unit norm: D^-1/2 G D^-1/2.
  Eigen::VectorXd is(b);
  for (int i = 0; i < b; ++i) {
    if (!(G(i, i) > 0.0) || !std::isfinite(G(i, i))) return kInf;  // a column zero along the whole motion
    is(i) = 1.0 / std::sqrt(G(i, i));
  }
  G = is.asDiagonal() * G * is.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(G, Eigen::EigenvaluesOnly);
  if (es.info() != Eigen::Success) return kInf;
  const double lo = es.eigenvalues()(0), hi = es.eigenvalues()(b - 1);
  if (!(lo > hi * 1e-14)) return kInf;
  return std::sqrt(hi / lo);
}

std::vector<double> condition_instants(const Excitation& e, int count) {
  std::vector<double> t;
  if (count < 1 || !(e.duration() > 0.0)) return t;
  t.reserve(static_cast<std::size_t>(count));
  const bool steady = e.periods() >= 3;
  const double start = steady ? e.period() : 0.0, span = steady ? e.period() : e.duration();
  for (int k = 0; k < count; ++k)
    t.push_back(start + span * (steady ? static_cast<double>(k) : static_cast<double>(k) + 0.5) / count);
  return t;
}

// --- the search --------------------------------------------------------------------------

namespace {

// Deterministic on every platform: a 64-bit Mersenne Twister (its sequence is standard), and
// normal deviates by Box-Muller here (std::normal_distribution's algorithm is the library's).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : g_(seed) {}
  double uniform() { return (static_cast<double>(g_() >> 11) + 0.5) * (1.0 / 9007199254740992.0); }
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double r = std::sqrt(-2.0 * std::log(uniform())), phi = 2.0 * std::numbers::pi * uniform();
    spare_ = r * std::sin(phi);
    has_spare_ = true;
    return r * std::cos(phi);
  }

 private:
  std::mt19937_64 g_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// The limits with the search's margins, checked per sample (the coarse grid of the search).
struct SearchLimits {
  double q_lo, q_hi, sigma_min, rcond_min, v_max, a_max, f_max;
  double tcp_v, tcp_a, ang_v, ang_a;
  Friction friction;
};

SearchLimits search_limits(const Model& model, const RunFileLimits& l, const ExcitationMargins& m) {
  const Machine& mc = model.machine;
  SearchLimits s{};
  s.q_lo = mc.stroke_min + l.motion.stroke_margin + m.stroke;
  s.q_hi = mc.stroke_max - l.motion.stroke_margin - m.stroke;
  s.sigma_min = m.conditioning_factor * std::max(l.motion.min_cardan_sigma, mc.min_cardan_sigma);
  s.rcond_min = m.conditioning_factor * std::max(l.motion.min_jacobian_rcond, mc.min_jacobian_rcond);
  s.v_max = m.rate_fraction * l.motion.max_strut_velocity;
  s.a_max = m.rate_fraction * l.motion.max_strut_acceleration;
  s.f_max = l.motion.max_strut_force > 0.0 ? m.force_fraction * l.motion.max_strut_force : kInf;
  s.tcp_v = m.rate_fraction * l.file.max_linear_velocity;
  s.tcp_a = m.rate_fraction * l.file.max_linear_acceleration;
  s.ang_v = m.rate_fraction * l.file.max_angular_velocity;
  s.ang_a = m.rate_fraction * l.file.max_angular_acceleration;
  s.friction = mc.drives.friction;
  return s;
}

// Why the sample breaks a search limit, or nullptr.
const char* sample_refusal(const Model& model, const SearchLimits& l, const TrajectorySample& s, IkData<double>& ik,
                           ActuatorSpace& as) {
  if (!s.pose.allFinite() || !s.accel.allFinite()) return "non-finite state";
  if (std::abs(s.pose(4)) > kMaxPitch) return "pitch";
  if (s.twist.head<3>().norm() > l.tcp_v) return "TCP speed";
  if (s.accel.head<3>().norm() > l.tcp_a) return "TCP acceleration";
  if (s.twist.tail<3>().norm() > l.ang_v) return "angular velocity";
  if (s.accel.tail<3>().norm() > l.ang_a) return "angular acceleration";
  inverse_kinematics(model, s.pose, ik);
  for (int j = 0; j < kNumStruts; ++j) {
    if (!(ik.q(j) >= l.q_lo)) return "stroke (min)";
    if (!(ik.q(j) <= l.q_hi)) return "stroke (max)";
    if (ik.u[j].cross(model.machine.first_axes[j]).norm() < l.sigma_min) return "cardan joint (sigma)";
    if (std::abs(s.q_dot(j)) > l.v_max) return "strut speed";
    if (std::abs(s.q_ddot(j)) > l.a_max) return "strut acceleration";
  }
  if (as.compute(actuator_jacobian(ik), l.rcond_min) != KinStatus::ok) return "singularity (rcond of J_q)";
  if (std::isfinite(l.f_max)) {
    const StrutVec f = as.strut_forces(inverse_dynamics(model, ik, s.twist, s.accel));
    for (int j = 0; j < kNumStruts; ++j) {
      const double qd = s.q_dot(j);
      const double coulomb = qd > 0.0 ? l.friction.coulomb : (qd < 0.0 ? -l.friction.coulomb : 0.0);
      if (std::abs(f(j) + coulomb + l.friction.viscous * qd) > l.f_max) return "drive force (current)";
    }
  }
  return nullptr;
}

class Search {
 public:
  Search(const Model& model, const ParameterLayout& layout, const BaseParameters& base, const ExcitationOptions& o,
         const RunFileLimits& lim)
      : model_(model), layout_(layout), base_(base), o_(o), lim_(search_limits(model, lim, o.margins)) {
    // Angles weighted by the platform joints' mean radius [m]: a unit of z moves a joint about
    // as far whether it is a translation or a rotation, so the search's steps are balanced.
    double r = 0.0;
    for (const Vec3& p : model.machine.platform_joints) r += p.norm() / kNumStruts;
    lever_ = r > 1e-3 ? r : 0.2;
  }

  int dims() const { return 12 * o_.harmonics; }

  FourierCoefficients coefficients(const Eigen::VectorXd& z, double scale) const {
    const int h = o_.harmonics;
    FourierCoefficients c;
    c.sin.resize(6, h);
    c.cos.resize(6, h);
    for (int i = 0; i < 6; ++i)
      for (int k = 0; k < h; ++k) {
        const double w = scale * (i < 3 ? 1.0 : 1.0 / lever_);
        c.sin(i, k) = w * z(2 * (i * h + k));
        c.cos(i, k) = w * z(2 * (i * h + k) + 1);
      }
    return c;
  }

  Expected<Excitation> excitation(const Eigen::VectorXd& z, double scale) const {
    return make_excitation(model_, o_.duration, o_.fundamental_hz, coefficients(z, scale));
  }

  // The first search limit e breaks on the coarse grid (ramp up, a steady period, ramp down;
  // the steady one first: the largest amplitudes), or nullptr.
  const char* refusal(const Excitation& e) const {
    const int m = std::max(8, o_.search_samples);
    const double T0 = e.period(), T = e.duration();
    const bool steady = e.periods() >= 3;
    const double starts[3] = {steady ? T0 : 0.0, steady ? 0.0 : T0, T - T0};
    TrajectorySample s;
    IkData<double> ik;
    ActuatorSpace as;
    for (int w = 0; w < (steady ? 3 : 2); ++w)
      for (int k = 0; k < m; ++k) {
        e.sample(starts[w] + T0 * (k + 0.5) / m, s);
        if (const char* why = sample_refusal(model_, lim_, s, ik, as)) return why;
      }
    return nullptr;
  }

  bool feasible(const Eigen::VectorXd& z, double scale, const char** why = nullptr) const {
    auto e = excitation(z, scale);
    if (!e) return false;
    const char* r = refusal(*e);
    if (why) *why = r;
    return r == nullptr;
  }

  // The largest feasible scale of direction z, searched from `guess` (the parent's, so that
  // a small step costs a few checks); 0 when none above kMinScale. ~9 checks.
  double max_scale(const Eigen::VectorXd& z, double guess, const char** why_none) const {
    constexpr double kStep = 1.25, kMinScale = 1e-4;  // [m]: 0.1 mm amplitudes
    double lo, hi;
    if (feasible(z, guess)) {
      lo = guess;
      hi = guess * kStep;
      for (int i = 0; i < 40 && feasible(z, hi); ++i) lo = hi, hi *= kStep;
    } else {
      hi = guess;
      lo = guess / kStep;
      for (int i = 0;; ++i) {  // at most ~80 steps from any guess the search makes (< 1e4)
        const char* why = nullptr;
        if (feasible(z, lo, &why)) break;
        if (lo < kMinScale || i >= 100) {
          if (why_none) *why_none = why;
          return 0.0;
        }
        hi = lo;
        lo /= kStep;
      }
    }
    for (int i = 0; i < 6; ++i) {  // to 1.25^(1/64): 0.35 %
      const double mid = std::sqrt(lo * hi);
      (feasible(z, mid) ? lo : hi) = mid;
    }
    return lo;
  }

  struct Scored {
    Eigen::VectorXd z;
    double scale = 0.0, cond = kInf;
  };

  Scored score(const Eigen::VectorXd& z, double guess, const char** why_none = nullptr) {
    ++evaluations;
    Scored s{z, max_scale(z, guess, why_none), kInf};
    if (s.scale <= 0.0) return s;
    auto e = excitation(z, s.scale);
    if (!e) return s;
    s.cond = regressor_condition(model_, layout_, base_, *e, condition_instants(*e, o_.instants), o_.coulomb_velocity);
    return s;
  }

  int evaluations = 0;

 private:
  const Model& model_;
  const ParameterLayout& layout_;
  const BaseParameters& base_;
  const ExcitationOptions& o_;
  SearchLimits lim_;
  double lever_ = 0.2;
};

}  // namespace

Expected<ExcitationResult> design_excitation(const Model& model, const ParameterLayout& layout,
                                             const ExcitationOptions& o) {
  using R = Expected<ExcitationResult>;
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t_start).count(); };
  if (o.harmonics < 1 || o.harmonics > kMaxHarmonics)
    return R::failure("excitation: harmonics must be 1 to " + std::to_string(kMaxHarmonics));
  if (!(o.row_period >= 1e-3 && o.row_period <= 0.05))
    return R::failure("excitation: row period must be in [0.001, 0.05] s");
  if (o.instants < 10 || o.instants > 5000 || o.search_samples < 8 || o.search_samples > 5000 || o.starts < 1 ||
      o.starts > 1000 || o.iterations < 0 || o.iterations > 100000 || o.restarts < 1 || o.restarts > 100)
    return R::failure("excitation: search sizes out of range");
  const RunFileLimits lim = run_file_limits(model);
  if (!(o.duration <= lim.motion.max_duration))
    return R::failure("excitation refused: " + g(o.duration) + " s, more than the " + g(lim.motion.max_duration) +
                      " s a motion may last");
  {  // the duration and the fundamental, refused before any work
    FourierCoefficients c;
    c.sin = c.cos = Eigen::MatrixXd::Zero(6, o.harmonics);
    if (auto e = make_excitation(model, o.duration, o.fundamental_hz, c); !e) return R::failure(e.error());
  }

  ExcitationResult res;
  res.limits = lim;
  res.base = find_base_parameters(model, layout, o.base_states, 1);
  if (res.base.rank < 1) return R::failure("excitation: no base parameters for this layout");

  Search search(model, layout, res.base, o, lim);
  Rng rng(o.seed);
  const int n = search.dims();
  // Random directions: amplitude falling as 1/k with the harmonic, so that the start's
  // accelerations are not all in the top harmonic.
  const auto random_direction = [&] {
    Eigen::VectorXd z(n);
    for (int i = 0; i < n; ++i) z(i) = rng.normal() / (1.0 + (i / 2) % o.harmonics);
    return Eigen::VectorXd(z.normalized());
  };
  constexpr double kFirstGuess = 0.05;  // [m] scale of the first direction's bracket
  std::vector<Search::Scored> starts;
  for (int s = 0; s < o.starts && !res.time_limited; ++s) {
    const char* why = nullptr;
    Search::Scored c = search.score(random_direction(), starts.empty() ? kFirstGuess : starts.back().scale, &why);
    if (c.scale <= 0.0)
      return R::failure(std::string("excitation refused: no amplitude of 0.1 mm or more keeps within the limits (") +
                        (why ? why : "unknown") + ") with the search's margins");
    if (s == 0) res.first_random_condition_number = c.cond;
    starts.push_back(std::move(c));
    if (o.time_limit > 0 && elapsed() > o.time_limit) res.time_limited = true;
  }
  // The best few starts each get an equal share of the iterations: the cost has many local
  // minima, and several short descents find a lower one than one long descent.
  std::stable_sort(starts.begin(), starts.end(), [](const auto& a, const auto& b) { return a.cond < b.cond; });
  res.initial_condition_number = starts.front().cond;
  const int runs = std::clamp(o.restarts, 1, static_cast<int>(starts.size()));
  Search::Scored best = starts.front();
  for (int run = 0; run < runs && !res.time_limited; ++run) {
    // (1+1)-ES on the unit sphere of directions, log condition as the cost; the step adapted
    // by the 1/5 success rule (exp(0.2) up on success, exp(-0.05) down on failure).
    Search::Scored cur = starts[static_cast<std::size_t>(run)];
    double sigma = 0.3;
    const int iterations = o.iterations / runs;
    for (int it = 0; it < iterations && !res.time_limited; ++it) {
      Eigen::VectorXd z = cur.z;
      for (int i = 0; i < n; ++i) z(i) += sigma / std::sqrt(static_cast<double>(n)) * rng.normal();
      z.normalize();
      Search::Scored c = search.score(z, cur.scale);
      if (c.cond < cur.cond) {
        cur = std::move(c);
        sigma = std::min(1.0, sigma * std::exp(0.2));
      } else {
        sigma = std::max(0.005, sigma * std::exp(-0.05));
      }
      if (o.time_limit > 0 && elapsed() > o.time_limit) res.time_limited = true;
    }
    if (cur.cond < best.cond) best = std::move(cur);
  }
  res.evaluations = search.evaluations;
  if (!std::isfinite(best.cond))
    return R::failure("excitation refused: no direction tried gives a full-rank base regressor");

  // The full check at the check's own rate; the search's grid is coarse, so a miss shrinks the
  // amplitude a little (bounded) rather than trusting it.
  double scale = best.scale;
  std::string why;
  bool ok = false;
  for (int i = 0; i < 10 && !ok; ++i, scale *= 0.97) {
    auto e = search.excitation(best.z, scale);
    if (!e) return R::failure(e.error());
    const Status st = check_excitation(model, *e, lim);
    if (st) {
      res.excitation = std::move(*e);
      ok = true;
    } else {
      why = st.error();
    }
  }
  if (!ok) return R::failure("excitation: the optimised series fails the motion check: " + why);
  const Excitation& e = res.excitation;
  const std::vector<double> instants = condition_instants(e, o.instants);
  res.series_condition_number = regressor_condition(model, layout, res.base, e, instants, o.coulomb_velocity);
  RateFigures rf;
  (void)file_rate_refusal(e, lim.file, 1.0, &rf);
  res.max_tcp_speed = rf.v;
  res.max_tcp_acceleration = rf.a;

  // The file, and pkmd's own reading of it: a refusal here is a bug, never written.
  char head[256];
  std::snprintf(head, sizeof head, "f0 %.6g Hz, %d harmonics (highest %.6g Hz), %d periods of %.6g s, rows every %g s",
                e.fundamental_hz(), e.coefficients().harmonics(), e.fundamental_hz() * e.coefficients().harmonics(),
                e.periods(), e.period(), o.row_period);
  res.csv = excitation_csv(e, o.row_period,
                           {"pkm-identify excite: excitation trajectory about home (docs/identification.md)", head,
                            "seed " + std::to_string(o.seed) + ", condition number of the base regressor " +
                                g(res.series_condition_number, 5)});
  auto pb = check_excitation_file(model, res.csv, e, lim, 1e-3);
  if (!pb) return R::failure("excitation: bug: the written file does not pass pkmd's check: " + pb.error());
  res.playback = *pb;
  constexpr double kMaxPositionError = 1e-6, kMaxAngleError = 1e-6;  // [m], [rad]
  if (!(pb->max_position_error < kMaxPositionError && pb->max_angle_error < kMaxAngleError))
    return R::failure("excitation: bug: the file's playback is " + g(pb->max_position_error) + " m, " +
                      g(pb->max_angle_error) + " rad off the series (rows too far apart)");
  res.condition_number = regressor_condition(model, layout, res.base, *pb->file, instants, o.coulomb_velocity);
  if (!(std::abs(res.condition_number - res.series_condition_number) <= 0.01 * res.series_condition_number))
    return R::failure("excitation: bug: condition number " + g(res.condition_number) + " on the playback, " +
                      g(res.series_condition_number) + " on the series");
  res.peak_current = model.machine.drives.current_limit;
  res.max_current = pb->figures.force_max.maxCoeff() / model.machine.drives.force_constant;
  res.seconds = elapsed();
  return res;
}

}  // namespace pkmd::ident
