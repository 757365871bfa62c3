// SPDX-License-Identifier: Apache-2.0
// The whole identification in simulated time, as a user runs it on the machine: the excitation
// designed for the config's machine, played in closed loop against the plant (whose truth
// differs from the config as it does by default: payload, mass errors, friction per drive) with
// current noise on, recorded in pkmd's format, estimated, written as identified.yaml, read back by
// the config loader, and then the benchmark with the config's, the identified and the plant's
// exact parameters in the same test. The oracle is the plant's truth (sim::truth_machine,
// truth_drives), never the estimate's own output.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>

#include "pkmd/control/recording_format.hpp"
#include "pkmd/control/trajectory_file.hpp"
#include "pkmd/identification/estimation.hpp"
#include "pkmd/identification/excitation.hpp"
#include "pkmd/identification/identified_yaml.hpp"
#include "pkmd/identification/recording.hpp"
#include "pkmd/sim/closed_loop.hpp"
#include "pkmd/system/system_config.hpp"
#include "temp_dir.hpp"

namespace pkmd::ident {
namespace {

// 0.1 % of the peak current (25 mA rms at 25 A), white per period: about the noise of a
// 12-bit current measurement. At 0.2 % the noise alone costs the decoupled benchmark 17.7 um
// RMS summed (exact parameters), and the tracking criterion "at most half of the config's"
// could not be met by any parameters (docs/identification.md).
constexpr double kCurrentNoise = 0.001;

const std::string kConfig = PKMD_SOURCE_DIR "/config/palida.yaml";

struct Loop {
  SystemConfig cfg = load_system_config(kConfig);
  test::TempDir dir{"identification-loop-test"};
  ParameterLayout layout;
  EstimationSetup setup;
  Estimate estimate;
  std::string overlay;

  sim::SimOptions options(const SystemConfig& c) const {
    sim::SimOptions o = closed_loop_options(c, ControlMode::decoupled);
    o.plant.current_noise = kCurrentNoise;
    return o;
  }

  // Records `motion` (from home) in closed loop into `path`.
  void record(const Machine& controller, const Trajectory* motion, const std::string& path) {
    std::ofstream f(path);
    f << pkmd::recording::header() << "\n";
    sim::SimOptions o = options(cfg);
    o.recording = [&](std::string_view rows) { f << rows; };
    const sim::SimResult r = motion ? sim::run_trajectory(controller, *motion, o) : sim::run_benchmark(controller, o);
    ASSERT_TRUE(r.setup_error.empty()) << r.setup_error;
    ASSERT_TRUE(r.faults.empty()) << r.faults[0];
  }

  Loop() {
    const Model model = make_model(cfg.base.machine);
    // The search shortened for the test (the tool's: 24 starts, 2000 steps); 40 s.
    ExcitationOptions eo;
    eo.duration = 40.0;
    eo.starts = 8;
    eo.restarts = 2;
    eo.iterations = 300;
    eo.coulomb_velocity = cfg.controller.gains.friction_velocity;
    auto designed = design_excitation(model, layout, eo);
    if (!designed) throw std::runtime_error(designed.error());
    // Played as pkmd plays it: the file, parsed.
    auto file = TrajectoryFile::parse(model, designed->csv, FileLimits{}, "excitation.csv");
    if (!file) throw std::runtime_error(file.error());
    const std::string rec = dir.file("excitation-recording.csv");
    record(cfg.base.machine, &*file, rec);

    setup = estimation_setup(cfg.base.machine, cfg.controller.gains, cfg.base.control.rate_hz,
                             cfg.controller.design.delay_periods, kConfig);
    RecordingOptions ro;
    ro.period = 1.0 / setup.rate_hz;
    estimate = ident::estimate(read_recording(rec, ro), setup);
    overlay = dir.file("identified.yaml");
    write_new_file(overlay, overlay_yaml(make_overlay(estimate, rec, kConfig)));
  }
};

const Loop& loop() {
  static const Loop l;
  return l;
}

// The plant's truth as parameters (bodies with the payload merged, friction per drive).
Eigen::VectorXd true_parameters(const Loop& l) {
  const Machine truth = sim::truth_machine(l.cfg.plant_nominal, l.cfg.plant);
  const sim::DriveTruth d = sim::truth_drives(l.cfg.plant_nominal, l.cfg.plant);
  DriveFriction f;
  f.coulomb = d.coulomb;
  f.viscous = d.viscous;
  return pack(l.estimate.layout, truth, f);
}

TEST(IdentificationLoop, EveryBaseParameterIsWithinThreeStdOfThePlantsTruth) {
  const Loop& l = loop();
  const Eigen::VectorXd truth = l.estimate.base.K * true_parameters(l);
  int precise = 0;
  for (int i = 0; i < l.estimate.base.rank; ++i) {
    const std::string& name = l.estimate.base.names[static_cast<std::size_t>(i)];
    const double est = l.estimate.base_wls(i), sd = l.estimate.base_std(i), err = est - truth(i);
    EXPECT_LE(std::abs(err), 3 * sd) << name << ": " << est << " against the truth " << truth(i) << ", std " << sd;
    if (sd < 0.01 * std::abs(est)) {  // relative std below 1 %: within 2 % of the truth
      ++precise;
      EXPECT_LE(std::abs(err), 0.02 * std::abs(truth(i))) << name << ": " << est << " against " << truth(i);
    }
  }
  EXPECT_GE(precise, 12) << "the friction (12) at least is determined to 1 %";
  ::testing::Test::RecordProperty("base_parameters_below_1pct_std", precise);
}

TEST(IdentificationLoop, TheOverlayLoadsAndTheDecoupledBenchmarkTracksAsWithTheExactParameters) {
  const Loop& l = loop();
  const SystemConfig identified = load_system_config(kConfig, l.overlay);
  const sim::SimResult config_run = sim::run_benchmark(l.cfg.base.machine, l.options(l.cfg));
  const sim::SimResult identified_run = sim::run_benchmark(identified.base.machine, l.options(identified));
  sim::SimOptions exact_options = l.options(l.cfg);
  const Machine exact = sim::exact_controller(l.cfg.base.machine, exact_options);
  const sim::SimResult exact_run = sim::run_benchmark(exact, exact_options);
  for (const sim::SimResult* r : {&config_run, &identified_run, &exact_run}) ASSERT_TRUE(r->faults.empty());
  const double rms_c = config_run.rms_error.sum(), rms_i = identified_run.rms_error.sum(),
               rms_e = exact_run.rms_error.sum();
  const double max_c = config_run.max_error.maxCoeff(), max_i = identified_run.max_error.maxCoeff(),
               max_e = exact_run.max_error.maxCoeff();
  // At most half of the config's, within 20 % of the exact parameters' (RMS summed and max).
  EXPECT_LE(rms_i, 0.5 * rms_c) << rms_i * 1e6 << " um against the config's " << rms_c * 1e6;
  EXPECT_LE(max_i, 0.5 * max_c) << max_i * 1e6 << " um against the config's " << max_c * 1e6;
  EXPECT_LE(rms_i, 1.2 * rms_e) << rms_i * 1e6 << " um against the exact " << rms_e * 1e6;
  EXPECT_LE(max_i, 1.2 * max_e) << max_i * 1e6 << " um against the exact " << max_e * 1e6;
  ::testing::Test::RecordProperty(
      "rms_um_config_identified_exact",
      std::to_string(rms_c * 1e6) + " " + std::to_string(rms_i * 1e6) + " " + std::to_string(rms_e * 1e6));
}

TEST(IdentificationLoop, TheForcesOfTheBenchmarkArePredictedToThreePercentOfTheirPeak) {
  Loop& l = const_cast<Loop&>(loop());
  const std::string rec = l.dir.file("benchmark-recording.csv");
  l.record(l.cfg.base.machine, nullptr, rec);  // the benchmark: a motion the estimate never saw
  RecordingOptions ro;
  ro.period = 1.0 / l.setup.rate_hz;
  const PreparedData data = prepare(read_recording(rec, ro), l.setup, EstimateOptions{}, PrepareFor::validation);
  const ParameterLayout layout;
  const SystemConfig identified = load_system_config(kConfig, l.overlay);
  const DriveFriction fi = friction_estimate_of(identified.controller.gains);
  const auto predicted_config =
      predict_forces(data, l.setup, layout, pack(layout, l.cfg.base.machine, l.setup.friction));
  const auto predicted = predict_forces(data, l.setup, layout, pack(layout, identified.base.machine, fi));
  for (int j = 0; j < kNumStruts; ++j) {
    double peak = 0, ss = 0, ss_config = 0;
    int n = 0;
    for (std::size_t k = 0; k < data.samples.size(); ++k) {
      if (!((data.samples[k].use >> j) & 1)) continue;
      const double f = data.samples[k].force(j);
      peak = std::max(peak, std::abs(f));
      ss += std::pow(f - predicted[k](j), 2);
      ss_config += std::pow(f - predicted_config[k](j), 2);
      ++n;
    }
    ASSERT_GT(n, 100);
    const double rms = std::sqrt(ss / n), rms_config = std::sqrt(ss_config / n);
    EXPECT_LE(rms, 0.03 * peak) << "drive " << j + 1 << ": " << rms << " N of a " << peak << " N peak";
    EXPECT_LT(rms, 0.5 * rms_config) << "drive " << j + 1 << ": " << rms << " N, the config's " << rms_config;
  }
}

}  // namespace
}  // namespace pkmd::ident
