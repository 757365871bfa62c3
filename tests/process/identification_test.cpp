// SPDX-License-Identifier: Apache-2.0
// Identification through pkmd end to end, as scripts/identify and a user on the machine run it:
// pkm-identify excite, the excitation played by `pkmctl run --file` while `pkmctl record` writes
// it, pkm-identify estimate, the overlay replaced and `pkmctl reload`, and the decoupled
// benchmark before and after, each recorded. The loopback plant differs from the config as it
// does by default (payload, mass errors, friction per drive) and carries current noise (0.1 % of
// the peak current). The oracle is the plant: tracking against it, in pkmd's own recordings.
#include <cmath>
#include <fstream>
#include <sstream>

#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

// RMS summed over the drives and the largest |e| while moving [m], from a recording's e columns.
struct Tracking {
  double rms_sum = 0, max = 0;
  int rows = 0;
};
Tracking tracking_of(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  std::getline(f, line);  // header: t_s,state,mode,qd1_m..6,q1_m..6,e1_m..6,...
  std::array<double, 6> ss{};
  Tracking t;
  while (std::getline(f, line)) {
    std::vector<std::string> cells;
    std::stringstream in(line);
    for (std::string c; std::getline(in, c, ',');) cells.push_back(c);
    if (cells.size() < 21 || cells[1] != "moving") continue;
    for (int j = 0; j < 6; ++j) {
      const double e = std::stod(cells[15 + static_cast<std::size_t>(j)]);
      ss[static_cast<std::size_t>(j)] += e * e;
      t.max = std::max(t.max, std::abs(e));
    }
    ++t.rows;
  }
  for (double s : ss) t.rms_sum += t.rows ? std::sqrt(s / t.rows) : 0.0;
  return t;
}

class PkmdIdentification : public PkmdTest {
 protected:
  std::string adjust_config(std::string text) const override {
    return replace_once(text, "  substeps: 4 ", "  current_noise: 0.001\n  substeps: 4 ");
  }
  std::vector<std::string> extra_args() const override { return {"--overlay", overlay_}; }
  void SetUp() override {
    overlay_ = dir_.file("identified.yaml");
    // Nothing identified yet: the config's own friction estimate restated (an overlay must set
    // something; one that sets nothing is refused).
    write_file(overlay_, "controller:\n  friction_estimate:\n    coulomb: 15.0\n    viscous: 40.0\n");
    PkmdTest::SetUp();
  }
  CtlResult identify(const std::string& args, int timeout_s = 120) {
    return run_bounded(PKM_IDENTIFY_BIN, args, timeout_s, dir_.file("pkm-identify.err"));
  }
  // The decoupled benchmark from home at rest, recorded to `name`.
  Tracking benchmark(const std::string& name) {
    EXPECT_EQ(ctl("home --wait", 60).exit_code, 0);
    EXPECT_EQ(ctl("settle --within 2 --max-wait 20", 30).exit_code, 0);
    const std::string rec = dir_.file(name);
    EXPECT_EQ(ctl("record start " + shell_quote(rec)).exit_code, 0);
    const CtlResult run = ctl("run benchmark --wait", 60);
    EXPECT_EQ(run.exit_code, 0) << run.describe() << "\n" << log_excerpt();
    EXPECT_EQ(ctl("record stop").exit_code, 0);
    return tracking_of(rec);
  }
  std::string overlay_;
};

TEST_F(PkmdIdentification, ExciteRecordEstimateReloadHalvesTheDecoupledBenchmarksError) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const Tracking before = benchmark("before.csv");
  ASSERT_GT(before.rows, 1000);

  const std::string exc = dir_.file("excitation.csv"), rec = dir_.file("excitation-recording.csv");
  const CtlResult ex = identify("excite --config " + shell_quote(config_) + " --duration 20 --out " + shell_quote(exc));
  ASSERT_EQ(ex.exit_code, 0) << ex.describe();
  ASSERT_EQ(ctl("home --wait", 60).exit_code, 0);
  ASSERT_EQ(ctl("settle --within 2 --max-wait 20", 30).exit_code, 0);
  ASSERT_EQ(ctl("record start " + shell_quote(rec)).exit_code, 0);
  const CtlResult played = ctl("run --file " + shell_quote(exc) + " --wait", 120);
  ASSERT_EQ(played.exit_code, 0) << played.describe() << "\n" << log_excerpt();
  ASSERT_EQ(ctl("record stop").exit_code, 0);

  const std::string fresh = dir_.file("identified.new.yaml");
  const CtlResult est = identify("estimate --json --config " + shell_quote(config_) + " --record " + shell_quote(rec) +
                                 " --out " + shell_quote(fresh));
  ASSERT_EQ(est.exit_code, 0) << est.describe();
  const json j = est.out_json();
  EXPECT_LT(j.value("condition_number", 1e9), 200.0) << est.out;
  // The platform with the payload (14.24 kg) and the sliders' mass error, lumped with it at the
  // config's slider mass: 14.24 + 6 (2.625 - 2.5) = 14.99 kg.
  EXPECT_NEAR(j["bodies"]["platform"].value("mass", 0.0), 14.99, 0.01 * 14.99) << est.out;

  ASSERT_EQ(std::rename(fresh.c_str(), overlay_.c_str()), 0);
  const CtlResult reload = ctl("reload", 15);
  ASSERT_EQ(reload.exit_code, 0) << reload.describe();
  EXPECT_NE(reload.out.find("body parameters"), std::string::npos) << reload.describe();
  // The first benchmark after the reload starts from the standing error the old parameters'
  // cleared integral leaves (9.4-11.5 um largest error in four runs; the loop's hold times
  // between requests follow the wall clock, so it varies); the second is the machine on its
  // new parameters, as every later motion (7-9 um), and is judged.
  const Tracking first = benchmark("after-first.csv");
  const Tracking after = benchmark("after.csv");

  EXPECT_LE(after.rms_sum, 0.5 * before.rms_sum)
      << "RMS summed " << after.rms_sum * 1e6 << " um, the config's " << before.rms_sum * 1e6;
  EXPECT_LE(after.max, 0.5 * before.max) << "max " << after.max * 1e6 << " um, the config's " << before.max * 1e6;
  EXPECT_LE(first.rms_sum, 0.5 * before.rms_sum) << "first after the reload: RMS summed " << first.rms_sum * 1e6;
  ::testing::Test::RecordProperty("decoupled_um_before_first_after",
                                  std::to_string(before.rms_sum * 1e6) + "/" + std::to_string(before.max * 1e6) + " " +
                                      std::to_string(first.rms_sum * 1e6) + "/" + std::to_string(first.max * 1e6) +
                                      " " + std::to_string(after.rms_sum * 1e6) + "/" +
                                      std::to_string(after.max * 1e6));
}

}  // namespace
}  // namespace pkmd::process_test
