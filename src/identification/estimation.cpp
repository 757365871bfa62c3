// SPDX-License-Identifier: Apache-2.0
#include "pkmd/identification/estimation.hpp"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "pkmd/identification/filter.hpp"
#include "pkmd/identification/regressor.hpp"
#include "pkmd/kinematics/forward_kinematics.hpp"
#include "pkmd/kinematics/rotation.hpp"

namespace pkmd::ident {

namespace {

std::string num(double v, int digits = 4) {
  char b[40];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

// Strut body sets of a layout: one (shared) or six (per strut).
int strut_sets(const ParameterLayout& layout) { return layout.options().per_strut ? kNumStruts : 1; }

// --- the Ceres parameterisation ------------------------------------------------------------
//
// theta -> p, physically consistent for every theta:
//   platform (10): the pseudo-inertia J = [[Sigma, h], [h^T, m]] about the TCP as L L^T, L
//     lower triangular with its diagonal exp(.) (log-Cholesky, Rucker & Wensing 2022); the
//     inertia about the TCP I = tr(Sigma) 1 - Sigma.
//   per strut set (11): ring I_n = (I_s + I_k) sigmoid(x) (positive and within the triangle
//     inequality: the config's check) with its mass, I_s, I_k held; stator and slider (5 each)
//     m = exp(a), l = stroke_max sigmoid(b) (the COM on the axis, within the config's range),
//     Sigma about the COM diag(exp c, exp d, exp e) in (s x u, s, u): the same body as the 2x2
//     log-Cholesky of [[Sigma_z, h], [h, m]] with Sigma_x, Sigma_y > 0, and l bounded.
//   friction: coulomb and viscous the squares of theirs (>= 0); offsets free.
struct ThetaMap {
  int n_p = 0, n_theta = 0, sets = 1;
  bool offset = false;
  double l_max = 1;
  std::vector<int> ring, stator, slider;  // p offsets per set
  std::vector<double> ring_m, ring_s, ring_k;
  int coulomb = 0, viscous = 0, offset_p = -1;  // p offsets
  std::vector<int> logs;                        // theta entries that are logarithms (or logits): bounded in the search
  static constexpr int kSet = 11;
  int theta_set(int s) const { return 10 + kSet * s; }
  int theta_friction() const { return 10 + kSet * sets; }
};

ThetaMap make_map(const ParameterLayout& layout, const Eigen::VectorXd& p_config, double l_max) {
  ThetaMap m;
  m.n_p = layout.size();
  m.sets = strut_sets(layout);
  m.offset = layout.options().friction_offset;
  m.l_max = l_max;
  for (int s = 0; s < m.sets; ++s) {
    m.ring.push_back(layout.ring(s));
    m.stator.push_back(layout.stator(s));
    m.slider.push_back(layout.slider(s));
    m.ring_m.push_back(p_config(layout.ring(s)));
    m.ring_s.push_back(p_config(layout.ring(s) + 2));
    m.ring_k.push_back(p_config(layout.ring(s) + 3));
  }
  m.coulomb = layout.coulomb(0);
  m.viscous = layout.viscous(0);
  m.offset_p = layout.offset(0);
  m.n_theta = m.theta_friction() + (m.offset ? 3 : 2) * kNumStruts;
  m.logs = {0, 2, 5, 9};
  for (int s = 0; s < m.sets; ++s)
    for (int i = 0; i < ThetaMap::kSet; ++i) m.logs.push_back(m.theta_set(s) + i);
  return m;
}

// Margin inside the consistency bounds [kg m^2, kg]: a solution on a bound (a body that the
// data would make flatter than flat) still reads back through the config's checks ("each
// inertia > 0 and at most the sum of the others") after being written and read.
constexpr double kFloor = 1e-9;

template <class T>
T sigmoid(const T& x) {
  using std::exp;
  return T(1) / (T(1) + exp(-x));
}

template <class T>
void strut_body_to_p(const T* th, double l_max, T* p) {
  using std::exp;
  const T m = exp(th[0]);
  const T l = T(l_max) * sigmoid(th[1]);
  const T sx = exp(th[2]) + kFloor, sy = exp(th[3]) + kFloor, sz = exp(th[4]) + kFloor;
  const T ml2 = m * l * l;
  p[0] = m;
  p[1] = m * l;
  p[2] = sy + sz + ml2;
  p[3] = sx + sz + ml2;
  p[4] = sx + sy;
}

template <class T>
void theta_to_p(const ThetaMap& map, const T* th, T* p) {
  using std::exp;
  for (int i = 0; i < map.n_p; ++i) p[i] = T(0);
  // Platform.
  T L[4][4];
  for (auto& row : L)
    for (T& v : row) v = T(0);
  int k = 0;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c <= r; ++c) L[r][c] = (r == c) ? exp(th[k++]) : th[k++];
  T J[4][4];
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      T s = T(0);
      for (int i = 0; i <= std::min(r, c); ++i) s += L[r][i] * L[c][i];
      J[r][c] = r == c ? s + kFloor : s;
    }
  const T tr = J[0][0] + J[1][1] + J[2][2];
  p[0] = J[3][3];
  p[1] = J[0][3];
  p[2] = J[1][3];
  p[3] = J[2][3];
  p[4] = tr - J[0][0];
  p[5] = -J[0][1];
  p[6] = -J[0][2];
  p[7] = tr - J[1][1];
  p[8] = -J[1][2];
  p[9] = tr - J[2][2];
  for (int s = 0; s < map.sets; ++s) {
    const T* ts = th + map.theta_set(s);
    const auto u = static_cast<std::size_t>(s);
    T* pr = p + map.ring[u];
    pr[0] = T(map.ring_m[u]);
    pr[1] = T(kFloor) + T(map.ring_s[u] + map.ring_k[u] - 2 * kFloor) * sigmoid(ts[0]);
    pr[2] = T(map.ring_s[u]);
    pr[3] = T(map.ring_k[u]);
    strut_body_to_p(ts + 1, map.l_max, p + map.stator[u]);
    strut_body_to_p(ts + 6, map.l_max, p + map.slider[u]);
  }
  const T* tf = th + map.theta_friction();
  for (int j = 0; j < kNumStruts; ++j) {
    p[map.coulomb + j] = tf[j] * tf[j];
    p[map.viscous + j] = tf[kNumStruts + j] * tf[kNumStruts + j];
    if (map.offset) p[map.offset_p + j] = tf[2 * kNumStruts + j];
  }
}

double logit(double r) {
  r = std::clamp(r, 1e-9, 1 - 1e-9);
  return std::log(r / (1 - r));
}
double safe_log(double v, double ref) { return std::log(std::max(v, 1e-9 * std::max(ref, 1e-12))); }

void strut_body_from_p(const double* p, double l_max, double* th) {
  const double m = std::max(p[0], 1e-9);
  const double l = p[1] / m;
  const double ixc = p[2] - m * l * l, iyc = p[3] - m * l * l, izc = p[4];
  const double ref = std::abs(ixc) + std::abs(iyc) + std::abs(izc);
  th[0] = std::log(m);
  th[1] = logit(l / l_max);
  th[2] = safe_log((iyc + izc - ixc) / 2 - kFloor, ref);  // Sigma_x
  th[3] = safe_log((ixc + izc - iyc) / 2 - kFloor, ref);  // Sigma_y
  th[4] = safe_log((ixc + iyc - izc) / 2 - kFloor, ref);  // Sigma_z about the COM
}

// The theta of p (the start): p must be consistent; a value at a bound is moved just inside.
Eigen::VectorXd p_to_theta(const ThetaMap& map, const Eigen::VectorXd& p) {
  Eigen::VectorXd th = Eigen::VectorXd::Zero(map.n_theta);
  Eigen::Matrix4d J;
  Eigen::Matrix3d I;
  I << p(4), p(5), p(6), p(5), p(7), p(8), p(6), p(8), p(9);
  J.topLeftCorner<3, 3>() = 0.5 * I.trace() * Eigen::Matrix3d::Identity() - I;
  J.topRightCorner<3, 1>() = p.segment<3>(1);
  J.bottomLeftCorner<1, 3>() = p.segment<3>(1).transpose();
  J(3, 3) = p(0);
  Eigen::LLT<Eigen::Matrix4d> llt(J - kFloor * Eigen::Matrix4d::Identity() +
                                  1e-12 * J.trace() * Eigen::Matrix4d::Identity());
  if (llt.info() != Eigen::Success) throw Refusal("the config's platform body is not physically consistent");
  const Eigen::Matrix4d L = llt.matrixL();
  int k = 0;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c <= r; ++c) th(k++) = (r == c) ? std::log(L(r, c)) : L(r, c);
  for (int s = 0; s < map.sets; ++s) {
    const auto u = static_cast<std::size_t>(s);
    double* ts = th.data() + map.theta_set(s);
    ts[0] = logit((p(map.ring[u] + 1) - kFloor) / (map.ring_s[u] + map.ring_k[u] - 2 * kFloor));
    strut_body_from_p(p.data() + map.stator[u], map.l_max, ts + 1);
    strut_body_from_p(p.data() + map.slider[u], map.l_max, ts + 6);
  }
  double* tf = th.data() + map.theta_friction();
  for (int j = 0; j < kNumStruts; ++j) {
    tf[j] = std::sqrt(std::max(p(map.coulomb + j), 0.0));
    tf[kNumStruts + j] = std::sqrt(std::max(p(map.viscous + j), 0.0));
    if (map.offset) tf[2 * kNumStruts + j] = p(map.offset_p + j);
  }
  return th;
}

struct ConsistentCost {
  const ThetaMap* map;
  Eigen::MatrixXd M;  // R_b K (b x n)
  Eigen::VectorXd c;  // R_b p_base_hat
  Eigen::VectorXd w;  // prior weight per p: sqrt(eps_i) / scale_i
  Eigen::VectorXd p0;
  template <class T>
  bool operator()(T const* const* params, T* res) const {
    std::vector<T> p(static_cast<std::size_t>(map->n_p));
    theta_to_p(*map, params[0], p.data());
    const int b = static_cast<int>(M.rows());
    for (int r = 0; r < b; ++r) {
      T s = T(-c(r));
      for (int i = 0; i < map->n_p; ++i)
        if (M(r, i) != 0.0) s += M(r, i) * p[static_cast<std::size_t>(i)];
      res[r] = s;
    }
    for (int i = 0; i < map->n_p; ++i) res[b + i] = w(i) * (p[static_cast<std::size_t>(i)] - p0(i));
    return true;
  }
};

struct PMap {
  const ThetaMap* map;
  template <class T>
  bool operator()(T const* const* params, T* res) const {
    theta_to_p(*map, params[0], res);
    return true;
  }
};

constexpr int kStride = 8;

Eigen::MatrixXd jacobian_of(ceres::CostFunction& f, const Eigen::VectorXd& theta, int rows) {
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(rows, theta.size());
  Eigen::VectorXd r(rows);
  const double* params[] = {theta.data()};
  double* jac[] = {J.data()};
  f.Evaluate(params, r.data(), jac);
  return J;
}

// Five-point central differences (error (w T)^4 / 30: 1e-9 at 5 Hz and 2 kHz, where the
// three-point stencil's (w T)^2 / 6 would be 4e-5).
double d1(const std::vector<double>& x, std::size_t k, double T) {
  return (x[k - 2] - 8 * x[k - 1] + 8 * x[k + 1] - x[k + 2]) / (12 * T);
}
double d2(const std::vector<double>& x, std::size_t k, double T) {
  return (-x[k - 2] + 16 * x[k - 1] - 30 * x[k] + 16 * x[k + 1] - x[k + 2]) / (12 * T * T);
}

// Cubic Lagrange interpolation of the samples x(0..n-1) at the fractional index s (indices
// clamped at the ends, which the caller drops with the filter's edges).
template <class X>
double cubic_at(double s, std::size_t n, const X& x) {
  const double fl = std::floor(s), u = s - fl;
  const long m = static_cast<long>(fl);
  auto at = [&](long i) { return x(static_cast<std::size_t>(std::clamp<long>(i, 0, static_cast<long>(n) - 1))); };
  return -u * (u - 1) * (u - 2) / 6 * at(m - 1) + (u + 1) * (u - 1) * (u - 2) / 2 * at(m) -
         (u + 1) * u * (u - 2) / 2 * at(m + 1) + (u + 1) * u * (u - 1) / 6 * at(m + 2);
}

}  // namespace

// --- preparation ---------------------------------------------------------------------------

PreparedData prepare(const Recording& rec, const EstimationSetup& setup, const EstimateOptions& options,
                     PrepareFor purpose) {
  PreparedData out;
  out.rows = usable_rows(rec);
  const std::size_t n = out.rows.end - out.rows.begin, r0 = out.rows.begin;
  const Machine& mach = setup.model.machine;
  if (!(setup.rate_hz > 0) || !(setup.command_delay >= 0) || setup.command_delay > 10)
    throw Refusal(rec.source + ": rate " + num(setup.rate_hz) + " Hz or command delay " + num(setup.command_delay) +
                  " periods out of range");
  const double T = 1.0 / setup.rate_hz;
  std::unique_ptr<ZeroPhaseLowPass> lp;
  try {
    lp = std::make_unique<ZeroPhaseLowPass>(options.cutoff_hz, setup.rate_hz);
  } catch (const std::invalid_argument& e) {
    throw Refusal(std::string("filter: ") + e.what());
  }
  out.edge = lp->edge_samples() + static_cast<int>(std::ceil(setup.command_delay)) + 3;
  const std::size_t edge = static_cast<std::size_t>(out.edge);
  if (n == 0) throw Refusal(rec.source + ": no row is holding or moving (the drives were never enabled)");
  if (n < 4 * edge + 5)
    throw Refusal(rec.source + ": too short: " + std::to_string(n) + " usable rows (" + rec.where(r0) + " to line " +
                  std::to_string(Recording::line(out.rows.end - 1)) + "), fewer than " + std::to_string(4 * edge + 5) +
                  " (the filter's edges alone take " + std::to_string(2 * edge) + ")");
  if (out.rows.dropped > 0)
    out.notes.push_back("used rows " + rec.where(r0) + " to line " + std::to_string(Recording::line(out.rows.end - 1)) +
                        ", the longest run of holding/moving; " + std::to_string(out.rows.dropped) +
                        " rows of other states (or shorter runs) not used");

  // Positions: a drive's sample that did not arrive this cycle (fresh bit clear) was
  // extrapolated by the controller, not measured: interpolated linearly between measured ones.
  std::array<std::vector<double>, kNumStruts> q, f, coul;
  std::array<std::vector<int>, kNumStruts> sat_sum;  // prefix sums of saturated raw samples
  const double i_limit = mach.drives.current_limit * options.saturation_level;
  std::vector<std::uint8_t> any_sat(n, 0);
  for (int j = 0; j < kNumStruts; ++j) {
    auto& x = q[static_cast<std::size_t>(j)];
    x.resize(n);
    std::size_t last = n;  // last fresh row
    for (std::size_t k = 0; k < n; ++k) {
      x[k] = rec.q[r0 + k](j);
      if (!((rec.fresh[r0 + k] >> j) & 1)) continue;
      if (last == n && k > 0)
        for (std::size_t m = 0; m < k; ++m) x[m] = x[k];  // before the first fresh: hold it
      if (last != n && k > last + 1)
        for (std::size_t m = last + 1; m < k; ++m) {
          x[m] = x[last] + (x[k] - x[last]) * static_cast<double>(m - last) / static_cast<double>(k - last);
          ++out.interpolated;
        }
      last = k;
    }
    if (last == n) throw Refusal(rec.source + ": drive " + std::to_string(j + 1) + "'s position never arrived (fresh)");
    for (std::size_t m = last + 1; m < n; ++m) x[m] = x[last];
    lp->apply(x);

    // Forces: the current commanded at sample k acts in the middle of its period
    // command_delay periods later, so the force at t_k is the current of t_k - delay T:
    // cubic (Lagrange) interpolation between the samples around it.
    auto& y = f[static_cast<std::size_t>(j)];
    y.resize(n);
    for (std::size_t k = 0; k < n; ++k)
      y[k] = mach.drives.force_constant * cubic_at(static_cast<double>(k) - setup.command_delay, n,
                                                   [&](std::size_t m) { return rec.current[r0 + m](j); });
    lp->apply(y);
    // The Coulomb column sees the force's discretisation too: current m stands for the force at
    // t_m + delay T, so the column is ramp(q'(t_m + delay T)) for each m, then interpolated
    // back to t_k like the current (a velocity reversal between two samples then falls where
    // it falls in the force; at the samples themselves it would be off by up to half a period,
    // 0.13 N rms of residual on the test excitation).
    std::vector<double> v(n), g(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t kk = std::clamp<std::size_t>(k, 2, n - 3);
      v[k] = d1(x, kk, T);
    }
    for (std::size_t m = 0; m < n; ++m) {
      const double vm = cubic_at(static_cast<double>(m) + setup.command_delay, n, [&](std::size_t i) { return v[i]; });
      g[m] = setup.coulomb_velocity > 0 ? std::clamp(vm / setup.coulomb_velocity, -1.0, 1.0)
                                        : static_cast<double>((vm > 0) - (vm < 0));
    }
    auto& cj = coul[static_cast<std::size_t>(j)];
    cj.resize(n);
    for (std::size_t k = 0; k < n; ++k)
      cj[k] = cubic_at(static_cast<double>(k) - setup.command_delay, n, [&](std::size_t i) { return g[i]; });
    lp->apply(cj);
    auto& ss = sat_sum[static_cast<std::size_t>(j)];
    ss.assign(n + 1, 0);
    for (std::size_t k = 0; k < n; ++k) {
      const bool sat = std::abs(rec.current[r0 + k](j)) >= i_limit;
      ss[k + 1] = ss[k] + (sat ? 1 : 0);
      if (sat) any_sat[k] = 1;
    }
  }
  if (out.interpolated > 0)
    out.notes.push_back(std::to_string(out.interpolated) +
                        " drive positions that did not arrive in their cycle interpolated between measured ones");
  std::size_t n_sat = 0;
  for (std::size_t k = edge; k + edge < n; ++k) n_sat += any_sat[k];
  out.saturated_share = static_cast<double>(n_sat) / static_cast<double>(n - 2 * edge);
  if (out.saturated_share > options.max_saturated_share)
    throw Refusal(rec.source + ": saturated: a drive's current at its limit (" + num(mach.drives.current_limit) +
                  " A) in " + num(100 * out.saturated_share, 3) + " % of the samples, more than " +
                  num(100 * options.max_saturated_share, 3) + " %: the force is not known there");
  if (n_sat > 0)
    out.notes.push_back(num(100 * out.saturated_share, 3) +
                        " % of the samples with a saturated current: that drive's equations near them not used");

  // Motion time at full rate.
  std::size_t moving = 0;
  for (std::size_t k = edge; k + edge < n; ++k) {
    double v = 0;
    for (const auto& x : q) v = std::max(v, std::abs(d1(x, k, T)));
    if (v >= options.min_speed) ++moving;
  }
  out.motion_time = static_cast<double>(moving) * T;

  const double per_second =
      purpose == PrepareFor::estimation ? options.decimation_ratio * options.cutoff_hz : 10.0 * options.cutoff_hz;
  out.step = std::max(1, static_cast<int>(std::lround(setup.rate_hz / per_second)));
  // A saturated raw sample spoils the filtered force over the filter's support around it.
  const std::size_t reach = static_cast<std::size_t>(lp->edge_samples()) + 3;

  Pose pose = mach.home_pose;
  IkData<double> ik;
  int singular = 0;
  out.samples.reserve((n - 2 * edge) / static_cast<std::size_t>(out.step) + 1);
  for (std::size_t k = edge; k + edge < n; k += static_cast<std::size_t>(out.step)) {
    PreparedSample s;
    s.row = r0 + k;
    s.t = rec.t[r0 + k];
    StrutVec qf, qdd;
    for (int j = 0; j < kNumStruts; ++j) {
      const auto& x = q[static_cast<std::size_t>(j)];
      qf(j) = x[k];
      s.q_dot(j) = d1(x, k, T);
      qdd(j) = d2(x, k, T);
      s.force(j) = f[static_cast<std::size_t>(j)][k];
      s.coulomb(j) = coul[static_cast<std::size_t>(j)][k];
    }
    FkResult fk = forward_kinematics(setup.model, qf, pose, ik);
    if (fk.status != KinStatus::ok) {  // a far warm start: once more from home
      pose = mach.home_pose;
      fk = forward_kinematics(setup.model, qf, pose, ik, FkOptions{.max_iterations = 50});
    }
    if (fk.status != KinStatus::ok)
      throw Refusal(rec.where(s.row) + ": forward kinematics of the filtered strut lengths failed (" +
                    to_string(fk.status) + ")");
    s.pose = pose;
    const Mat6 Jq = actuator_jacobian(ik);
    const Eigen::PartialPivLU<Mat6> lu(Jq);
    if (!(lu.rcond() >= mach.min_jacobian_rcond)) {
      ++singular;
      continue;
    }
    s.twist = lu.solve(s.q_dot);
    // q''_j = u_j . (a_E + alpha x b_j) + u_j . (omega x (omega x b_j)) + |v_j|^2 - (u_j . v_j)^2) / q_j:
    // J_q theta'' = q'' - (J_q' theta'), the last two terms (exact, no angle rates needed).
    const Vec3 omega = s.twist.tail<3>();
    StrutVec c;
    for (int j = 0; j < kNumStruts; ++j) {
      const Vec3 vj = s.twist.head<3>() + omega.cross(ik.b[j]);
      const double uv = ik.u[j].dot(vj);
      c(j) = ik.u[j].dot(omega.cross(omega.cross(ik.b[j]))) + (vj.squaredNorm() - uv * uv) * ik.inv_q(j);
    }
    s.acceleration = lu.solve(qdd - c);
    for (int j = 0; j < kNumStruts; ++j) {
      const auto& ss = sat_sum[static_cast<std::size_t>(j)];
      const std::size_t lo = k >= reach ? k - reach : 0, hi = std::min(n, k + reach + 1);
      const bool sat = ss[hi] - ss[lo] > 0;
      const bool fast = purpose == PrepareFor::validation || std::abs(s.q_dot(j)) >= options.min_speed;
      if (!sat && fast) {
        s.use |= static_cast<std::uint8_t>(1u << j);
        ++out.equations;
      }
    }
    out.samples.push_back(s);
  }
  if (singular > 0)
    out.notes.push_back(std::to_string(singular) + " samples near a singularity (rcond(J_q) below " +
                        num(mach.min_jacobian_rcond) + ") not used");
  return out;
}

// --- least squares -------------------------------------------------------------------------

void stack_base_regressor(const PreparedData& data, const EstimationSetup& setup, const ParameterLayout& layout,
                          const BaseParameters& base, Eigen::MatrixXd& Y, Eigen::VectorXd& f, std::vector<int>& drive) {
  const int b = base.rank;
  Y.resize(data.equations, b);
  f.resize(data.equations);
  drive.assign(static_cast<std::size_t>(data.equations), 0);
  Regressor Yfull(6, layout.size());
  IkData<double> ik;
  int r = 0;
  for (const PreparedSample& s : data.samples) {
    if (s.use == 0) continue;
    inverse_kinematics(setup.model, s.pose, ik);
    if (!drive_regressor(setup.model, layout, ik, s.twist, s.acceleration, s.q_dot, setup.coulomb_velocity, Yfull))
      continue;
    for (int j = 0; j < kNumStruts; ++j) Yfull(j, layout.coulomb(j)) = s.coulomb(j);
    const Eigen::MatrixXd YB = base_columns(base, Yfull);
    for (int j = 0; j < kNumStruts; ++j) {
      if (!((s.use >> j) & 1)) continue;
      Y.row(r) = YB.row(j);
      f(r) = s.force(j);
      drive[static_cast<std::size_t>(r)] = j;
      ++r;
    }
  }
  Y.conservativeResize(r, b);
  f.conservativeResize(r);
  drive.resize(static_cast<std::size_t>(r));
}

WlsResult weighted_least_squares(const Eigen::MatrixXd& Y, const Eigen::VectorXd& f, const std::vector<int>& drive) {
  WlsResult w;
  const Eigen::Index N = Y.rows(), b = Y.cols();
  w.equations = static_cast<int>(N);
  // Column scaling: the units differ (kg, kg m^2, N s/m) by orders of magnitude.
  Eigen::VectorXd d(b);
  for (Eigen::Index c = 0; c < b; ++c) {
    const double nrm = Y.col(c).norm();
    d(c) = nrm > 0 ? 1.0 / nrm : 1.0;
  }
  Eigen::MatrixXd A = Y * d.asDiagonal();
  const Eigen::VectorXd x_ols = Eigen::HouseholderQR<Eigen::MatrixXd>(A).solve(f);
  w.ols = d.asDiagonal() * x_ols;
  const Eigen::VectorXd r = f - Y * w.ols;
  StrutVec ss = StrutVec::Zero(), cnt = StrutVec::Zero();
  for (Eigen::Index i = 0; i < N; ++i) {
    ss(drive[static_cast<std::size_t>(i)]) += r(i) * r(i);
    cnt(drive[static_cast<std::size_t>(i)]) += 1;
  }
  // Each drive's share of the b degrees of freedom the fit took.
  for (int j = 0; j < kNumStruts; ++j) {
    const double dof = cnt(j) - static_cast<double>(b) * cnt(j) / static_cast<double>(N);
    w.sigma(j) = cnt(j) > 0 ? std::sqrt(ss(j) / std::max(dof, 1.0)) : 0.0;
  }
  const double floor = std::max(1e-9 * w.sigma.maxCoeff(), 1e-12);  // a noise-free drive
  Eigen::VectorXd rw(N);
  for (Eigen::Index i = 0; i < N; ++i) rw(i) = 1.0 / std::max(w.sigma(drive[static_cast<std::size_t>(i)]), floor);
  A = rw.asDiagonal() * A;
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(A);
  const Eigen::VectorXd x = qr.solve(rw.cwiseProduct(f));
  w.wls = d.asDiagonal() * x;
  const double res2 = (rw.cwiseProduct(f) - A * x).squaredNorm();
  w.weighted_variance = res2 / static_cast<double>(std::max<Eigen::Index>(N - b, 1));
  const Eigen::MatrixXd R = qr.matrixQR().topRows(b).triangularView<Eigen::Upper>();
  // Condition number of the weighted base regressor with unit-norm columns (R's columns have
  // A's norms).
  Eigen::VectorXd cn(b);
  for (Eigen::Index c = 0; c < b; ++c) cn(c) = R.col(c).norm();
  const Eigen::MatrixXd Rn = R * cn.cwiseMax(1e-300).cwiseInverse().asDiagonal();
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(Rn).singularValues();
  w.condition_number = sv(b - 1) > 0 ? sv(0) / sv(b - 1) : std::numeric_limits<double>::infinity();
  const Eigen::MatrixXd Rinv = R.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(b, b));
  w.covariance = w.weighted_variance * d.asDiagonal() * (Rinv * Rinv.transpose()) * d.asDiagonal();
  w.std = w.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
  // R_b = R D^-1 / s: R_b^T R_b = (Y^T W Y) / s^2, the information of the base parameters.
  w.information_sqrt = R * d.cwiseInverse().asDiagonal() / std::sqrt(std::max(w.weighted_variance, 1e-300));
  return w;
}

// --- parameters ----------------------------------------------------------------------------

Eigen::VectorXd parameter_scale(const ParameterLayout& layout, const Eigen::VectorXd& p_config) {
  Eigen::VectorXd s(layout.size());
  for (int i = 0; i < layout.size(); ++i) {
    const std::string& u = layout.info(i).unit;
    const double floor = u == "kg" ? 0.1 : u == "kg m" ? 0.01 : u == "kg m^2" ? 1e-3 : 1.0;
    s(i) = std::max(std::abs(p_config(i)), floor);
  }
  return s;
}

std::vector<bool> held_parameters(const BaseParameters& base, const ParameterLayout& layout,
                                  const Eigen::VectorXd& scale) {
  const int n = layout.size(), b = base.rank;
  std::vector<bool> held(static_cast<std::size_t>(n), true);
  std::vector<Eigen::VectorXd> basis;
  double top = 0;
  for (int i = 0; i < n; ++i) top = std::max(top, (base.K.col(i) * scale(i)).norm());
  for (int i = 0; i < n && static_cast<int>(basis.size()) < b; ++i) {
    const Eigen::VectorXd v0 = base.K.col(i) * scale(i);
    const double n0 = v0.norm();
    if (!(n0 > 1e-10 * top)) continue;  // moves nothing
    Eigen::VectorXd v = v0;
    for (int pass = 0; pass < 2; ++pass)
      for (const auto& e : basis) v -= e.dot(v) * e;
    if (v.norm() > 1e-7 * n0) {
      basis.push_back(v.normalized());
      held[static_cast<std::size_t>(i)] = false;
    }
  }
  return held;
}

std::vector<PhysicalInfo> physical_names(const ParameterLayout& layout) {
  std::vector<PhysicalInfo> v;
  v.push_back({"platform.mass", "kg"});
  for (int i = 0; i < 3; ++i) v.push_back({"platform.com[" + std::to_string(i) + "]", "m"});
  for (int i = 0; i < 3; ++i) v.push_back({"platform.inertia[" + std::to_string(i) + "]", "kg m^2"});
  for (int i = 0; i < 3; ++i) v.push_back({"platform.inertia_products[" + std::to_string(i) + "]", "kg m^2"});
  v.push_back({"ring.mass", "kg"});
  for (int i = 0; i < 3; ++i) v.push_back({"ring.inertia[" + std::to_string(i) + "]", "kg m^2"});
  v.push_back({"stator.mass", "kg"});
  v.push_back({"stator.com_from_base_joint", "m"});
  for (int i = 0; i < 3; ++i) v.push_back({"stator.inertia[" + std::to_string(i) + "]", "kg m^2"});
  v.push_back({"slider.mass", "kg"});
  v.push_back({"slider.com_from_platform_joint", "m"});
  for (int i = 0; i < 3; ++i) v.push_back({"slider.inertia[" + std::to_string(i) + "]", "kg m^2"});
  for (int j = 0; j < kNumStruts; ++j) v.push_back({"drive[" + std::to_string(j) + "].coulomb", "N"});
  for (int j = 0; j < kNumStruts; ++j) v.push_back({"drive[" + std::to_string(j) + "].viscous", "N s/m"});
  if (layout.options().friction_offset)
    for (int j = 0; j < kNumStruts; ++j) v.push_back({"drive[" + std::to_string(j) + "].offset", "N"});
  return v;
}

Eigen::VectorXd physical_values(const ParameterLayout& layout, const Eigen::VectorXd& p) {
  std::vector<double> v;
  const double m = p(0);
  const Vec3 c = p.segment<3>(1) / m;
  Mat3 I;
  I << p(4), p(5), p(6), p(5), p(7), p(8), p(6), p(8), p(9);
  const Mat3 Ic = I - m * (c.squaredNorm() * Mat3::Identity() - c * c.transpose());
  v.push_back(m);
  for (int i = 0; i < 3; ++i) v.push_back(c(i));
  for (int i = 0; i < 3; ++i) v.push_back(Ic(i, i));
  v.push_back(Ic(0, 1));
  v.push_back(Ic(0, 2));
  v.push_back(Ic(1, 2));
  const int r = layout.ring(0);
  for (int i = 0; i < 4; ++i) v.push_back(p(r + i));
  for (const int o : {layout.stator(0), layout.slider(0)}) {
    const double ms = p(o), l = p(o + 1) / ms;
    v.push_back(ms);
    v.push_back(l);
    v.push_back(p(o + 2) - ms * l * l);
    v.push_back(p(o + 3) - ms * l * l);
    v.push_back(p(o + 4));
  }
  for (int j = 0; j < kNumStruts; ++j) v.push_back(p(layout.coulomb(j)));
  for (int j = 0; j < kNumStruts; ++j) v.push_back(p(layout.viscous(j)));
  if (layout.options().friction_offset)
    for (int j = 0; j < kNumStruts; ++j) v.push_back(p(layout.offset(j)));
  return Eigen::Map<Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

Eigen::MatrixXd physical_jacobian(const ParameterLayout& layout, const Eigen::VectorXd& p,
                                  const Eigen::VectorXd& scale) {
  const Eigen::VectorXd g0 = physical_values(layout, p);
  Eigen::MatrixXd G(g0.size(), p.size());
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    const double h = 1e-6 * scale(i);
    Eigen::VectorXd a = p, b = p;
    a(i) += h;
    b(i) -= h;
    G.col(i) = (physical_values(layout, a) - physical_values(layout, b)) / (2 * h);
  }
  return G;
}

bool physically_consistent(const ParameterLayout& layout, const Eigen::VectorXd& p, double stroke_max,
                           std::string* why) {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (!p.allFinite()) return fail("a parameter is not finite");
  Eigen::Matrix4d J;
  Mat3 I;
  I << p(4), p(5), p(6), p(5), p(7), p(8), p(6), p(8), p(9);
  J.topLeftCorner<3, 3>() = 0.5 * I.trace() * Mat3::Identity() - I;
  J.topRightCorner<3, 1>() = p.segment<3>(1);
  J.bottomLeftCorner<1, 3>() = p.segment<3>(1).transpose();
  J(3, 3) = p(0);
  const Eigen::Vector4d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d>(J).eigenvalues();
  if (!(ev(0) > 0)) {
    if (!(p(0) > 0)) return fail("platform: mass " + num(p(0)) + " kg is not positive");
    const Eigen::VectorXd g = physical_values(layout, p);
    Mat3 Ic;
    Ic << g(4), g(7), g(8), g(7), g(5), g(9), g(8), g(9), g(6);
    const Vec3 pm = Eigen::SelfAdjointEigenSolver<Mat3>(Ic).eigenvalues();
    return fail("platform: the pseudo-inertia is not positive definite (principal moments about the COM " + num(pm(0)) +
                ", " + num(pm(1)) + ", " + num(pm(2)) + " kg m^2: a negative one, or one above the sum of the others)");
  }
  for (int s = 0; s < strut_sets(layout); ++s) {
    const int r = layout.ring(s);
    if (!(p(r + 1) > 0) || p(r + 1) > p(r + 2) + p(r + 3))
      return fail("ring: I_n " + num(p(r + 1)) + " kg m^2 not in (0, I_s + I_k]");
    for (const auto& [o, name] : {std::pair{layout.stator(s), "stator"}, std::pair{layout.slider(s), "slider"}}) {
      const double m = p(o), l = p(o + 1) / m;
      if (!(m > 0)) return fail(std::string(name) + ": mass " + num(m) + " kg is not positive");
      if (l < 0 || l > stroke_max)
        return fail(std::string(name) + ": COM " + num(l) + " m from its joint, outside [0, " + num(stroke_max) +
                    "] m");
      const double ix = p(o + 2) - m * l * l, iy = p(o + 3) - m * l * l, iz = p(o + 4);
      if (!(iy + iz - ix > 0) || !(ix + iz - iy > 0) || !(ix + iy - iz > 0))
        return fail(std::string(name) + ": inertia about the COM " + num(ix) + ", " + num(iy) + ", " + num(iz) +
                    " kg m^2 not a body's (each positive and below the sum of the others)");
    }
  }
  for (int j = 0; j < kNumStruts; ++j)
    if (p(layout.coulomb(j)) < 0 || p(layout.viscous(j)) < 0)
      return fail("drive " + std::to_string(j + 1) + ": friction negative (coulomb " + num(p(layout.coulomb(j))) +
                  " N, viscous " + num(p(layout.viscous(j))) + " N s/m)");
  return true;
}

ConsistentResult consistent_solution(const ParameterLayout& layout, const BaseParameters& base,
                                     const Eigen::VectorXd& base_hat, const Eigen::MatrixXd& information_sqrt,
                                     const Eigen::VectorXd& p_config, const std::vector<bool>& held,
                                     const Machine& machine, const EstimateOptions& options,
                                     const Eigen::VectorXd& start) {
  const ThetaMap map = make_map(layout, p_config, machine.stroke_max);
  const Eigen::VectorXd scale = parameter_scale(layout, p_config);
  auto* functor = new ConsistentCost;
  functor->map = &map;
  functor->M = information_sqrt * base.K;
  functor->c = information_sqrt * base_hat;
  functor->p0 = p_config;
  functor->w.resize(map.n_p);
  for (int i = 0; i < map.n_p; ++i)
    functor->w(i) = std::sqrt(held[static_cast<std::size_t>(i)] ? options.held_eps : options.prior_eps) / scale(i);
  const int b = base.rank, n_res = b + map.n_p;
  auto* cost = new ceres::DynamicAutoDiffCostFunction<ConsistentCost, kStride>(functor);
  cost->AddParameterBlock(map.n_theta);
  cost->SetNumResiduals(n_res);

  Eigen::VectorXd theta = p_to_theta(map, start.size() ? start : p_config);
  ceres::Problem problem;  // owns cost
  problem.AddResidualBlock(cost, nullptr, theta.data());
  // A trial step to exp(700) is a non-finite residual Ceres would report (and reject): the
  // logarithms stay within 25 (a factor 7e10) of their start.
  for (const int i : map.logs) {
    problem.SetParameterLowerBound(theta.data(), i, theta(i) - 25.0);
    problem.SetParameterUpperBound(theta.data(), i, theta(i) + 25.0);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = 1e-12;
  so.gradient_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  ConsistentResult out;
  out.iterations = static_cast<int>(summary.iterations.size());
  out.report = summary.BriefReport();
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.p.resize(map.n_p);
  theta_to_p(map, theta.data(), out.p.data());
  out.data_cost = 0.5 * (information_sqrt * (base.K * out.p - base_hat)).squaredNorm();

  // Covariance: at the solution theta*(p_base_hat), a change of the data residual dr moves
  // theta by -H^-1 J^T dr (Gauss-Newton, H = J^T J), and dr = R_b d(p_base_hat) has unit
  // covariance, so cov(theta) = H^-1 J_d^T J_d H^-1 (the prior rows carry no data noise) and
  // cov(p) = P cov(theta) P^T with P = dp/dtheta.
  // Through the SVD of J (J^+ = V S^-1 U^T, dtheta = -J^+ dr): cov(theta) = J^+ [I 0; 0 0] J^+^T
  // = V S^-1 U_d^T U_d S^-1 V^T, U_d the data rows of U. Its singular values span the square
  // root of H's range (data information against the small prior), which double holds.
  const Eigen::MatrixXd J = jacobian_of(*cost, theta, n_res);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  Eigen::VectorXd sinv = Eigen::VectorXd::Zero(sv.size());
  for (Eigen::Index i = 0; i < sv.size(); ++i)
    if (sv(i) > 1e-15 * sv(0)) sinv(i) = 1.0 / sv(i);
  const Eigen::MatrixXd Ud = svd.matrixU().topRows(b);
  const Eigen::MatrixXd A = svd.matrixV() * sinv.asDiagonal() * Ud.transpose();  // n_theta x b
  const Eigen::MatrixXd cov_theta = A * A.transpose();
  auto* pf = new PMap{&map};
  ceres::DynamicAutoDiffCostFunction<PMap, kStride> pcost(pf);
  pcost.AddParameterBlock(map.n_theta);
  pcost.SetNumResiduals(map.n_p);
  const Eigen::MatrixXd P = jacobian_of(pcost, theta, map.n_p);
  out.covariance = P * cov_theta * P.transpose();
  return out;
}

// --- the whole estimate --------------------------------------------------------------------

// A recording whose forces no machine explains is refused rather than written as parameters
// (found by attacking it: all currents zero, their signs flipped, two drives swapped, one
// drive's current dead each gave an identified.yaml with exit 0 that tracked 5-14 times worse):
//  - the physically consistent fit far worse than the unconstrained one: the least squares
//    wanted bodies no machine has (negative masses: a current's sign, the force constant);
//  - one drive's residual far above the others': its current, force constant or encoder is
//    not what the model assumes;
//  - the model leaving a fifth of a drive's force unexplained (two drives' signals swapped:
//    every residual 30-100 % of its force).
// Margins: on clean data the two fits agree to 2 %, the drives' residuals to 30 %, and the
// residual is 0.4 % of the force (0.1 % current noise; a real machine's model error some %).
namespace {
void refuse_implausible_fit(const std::string& source, const Estimate& e, const StrutVec& rms_force) {
  for (int j = 0; j < kNumStruts; ++j) {
    const double floor = 0.01 * rms_force(j) + 1e-6;  // [N]
    if (e.rms_consistent(j) > 1.5 * e.rms_wls(j) + floor)
      throw Refusal(source + ": the forces ask for bodies no machine has: drive " + std::to_string(j + 1) +
                    "'s residual is " + num(e.rms_consistent(j), 3) + " N with physically consistent bodies against " +
                    num(e.rms_wls(j), 3) + " N unconstrained (" + e.solver_report +
                    "); check the current's sign and scale (force constant " +
                    "machine.drives.force_constant) and the drives' order against their struts");
  }
  for (int j = 0; j < kNumStruts; ++j)
    if (e.rms_wls(j) > 0.2 * rms_force(j))
      throw Refusal(source + ": the model does not explain the forces: drive " + std::to_string(j + 1) +
                    "'s residual is " + num(e.rms_wls(j), 3) + " N of its " + num(rms_force(j), 3) +
                    " N rms force; check that each drive's current and encoder belong to the strut it is "
                    "configured for, and the force constant");
  StrutVec sorted = e.rms_wls;
  std::sort(sorted.data(), sorted.data() + kNumStruts);
  const double median = 0.5 * (sorted(2) + sorted(3));
  for (int j = 0; j < kNumStruts; ++j)
    if (e.rms_wls(j) > 10.0 * median + 0.01 * rms_force(j))
      throw Refusal(source + ": drive " + std::to_string(j + 1) + "'s forces are not explained by the model: its " +
                    "residual is " + num(e.rms_wls(j), 3) + " N, the drives' median " + num(median, 3) +
                    " N; check its current signal, force constant and encoder (and that it is the strut it is "
                    "configured for)");
}
}  // namespace

DriveFriction friction_estimate_of(const ControllerGains& gains) {
  DriveFriction f;
  for (int j = 0; j < kNumStruts; ++j) {
    f.coulomb(j) = gains.friction_coulomb[static_cast<std::size_t>(j)];
    f.viscous(j) = gains.friction_viscous[static_cast<std::size_t>(j)];
  }
  return f;
}

EstimationSetup estimation_setup(const Machine& machine, const ControllerGains& gains, double rate_hz,
                                 double command_delay, const std::string& config_name) {
  EstimationSetup s;
  s.model = make_model(machine);
  s.friction = friction_estimate_of(gains);
  s.rate_hz = rate_hz;
  s.command_delay = command_delay;
  s.coulomb_velocity = gains.friction_velocity;
  s.config_name = config_name;
  return s;
}

Estimate estimate(const Recording& rec, const EstimationSetup& setup, const EstimateOptions& options) {
  const PreparedData data = prepare(rec, setup, options, PrepareFor::estimation);
  Estimate e;
  e.layout = ParameterLayout(options.parameters);
  e.notes = data.notes;
  e.cutoff_hz = options.cutoff_hz;
  e.motion_time = data.motion_time;
  if (data.motion_time < options.min_motion_time)
    throw Refusal(rec.source + ": too short: " + num(data.motion_time, 3) + " s of motion (a drive faster than " +
                  num(options.min_speed * 1e3) + " mm/s), fewer than " + num(options.min_motion_time) + " s");
  e.base = find_base_parameters(setup.model, e.layout, options.base_states, options.base_seed);
  const int b = e.base.rank;
  Eigen::MatrixXd Y;
  Eigen::VectorXd f;
  std::vector<int> drive;
  stack_base_regressor(data, setup, e.layout, e.base, Y, f, drive);
  std::array<int, kNumStruts> per_drive{};
  for (const int j : drive) ++per_drive[static_cast<std::size_t>(j)];
  for (int j = 0; j < kNumStruts; ++j)
    if (per_drive[static_cast<std::size_t>(j)] < b)
      throw Refusal(rec.source + ": not exciting: drive " + std::to_string(j + 1) + " has " +
                    std::to_string(per_drive[static_cast<std::size_t>(j)]) + " equations faster than " +
                    num(options.min_speed * 1e3) + " mm/s, fewer than the " + std::to_string(b) + " base parameters");
  e.samples = static_cast<int>(data.samples.size());
  e.equations = static_cast<int>(Y.rows());
  const WlsResult w = weighted_least_squares(Y, f, drive);
  e.condition_number = w.condition_number;
  if (!(w.condition_number <= options.max_condition))
    throw Refusal(rec.source + ": not exciting: the condition number of the base regressor is " +
                  num(w.condition_number, 3) + ", above " + num(options.max_condition, 3) +
                  " (some base parameters are not seen apart: a richer motion is needed, pkm-identify excite)");
  e.base_ols = w.ols;
  e.base_wls = w.wls;
  e.base_std = w.std;
  e.base_covariance = w.covariance;
  e.information_sqrt = w.information_sqrt;
  e.sigma = w.sigma;
  e.weighted_variance = w.weighted_variance;

  Machine m = setup.model.machine;
  e.p_config = pack(e.layout, m, setup.friction);
  const Eigen::VectorXd scale = parameter_scale(e.layout, e.p_config);
  e.held = held_parameters(e.base, e.layout, scale);
  // The unconstrained solution: the free parameters from base_wls, the held at the config's.
  {
    std::vector<int> fr;
    for (int i = 0; i < e.layout.size(); ++i)
      if (!e.held[static_cast<std::size_t>(i)]) fr.push_back(i);
    Eigen::MatrixXd KF(b, static_cast<Eigen::Index>(fr.size()));
    for (std::size_t k = 0; k < fr.size(); ++k) KF.col(static_cast<Eigen::Index>(k)) = e.base.K.col(fr[k]);
    Eigen::VectorXd ph = e.p_config;
    for (const int i : fr) ph(i) = 0;
    const Eigen::VectorXd pf = KF.colPivHouseholderQr().solve(e.base_wls - e.base.K * ph);
    e.p_unconstrained = e.p_config;
    for (std::size_t k = 0; k < fr.size(); ++k) e.p_unconstrained(fr[k]) = pf(static_cast<Eigen::Index>(k));
    e.unconstrained_consistent = physically_consistent(e.layout, e.p_unconstrained, m.stroke_max, &e.unconstrained_why);
  }
  // The start: per body, the unconstrained values where that body alone is consistent, else
  // the config's (a start near the optimum; from the config's alone the data term's 1e8
  // of initial cost took Levenberg-Marquardt hundreds of iterations).
  Eigen::VectorXd start = e.p_config;
  {
    std::vector<std::pair<int, int>> blocks = {{0, kPlatformParams}};
    for (int s = 0; s < (e.layout.options().per_strut ? kNumStruts : 1); ++s) {
      blocks.push_back({e.layout.ring(s), kRingParams});
      blocks.push_back({e.layout.stator(s), kStatorParams});
      blocks.push_back({e.layout.slider(s), kSliderParams});
    }
    blocks.push_back({e.layout.coulomb(0), e.layout.size() - e.layout.coulomb(0)});
    for (const auto& [o, n] : blocks) {
      Eigen::VectorXd trial = start;
      trial.segment(o, n) = e.p_unconstrained.segment(o, n);
      if (physically_consistent(e.layout, trial, m.stroke_max)) start = trial;
    }
  }
  const ConsistentResult c =
      consistent_solution(e.layout, e.base, e.base_wls, e.information_sqrt, e.p_config, e.held, m, options, start);
  e.p = c.p;
  e.p_covariance = c.covariance;
  e.iterations = c.iterations;
  e.solver_report = c.report;
  if (!c.converged) e.notes.push_back("the consistent solution stopped before convergence: " + c.report);
  if (!e.unconstrained_consistent)
    e.notes.push_back("the unconstrained (WLS) parameters are not physically consistent (" + e.unconstrained_why +
                      "): the consistent solution differs from them");
  const Eigen::VectorXd rw = f - Y * e.base_wls, rc = f - Y * (e.base.K * e.p);
  StrutVec sw = StrutVec::Zero(), sc = StrutVec::Zero(), sf = StrutVec::Zero(), cnt = StrutVec::Zero();
  for (Eigen::Index i = 0; i < rw.size(); ++i) {
    const int j = drive[static_cast<std::size_t>(i)];
    sw(j) += rw(i) * rw(i);
    sc(j) += rc(i) * rc(i);
    sf(j) += f(i) * f(i);
    cnt(j) += 1;
  }
  e.rms_wls = (sw.array() / cnt.array()).sqrt();
  e.rms_consistent = (sc.array() / cnt.array()).sqrt();
  const StrutVec rms_force = (sf.array() / cnt.array()).sqrt();
  refuse_implausible_fit(rec.source, e, rms_force);
  return e;
}

std::vector<StrutVec> predict_forces(const PreparedData& data, const EstimationSetup& setup,
                                     const ParameterLayout& layout, const Eigen::VectorXd& p) {
  std::vector<StrutVec> out;
  out.reserve(data.samples.size());
  Regressor Y(6, layout.size());
  IkData<double> ik;
  for (const PreparedSample& s : data.samples) {
    inverse_kinematics(setup.model, s.pose, ik);
    if (!drive_regressor(setup.model, layout, ik, s.twist, s.acceleration, s.q_dot, setup.coulomb_velocity, Y)) {
      out.push_back(StrutVec::Constant(std::numeric_limits<double>::quiet_NaN()));
      continue;
    }
    for (int j = 0; j < kNumStruts; ++j) Y(j, layout.coulomb(j)) = s.coulomb(j);  // filtered as the force
    out.push_back(Y * p);
  }
  return out;
}

// --- synthetic recordings ------------------------------------------------------------------

Recording synthetic_recording(const Model& truth, const ParameterLayout& layout, const Eigen::VectorXd& p_true,
                              const SyntheticOptions& o) {
  if (!(o.duration > 0) || o.duration > 3600 || !(o.rate_hz >= 100) || o.rate_hz > 1e5 || o.sines < 1 || o.sines > 100)
    throw std::runtime_error("synthetic recording: duration, rate or sines out of range");
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  struct Sine {
    double a, w, phi;
  };
  std::array<std::vector<Sine>, 6> sines;
  for (int c = 0; c < 6; ++c) {
    std::vector<double> wt;
    double sum = 0;
    for (int k = 0; k < o.sines; ++k) {
      wt.push_back(0.2 + U(rng));
      sum += wt.back();
    }
    for (int k = 0; k < o.sines; ++k) {
      const double f = o.f_min + (o.f_max - o.f_min) * U(rng);
      const double phi = 2 * std::numbers::pi * U(rng);
      sines[static_cast<std::size_t>(c)].push_back(
          {o.amplitude(c) * o.active(c) * wt[static_cast<std::size_t>(k)] / sum, 2 * std::numbers::pi * f, phi});
    }
  }
  const Pose home = truth.machine.home_pose;
  auto motion = [&](double t, Pose& x, Vec6& xd, Vec6& xdd) {
    x = home;
    xd.setZero();
    xdd.setZero();
    for (int c = 0; c < 6; ++c)
      for (const Sine& s : sines[static_cast<std::size_t>(c)]) {
        const double ph = s.w * t + s.phi;
        x(c) += s.a * std::sin(ph);
        xd(c) += s.a * s.w * std::cos(ph);
        xdd(c) -= s.a * s.w * s.w * std::sin(ph);
      }
  };
  Regressor Y(6, layout.size());
  IkData<double> ik;
  // The drive forces at t: the pose's IK, twist omega = E(angles) angles', and its derivative
  // alpha = E' angles' + E angles''.
  auto state = [&](double t, StrutVec& q, StrutVec& force) {
    Pose x;
    Vec6 xd, xdd;
    motion(t, x, xd, xdd);
    const KinStatus st = inverse_kinematics_checked(truth, x, ik);
    if (st != KinStatus::ok)
      throw std::runtime_error(std::string("synthetic recording: the motion leaves the workspace at t = ") +
                               std::to_string(t) + " s (" + to_string(st) + ")");
    const AngleTrig<double> tr = angle_trig(x);
    const Mat3 E = euler_rate_matrix(tr);
    const double b = xd(4), g = xd(5);
    Mat3 Ed;
    Ed << -tr.sb * b * tr.cg - tr.cb * tr.sg * g, -tr.cg * g, 0, -tr.sb * b * tr.sg + tr.cb * tr.cg * g, -tr.sg * g, 0,
        -tr.cb * b, 0, 0;
    Twist tw;
    tw << xd.head<3>(), E * xd.tail<3>();
    Vec6 acc;
    acc << xdd.head<3>(), Ed * xd.tail<3>() + E * xdd.tail<3>();
    const StrutVec qd = actuator_jacobian(ik) * tw;
    if (!drive_regressor(truth, layout, ik, tw, acc, qd, o.coulomb_velocity, Y))
      throw std::runtime_error("synthetic recording: singular J_q at t = " + std::to_string(t) + " s");
    q = ik.q;
    force = Y * p_true;
  };
  const double T = 1.0 / o.rate_hz;
  const auto n = static_cast<std::size_t>(std::llround(o.duration * o.rate_hz));
  Recording rec;
  rec.source = "synthetic";
  rec.period = T;
  std::vector<StrutVec> qs(n), is(n);
  double peak = 0;
  const double kF = truth.machine.drives.force_constant;
  for (std::size_t k = 0; k < n; ++k) {
    StrutVec q, f, q2, f2;
    state(static_cast<double>(k) * T, q, f);
    state((static_cast<double>(k) + o.command_delay) * T, q2, f2);  // acts command_delay later
    qs[k] = q;
    is[k] = f2 / kF;
    peak = std::max(peak, is[k].cwiseAbs().maxCoeff());
  }
  std::normal_distribution<double> N(0.0, 1.0);
  const double res = truth.machine.drives.encoder_resolution;
  for (std::size_t k = 0; k < n; ++k) {
    StrutVec i = is[k], q = qs[k];
    if (o.current_noise > 0)
      for (int j = 0; j < kNumStruts; ++j) i(j) += o.current_noise * peak * N(rng);
    if (o.quantise)
      for (int j = 0; j < kNumStruts; ++j) q(j) = std::round(q(j) / res) * res;
    append_row(rec, static_cast<double>(k) * T, "moving", "decoupled", qs[k], q, i, 0x3f, 1000 + k);
  }
  return rec;
}

}  // namespace pkmd::ident
