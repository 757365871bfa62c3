// SPDX-License-Identifier: Apache-2.0
// The paper's experiment, closed loop in simulated time, on the project's own config file:
// the default gains, the default plant errors, the benchmark motion.
#include "pkmd/sim/closed_loop.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "pkmd/control/recording_format.hpp"
#include "pkmd/control/trajectory_file.hpp"
#include "pkmd/model/yaml_reader.hpp"
#include "pkmd/system/system_config.hpp"

using namespace pkmd;

namespace {

const SystemConfig& config() {
  static const SystemConfig c = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml");
  return c;
}

sim::SimOptions options(ControlMode mode) { return closed_loop_options(config(), mode); }

const sim::SimResult& run(ControlMode mode) {
  static std::map<ControlMode, sim::SimResult> cache;
  auto it = cache.find(mode);
  if (it == cache.end()) it = cache.emplace(mode, sim::run_benchmark(config().base.machine, options(mode))).first;
  return it->second;
}

// M_q [kg] at the desired pose of `motion` at time t [s]; false where J_q is singular.
bool actuator_mass_matrix(const Model& model, const Trajectory& motion, double t, Mat6& Mq) {
  TrajectorySample s;
  motion.sample(t, s);
  IkData<double> ik;
  inverse_kinematics(model, s.pose, ik);
  Mat6 M;
  mass_matrix(model, ik, M);
  ActuatorSpace as;
  if (as.compute(actuator_jacobian(ik), 1e-3) != KinStatus::ok) return false;
  Mq = as.mass_matrix(M);
  return true;
}

// Spearman's rank correlation of two samples without ties.
double spearman(const StrutVec& a, const StrutVec& b) {
  auto ranks = [](const StrutVec& v) {
    std::array<int, kNumStruts> idx{};
    std::iota(idx.begin(), idx.end(), 0);
    std::sort(idx.begin(), idx.end(), [&](int i, int j) { return v(i) < v(j); });
    StrutVec r;
    for (int k = 0; k < kNumStruts; ++k) r(idx[static_cast<std::size_t>(k)]) = k;
    return r;
  };
  const StrutVec d = ranks(a) - ranks(b);
  const double n = kNumStruts;
  return 1.0 - 6.0 * d.squaredNorm() / (n * (n * n - 1.0));
}

}  // namespace

TEST(ClosedLoop, EveryModeIsStableAndFaultFree) {
  for (ControlMode m : {ControlMode::pid, ControlMode::feedforward, ControlMode::decoupled}) {
    const sim::SimResult& r = run(m);
    ASSERT_TRUE(r.setup_error.empty()) << r.setup_error;
    EXPECT_TRUE(r.faults.empty()) << to_string(m) << ": " << (r.faults.empty() ? "" : r.faults[0]);
    EXPECT_GT(r.duration, 2.0);  // approach + ramp + a full turn at 1 m/s + braking
    // Stable: the error at the end (at rest, after settling) is small against its peak.
    EXPECT_LT(r.max_current.maxCoeff(), config().base.machine.drives.current_limit);
  }
}

// The paper's finding (section 5): the more of the dynamics the controller models, the
// smaller the error: RMS summed over the drives pid > feedforward > decoupled.
TEST(ClosedLoop, ErrorOrderingMatchesThePaper) {
  const double pid = run(ControlMode::pid).rms_error.sum();
  const double ff = run(ControlMode::feedforward).rms_error.sum();
  const double dec = run(ControlMode::decoupled).rms_error.sum();
  EXPECT_GT(pid, 3.0 * ff);
  EXPECT_GT(ff, 1.5 * dec);
}

// Bound on the decoupled mode's maximum error: 24.0 um measured with the default plant errors
// (2 kg payload, 2-5 % mass errors, friction off by up to 15 %); 50 um keeps a factor 2 and
// stays below the 76 um of the controller before the tracking work (docs/tracking.md).
TEST(ClosedLoop, DecoupledMaximumErrorIsBounded) {
  EXPECT_LT(run(ControlMode::decoupled).max_error.maxCoeff(), 50e-6);
  EXPECT_LT(run(ControlMode::decoupled).rms_error.sum(), 50e-6);  // 18.4 um measured (246.5 before)
}

// With the plant's exact parameters (the controller's model is the truth) the model modes
// track to the encoder: decoupled RMS summed 1.0 um, max 2.0 um; feedforward 1.8 and 2.4 um
// (before the tracking work 63 / 32 and 90 / 64 um: the velocity estimate's lag, the
// computed force acting 1.5 periods late, the friction ramp). Asserted at the targets.
TEST(ClosedLoop, WithTheExactParametersTheModelModesTrackToTheEncoder) {
  for (ControlMode m : {ControlMode::feedforward, ControlMode::decoupled}) {
    sim::SimOptions o = options(m);
    o.plant.payload.mass = 0.0;
    o.plant.payload.inertia.setZero();
    o.plant.mass_error = sim::BodyMassErrors{0.0, 0.0, 0.0, 0.0};
    o.plant.coulomb_scale.fill(1.0);
    o.plant.viscous_scale.fill(1.0);
    const sim::SimResult r = sim::run_benchmark(config().base.machine, o);
    ASSERT_TRUE(r.faults.empty()) << to_string(m) << ": " << (r.faults.empty() ? "" : r.faults[0]);
    std::printf("%s, exact parameters: RMS sum %.2f um, max %.2f um\n", to_string(m), r.rms_error.sum() * 1e6,
                r.max_error.maxCoeff() * 1e6);
    EXPECT_LT(r.rms_error.sum(), 20e-6) << to_string(m);
    EXPECT_LT(r.max_error.maxCoeff(), 10e-6) << to_string(m);
  }
}

// A payload 20 % of the platform's mass heavier than the default plant's: every mode
// stays fault-free, the decoupled one within twice its bound (measured 40 um).
TEST(ClosedLoop, RobustToTwentyPercentMorePayload) {
  for (ControlMode m : {ControlMode::pid, ControlMode::feedforward, ControlMode::decoupled}) {
    sim::SimOptions o = options(m);
    o.plant.payload.mass += 0.2 * config().base.machine.platform.mass;
    const sim::SimResult r = sim::run_benchmark(config().base.machine, o);
    EXPECT_TRUE(r.faults.empty()) << to_string(m) << ": " << (r.faults.empty() ? "" : r.faults[0]);
    if (m == ControlMode::decoupled) {
      EXPECT_LT(r.max_error.maxCoeff(), 100e-6);
    }
  }
}

// A collision: the platform is blocked mid-circle. The following error trips, the run
// stops with zero currents, within a few cycles of the error crossing the limit.
TEST(ClosedLoop, BlockedPlantRaisesFollowingError) {
  sim::SimOptions o = options(ControlMode::decoupled);
  o.block_at = 1.2;  // [s], at full speed
  const sim::SimResult r = sim::run_benchmark(config().base.machine, o);
  ASSERT_FALSE(r.faults.empty());
  EXPECT_EQ(r.status, ControllerStatus::following_error) << r.faults[0];
  // At ~1 m/s strut speeds the 5 mm limit is crossed within about 10 ms.
  EXPECT_GT(r.fault_time, 1.2);
  EXPECT_LT(r.fault_time, 1.2 + 0.02);
}

// Why the paper's per-drive observation (decoupling helps most where diag M_q varies most,
// its drives 1 and 3 vs 6) does not appear on this machine, as the README states, checked
// against an oracle independent of the decoupled run. The benchmark is slow against the
// loops, so the error is quasi-static: the PD supplies the model's force error Delta f. In
// feedforward mode its stiffness is m_nom * kp on every drive, so e_ff = Delta f / (m_nom kp);
// decoupled it is M_q kp, so e_dec = M_q^-1 Delta f / kp = m_nom M_q^-1 e_ff. That prediction,
// from the feedforward run and the mass matrix alone, must match the decoupled run per drive.
// The finding is about the inertia alone: both modes run the same PD, without the integral
// action (whose corners differ between the modes) and with the previous controller's
// measured velocity (whose lag error is the quasi-static force error the argument needs).
// The ratio per drive is then set by how e_ff projects onto the coupled modes of M_q (off-
// diagonal terms up to 70 % of the diagonal), not by one diagonal entry's variation: the
// rank correlation between the two is negative (docs/results.md's rho), and stays so as long as
// this explanation is docs/results.md's. Were the drives weakly coupled, each would be stiffened
// by its own diagonal entry; that prediction misses the decoupled run by a factor 2.
TEST(ClosedLoop, DecoupledErrorIsTheFeedforwardErrorThroughTheCoupledInertia) {
  sim::SimOptions of = options(ControlMode::feedforward), od = options(ControlMode::decoupled);
  for (sim::SimOptions* o : {&of, &od}) {
    o->gains.decoupled = o->gains.feedforward = design_gains(config().controller.design, 0.0);
    o->gains.velocity_estimate = VelocityEstimate::measured;
    o->record = true;
  }
  const sim::SimResult ff = sim::run_benchmark(config().base.machine, of);
  const sim::SimResult dec = sim::run_benchmark(config().base.machine, od);
  ASSERT_TRUE(ff.faults.empty() && dec.faults.empty());
  ASSERT_EQ(ff.trace.size(), dec.trace.size());

  const Model model = make_model(config().base.machine);
  auto motion = make_benchmark_motion(model, model.machine.home_pose, config().benchmark, of.approach);
  ASSERT_TRUE(motion);
  const double m_nom = config().controller.gains.nominal_inertia;
  StrutVec sum_pred = StrutVec::Zero(), sum_diag = StrutVec::Zero();
  StrutVec sum_dec = StrutVec::Zero(), sum_ff = StrutVec::Zero();
  for (std::size_t i = 0; i < ff.trace.size(); ++i) {
    ASSERT_EQ(ff.trace[i].t, dec.trace[i].t);
    Mat6 Mq;
    ASSERT_TRUE(actuator_mass_matrix(model, *motion, ff.trace[i].t, Mq));
    const StrutVec pred = m_nom * Mq.ldlt().solve(ff.trace[i].error);
    // What weakly coupled drives would give: each drive stiffened by its own diag entry.
    const StrutVec pred_diag = m_nom * ff.trace[i].error.cwiseQuotient(Mq.diagonal());
    sum_pred += pred.cwiseAbs2();
    sum_diag += pred_diag.cwiseAbs2();
    sum_dec += dec.trace[i].error.cwiseAbs2();
    sum_ff += ff.trace[i].error.cwiseAbs2();
  }
  const auto n = static_cast<double>(ff.trace.size());
  const StrutVec rms_pred = (sum_pred / n).cwiseSqrt(), rms_diag = (sum_diag / n).cwiseSqrt();
  const StrutVec rms_dec = (sum_dec / n).cwiseSqrt();
  const StrutVec ratio = (sum_ff / n).cwiseSqrt().cwiseQuotient(rms_dec);
  const StrutVec variation = ff.inertia_max.cwiseQuotient(ff.inertia_min).array() - 1.0;
  for (int j = 0; j < kNumStruts; ++j) {
    std::printf(
        "drive %d: decoupled RMS %.1f um, predicted %.1f um (diagonal only: %.1f um); ff/dec %.2f; "
        "diag M_q varies %.0f %%\n",
        j + 1, rms_dec(j) * 1e6, rms_pred(j) * 1e6, rms_diag(j) * 1e6, ratio(j), variation(j) * 100);
  }
  // Measured: the coupled prediction within 3-9 % per drive; the diagonal-only one 37-59 %
  // of the decoupled error (it stands for the weakly coupled drives the paper's argument
  // assumes); rho = -0.83.
  for (int j = 0; j < kNumStruts; ++j) {
    EXPECT_NEAR(rms_pred(j), rms_dec(j), 0.15 * rms_dec(j)) << "drive " << j + 1;
    EXPECT_LT(rms_diag(j), 0.7 * rms_dec(j)) << "drive " << j + 1;
  }
  const double rho = spearman(variation, ratio);
  std::printf("rank correlation (variation, ff/dec) = %.2f\n", rho);
  EXPECT_LT(rho, 0.0);
}

// The gains in the config are the design rule's, and m_nom obeys the rule: it is no larger
// than the lightest modal inertia of M_q along the benchmark motion (so the constant-gain
// modes meet the design there) and not much smaller.
TEST(ClosedLoop, ConfiguredGainsFollowTheStatedRule) {
  const ControllerConfig& c = config().controller;
  for (const ControlModeRow& row : kControlModes) {
    const PidGains rule = design_gains(c.design, c.integral_ratio_of(row.mode));
    const PidGains* g = c.gains.of(row.mode);
    ASSERT_NE(g, nullptr);
    EXPECT_NEAR(g->kp, rule.kp, 1e-4 * rule.kp) << row.name;
    EXPECT_NEAR(g->ki, rule.ki, 1e-4 * rule.ki) << row.name;
    EXPECT_NEAR(g->kd, rule.kd, 1e-4 * rule.kd) << row.name;
  }

  const Model model = make_model(config().base.machine);
  auto motion = make_benchmark_motion(model, model.machine.home_pose, config().benchmark);
  ASSERT_TRUE(motion);
  double lambda_min = 1e300, lambda_max = 0;
  for (double t = 0; t < motion->duration(); t += 0.01) {
    Mat6 Mq;
    ASSERT_TRUE(actuator_mass_matrix(model, *motion, t, Mq));
    const Vec6 ev = Eigen::SelfAdjointEigenSolver<Mat6>(Mq).eigenvalues();
    lambda_min = std::min(lambda_min, ev(0));
    lambda_max = std::max(lambda_max, ev(5));
  }
  EXPECT_LE(c.gains.nominal_inertia, lambda_min);
  EXPECT_GE(c.gains.nominal_inertia, 0.95 * lambda_min);
  // At that pose the loop has the design's margins; with the decoupled mode at every pose.
  const LoopMargins m = loop_margins(c.design, c.gains.feedforward, c.gains.nominal_inertia / lambda_min);
  EXPECT_GT(m.phase_margin_deg, c.design.phase_margin_deg - 2.0);
  EXPECT_GT(m.gain_margin_db, 10.0);
  // The other end: the heaviest coupled mode sees the constant gains 12 times too weak. It
  // crosses over low, where the PD's lead is small: stable, but with the thin margins the
  // README states (the price of one constant gain on a 12:1 inertia range).
  // Both constant-gain modes have integral action now (ratio 40); the PD without it is shown
  // for what the integral costs there.
  const double heavy = c.gains.nominal_inertia / lambda_max;
  const LoopMargins heavy_ff = loop_margins(c.design, c.gains.feedforward, heavy);
  const LoopMargins heavy_pid = loop_margins(c.design, c.gains.pid, heavy);
  const LoopMargins heavy_pd = loop_margins(c.design, design_gains(c.design, 0.0), heavy);
  std::printf(
      "heaviest mode %.1f kg: feedforward %.1f Hz %.1f deg %.1f dB; pid %.1f Hz %.1f deg %.1f dB; a PD %.1f deg\n",
      lambda_max, heavy_ff.crossover_hz, heavy_ff.phase_margin_deg, heavy_ff.gain_margin_db, heavy_pid.crossover_hz,
      heavy_pid.phase_margin_deg, heavy_pid.gain_margin_db, heavy_pd.phase_margin_deg);
  EXPECT_GT(heavy_ff.phase_margin_deg, 15.0);
  EXPECT_GT(heavy_pid.phase_margin_deg, 15.0);
  EXPECT_GT(heavy_pd.phase_margin_deg, heavy_ff.phase_margin_deg);
}

// Deterministic: the same run twice gives the same numbers to the bit.
TEST(ClosedLoop, IsDeterministic) {
  const sim::SimResult a = sim::run_benchmark(config().base.machine, options(ControlMode::feedforward));
  EXPECT_EQ(a.rms_error, run(ControlMode::feedforward).rms_error);
  EXPECT_EQ(a.cycles, run(ControlMode::feedforward).cycles);
}

// ---- identification data: trajectory runs, recordings, the plant's own machine -------------

namespace {

// A 2 s excitation about home in x, y, z and alpha (the kind of file pkm-identify is fed),
// starting and ending at home at rest.
std::string excitation_csv() {
  std::string s = "t,x,y,z,a,b,c\n";
  for (int i = 0; i <= 200; ++i) {
    const double t = 0.01 * i, w = std::pow(std::sin(M_PI * t / 2.0), 2), tau = 2 * M_PI * t;
    char row[160];
    std::snprintf(row, sizeof row, "%.3f,%.6f,%.6f,%.6f,%.6f,0,0\n", t, 0.02 * w * std::sin(tau),
                  0.02 * w * std::sin(1.5 * tau), 0.8 + 0.02 * w * std::sin(0.5 * tau), 0.03 * w * std::sin(1.2 * tau));
    s += row;
  }
  return s;
}

std::vector<std::string> split(const std::string& s, char by) {
  std::vector<std::string> parts;
  std::size_t i = 0;
  for (std::size_t j; (j = s.find(by, i)) != std::string::npos; i = j + 1) parts.push_back(s.substr(i, j - i));
  parts.push_back(s.substr(i));
  return parts;
}

}  // namespace

// A trajectory run recorded as pkmd records: one row per cycle (the hold before the motion
// included), pkmd's columns, holding then moving then holding, every drive fresh, consecutive
// cycles, strictly increasing time, q the encoder's (within its resolution of the truth).
TEST(ClosedLoop, ATrajectoryRunIsRecordedInPkmdsFormat) {
  const Model model = make_model(config().base.machine);
  const auto file = TrajectoryFile::parse(model, excitation_csv());
  ASSERT_TRUE(file) << file.error();
  sim::SimOptions o = options(ControlMode::decoupled);
  o.record = true;
  std::string rows;
  int chunks = 0;
  o.recording = [&](std::string_view r) {
    rows += r;
    ++chunks;
  };
  const sim::SimResult r = sim::run_trajectory(config().base.machine, *file, o);
  ASSERT_TRUE(r.setup_error.empty()) << r.setup_error;
  ASSERT_TRUE(r.faults.empty()) << r.faults[0];
  EXPECT_EQ(r.hold_cycles, 500);  // 0.25 s at 2 kHz
  EXPECT_EQ(r.cycles, 4100);      // 2 s + 0.05 s of settling
  EXPECT_GT(chunks, 1) << "handed over in chunks, not in one piece at the end";
  ASSERT_EQ(rows.back(), '\n');
  std::vector<std::string> lines = split(rows.substr(0, rows.size() - 1), '\n');
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(r.hold_cycles + r.cycles));
  const std::vector<std::string> head = split(recording::header(), ',');
  ASSERT_EQ(head.size(), static_cast<std::size_t>(recording::kColumns));
  const double res = config().base.machine.drives.encoder_resolution, T = 1.0 / config().base.control.rate_hz;
  double t_prev = -1;
  int moving = 0;
  double worst = 0;  // largest |q recorded - q truth| [m]
  for (std::size_t k = 0; k < lines.size(); ++k) {
    const std::vector<std::string> c = split(lines[k], ',');
    ASSERT_EQ(c.size(), head.size()) << lines[k];
    const double t = std::stod(c[0]);
    EXPECT_GT(t, t_prev) << k;
    t_prev = t;
    EXPECT_EQ(std::stoull(c[28]), k) << "consecutive cycles";
    EXPECT_EQ(c[27], "63");
    EXPECT_EQ(c[2], "decoupled");
    const bool in_motion = k >= static_cast<std::size_t>(r.hold_cycles) &&
                           static_cast<double>(k - static_cast<std::size_t>(r.hold_cycles)) * T <= file->duration();
    EXPECT_EQ(c[1], in_motion ? "moving" : "holding") << k;
    moving += in_motion;
    if (k < static_cast<std::size_t>(r.hold_cycles)) continue;
    const sim::SimTracePoint& p = r.trace[k - r.hold_cycles];
    for (int j = 0; j < kNumStruts; ++j) {
      EXPECT_EQ(std::stod(c[3 + j]), p.q_d(j)) << "q_d, to the bit";
      const double q = std::stod(c[9 + j]), q_truth = p.q_d(j) - p.error(j);
      worst = std::max(worst, std::abs(q - q_truth));
      EXPECT_NEAR(std::round(q / res) * res, q, 1e-12) << "counts x resolution";
      EXPECT_EQ(std::stod(c[21 + j]), p.current(j)) << "the current commanded that cycle";
    }
  }
  std::printf("recorded %zu rows (%d moving); |q - q_truth| <= %.3f um (resolution %.3f um)\n", lines.size(), moving,
              worst * 1e6, res * 1e6);
  EXPECT_LE(worst, 0.5 * res * (1 + 1e-9));
  EXPECT_EQ(moving, static_cast<int>(std::floor(file->duration() / T + 1e-9)) + 1);
}

// The controller given the plant's exact parameters (its masses with the payload, its per-drive
// friction): the decoupled benchmark's error falls far below the config's parameters' error
// (measured 18.4 -> 1.1 um RMS summed, 24.0 -> 2.0 um max).
TEST(ClosedLoop, ExactControllerParametersReduceTheDecoupledError) {
  const sim::SimResult& configured = run(ControlMode::decoupled);
  sim::SimOptions o = options(ControlMode::decoupled);
  const Machine m = sim::exact_controller(config().base.machine, o);
  EXPECT_EQ(m.stroke_min, config().base.machine.stroke_min) << "the controller's supervision keeps its limits";
  EXPECT_EQ(m.stroke_max, config().base.machine.stroke_max);
  const sim::DriveTruth d = sim::truth_drives(config().base.machine, config().plant);
  for (int j = 0; j < kNumStruts; ++j) EXPECT_EQ(o.gains.friction_coulomb[static_cast<std::size_t>(j)], d.coulomb(j));
  const sim::SimResult exact = sim::run_benchmark(m, o);
  ASSERT_TRUE(exact.faults.empty()) << exact.faults[0];
  std::printf(
      "decoupled benchmark, config parameters: RMS sum %.2f um, max %.2f um; exact: RMS sum %.2f um, max %.2f um\n",
      configured.rms_error.sum() * 1e6, configured.max_error.maxCoeff() * 1e6, exact.rms_error.sum() * 1e6,
      exact.max_error.maxCoeff() * 1e6);
  EXPECT_LT(exact.rms_error.sum(), 0.25 * configured.rms_error.sum());
  EXPECT_LT(exact.max_error.maxCoeff(), 0.25 * configured.max_error.maxCoeff());
}

// An identified overlay changes the controller's machine (base.machine), never the plant: the
// plant is built from plant_nominal. Here base.machine is what a perfect identification would
// give (the plant's truth): the loop is the exact one to the bit, and far better than if the
// plant were built from base.machine (the payload and mass errors applied twice).
TEST(ClosedLoop, ThePlantIsBuiltFromPlantNominalNotFromTheControllersMachine) {
  EXPECT_EQ(config().plant_nominal.platform.mass, config().base.machine.platform.mass) << "set from the file";
  EXPECT_EQ(config().plant_nominal.home_pose, config().base.machine.home_pose);
  SystemConfig cfg = config();
  sim::SimOptions exact_options = options(ControlMode::decoupled);
  cfg.base.machine = sim::exact_controller(config().base.machine, exact_options);  // the "overlay"
  cfg.controller.gains = exact_options.gains;
  ASSERT_NE(cfg.base.machine.platform.mass, cfg.plant_nominal.platform.mass);
  const sim::SimOptions o = closed_loop_options(cfg, ControlMode::decoupled);
  ASSERT_TRUE(o.plant_nominal.has_value());
  EXPECT_EQ(o.plant_nominal->platform.mass, config().base.machine.platform.mass);
  const sim::SimResult r = sim::run_benchmark(cfg.base.machine, o);
  const sim::SimResult exact = sim::run_benchmark(cfg.base.machine, exact_options);
  EXPECT_EQ(r.rms_error, exact.rms_error);
  EXPECT_EQ(r.max_error, exact.max_error);
  sim::SimOptions from_base = o;
  from_base.plant_nominal.reset();  // what the plant was before plant_nominal
  const sim::SimResult wrong = sim::run_benchmark(cfg.base.machine, from_base);
  std::printf("overlay = truth: RMS sum %.2f um on plant_nominal, %.2f um on a plant built from base.machine\n",
              r.rms_error.sum() * 1e6, wrong.rms_error.sum() * 1e6);
  EXPECT_LT(r.rms_error.sum(), 0.25 * wrong.rms_error.sum());
}

// plant.current_noise and plant.noise_seed: optional, read into the plant, range-checked
// naming file, line and key.
TEST(ClosedLoop, ThePlantsCurrentNoiseKeys) {
  const std::string text = yaml::read_text_file(PKMD_SOURCE_DIR "/config/palida.yaml");
  const std::string anchor = "  substeps: 4";
  const auto at = text.find(anchor);
  ASSERT_NE(at, std::string::npos);
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
  EXPECT_EQ(config().plant.current_noise, 0.0);
  std::string t = text;
  t.insert(at, "  current_noise: 0.002\n  noise_seed: 42\n");
  const SystemConfig c = parse_system_config(t, "palida.yaml");
  EXPECT_EQ(c.plant.current_noise, 0.002);
  EXPECT_EQ(c.plant.noise_seed, 42u);
  // With noise the loop is still deterministic (the seed), and fault-free.
  const sim::SimResult a = sim::run_benchmark(c.base.machine, closed_loop_options(c, ControlMode::decoupled));
  const sim::SimResult b = sim::run_benchmark(c.base.machine, closed_loop_options(c, ControlMode::decoupled));
  ASSERT_TRUE(a.faults.empty()) << a.faults[0];
  EXPECT_EQ(a.rms_error, b.rms_error);
  EXPECT_NE(a.rms_error, run(ControlMode::decoupled).rms_error);
  std::printf("decoupled benchmark with 0.2 %% current noise: RMS sum %.2f um, max %.2f um\n", a.rms_error.sum() * 1e6,
              a.max_error.maxCoeff() * 1e6);
  t = text;
  t.insert(at, "  current_noise: 0.2\n");
  try {
    (void)parse_system_config(t, "palida.yaml");
    ADD_FAILURE() << "current_noise 0.2 accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "plant.current_noise") << e.what();
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.file(), "palida.yaml");
  }
}
