// SPDX-License-Identifier: Apache-2.0
// enable -> run benchmark -> status/stats -> stop -> disable, and the three controller modes
// on the benchmark circle, through the real pkmctl against a real pkmd.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>

#include "../support/csv_rows.hpp"
#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

// Bounds on the benchmark's max |q_d - q| in the in-process plant (lockstep: deterministic).
// The simulation gives 24.0 um decoupled (docs/tracking.md); the bound leaves 2x.
constexpr double kDecoupledMaxErrorBoundUm = 50.0;

class PkmdMotion : public PkmdTest {
 protected:
  // pkmctl run benchmark --wait; the last_motion afterwards.
  json run_benchmark() {
    const CtlResult r = ctl("run benchmark --wait", 60);
    EXPECT_EQ(r.exit_code, 0) << r.describe() << "\n" << log_excerpt();
    EXPECT_NE(r.out.find("completed"), std::string::npos) << r.describe();
    const json s = status();
    EXPECT_TRUE(s.contains("last_motion") && s["last_motion"].is_object()) << s.dump();
    return s.value("last_motion", json::object());
  }

  // The first benchmark after enabling in `mode`, recorded from its first cycle to 0.05 s
  // after its end, against pkm-sim's closed loop on the same config.
  void expect_first_benchmark_matches_pkm_sim(const std::string& mode) {
    const CtlResult sim = run_bounded(PKM_SIM_BIN, "--config " + shell_quote(config_) + " --mode " + mode + " --json",
                                      120, dir_.file("pkm-sim.err"));
    ASSERT_EQ(sim.exit_code, 0) << sim.describe();
    const json r = sim.out_json();
    ASSERT_EQ(r.value("mode", ""), mode) << sim.out;
    ASSERT_NO_FATAL_FAILURE(enable());
    ASSERT_EQ(status().value("mode", ""), mode);
    ASSERT_EQ(ctl("settle --within 2 --max-wait 20", 30).exit_code, 0) << log_excerpt();
    const std::string f = dir_.file("run-" + mode + ".csv");
    ASSERT_EQ(ctl("record start " + shell_quote(f), 15).exit_code, 0);
    const json lm = run_benchmark();
    ASSERT_EQ(lm.value("outcome", ""), "completed") << lm.dump();
    const json s0 = raw_status();  // 0.05 s of machine time after the end, and some
    wait_status([&](const json& s) { return s.value("cycles", 0ULL) > s0.value("cycles", 0ULL) + 200; }, 20s);
    ASSERT_EQ(ctl("record stop", 15).exit_code, 0);

    const auto rows = test_support::csv_rows(read_file(f));
    ASSERT_GT(rows.size(), 4000u) << f;
    const auto col = [&](const std::string& name) {
      return static_cast<std::size_t>(std::find(rows[0].begin(), rows[0].end(), name) - rows[0].begin());
    };
    const std::size_t state = col("state"), e1 = col("e1_m");
    ASSERT_LT(e1 + 5, rows[0].size());
    std::size_t first = 0, last = 0;
    for (std::size_t i = 1; i < rows.size(); ++i)
      if (rows[i][state] == "moving") {
        if (first == 0) first = i;
        last = i;
      }
    ASSERT_GT(first, 0u) << "no moving rows in " << f;
    last = std::min(rows.size() - 1, last + 100);  // + 0.05 s
    double rms_sum = 0, max = 0;
    for (std::size_t j = 0; j < 6; ++j) {
      double sq = 0;
      for (std::size_t i = first; i <= last; ++i) {
        const double e = std::stod(rows[i][e1 + j]);
        sq += e * e;
        max = std::max(max, std::abs(e));
      }
      rms_sum += std::sqrt(sq / static_cast<double>(last - first + 1));
    }
    rms_sum *= 1e6;
    max *= 1e6;
    double sim_rms = 0, sim_max = 0;
    for (const json& v : r["rms_error_um"]) sim_rms += v.get<double>();
    for (const json& v : r["max_error_um"]) sim_max = std::max(sim_max, v.get<double>());
    std::cout << "[ measured ] " << mode << ": pkmd RMS sum " << rms_sum << " um, max " << max << " um; pkm-sim "
              << sim_rms << " um, " << sim_max << " um\n";
    // Within 5 % and a count per drive (the encoder's 1 um, which pkm-sim's truth has not).
    EXPECT_NEAR(rms_sum, sim_rms, 0.05 * sim_rms + 6.0) << mode;
    EXPECT_NEAR(max, sim_max, 0.05 * sim_max + 1.0) << mode;
  }
};

TEST_F(PkmdMotion, EnableRunBenchmarkStatsStopDisable) {
  json s = status();
  EXPECT_EQ(s.value("state", ""), "disabled") << s.dump();
  EXPECT_EQ(s.value("mode", ""), "decoupled") << s.dump();  // config/palida.yaml's mode
  EXPECT_TRUE(s["fault"].is_null()) << s.dump();
  EXPECT_TRUE(s["motion"].is_null()) << s.dump();
  EXPECT_TRUE(s["last_motion"].is_null()) << s.dump();

  ASSERT_NO_FATAL_FAILURE(enable());

  // Human output of run --wait: an accepted line, progress lines, the outcome.
  const CtlResult run = ctl("run benchmark --wait", 60);
  ASSERT_EQ(run.exit_code, 0) << run.describe() << "\n" << log_excerpt();
  EXPECT_NE(run.out.find("accepted as motion"), std::string::npos) << run.describe();
  EXPECT_NE(run.out.find("completed"), std::string::npos) << run.describe();

  s = status();
  EXPECT_EQ(s.value("state", ""), "enabled") << s.dump();
  EXPECT_TRUE(s.value("standstill", false)) << s.dump();
  EXPECT_TRUE(s["fault"].is_null()) << s.dump();
  EXPECT_TRUE(s["motion"].is_null()) << s.dump();
  ASSERT_TRUE(s["last_motion"].is_object()) << s.dump();
  const json& lm = s["last_motion"];
  EXPECT_EQ(lm.value("name", ""), "benchmark") << s.dump();
  EXPECT_EQ(lm.value("outcome", ""), "completed") << s.dump();
  EXPECT_GT(lm.value("duration", 0.0), 1.0) << s.dump();
  EXPECT_NEAR(lm.value("t", 0.0), lm.value("duration", -1.0), 1e-9) << s.dump();
  const double emax = lm.value("max_error_um", -1.0);
  EXPECT_GT(emax, 0.0) << s.dump();
  EXPECT_LT(emax, kDecoupledMaxErrorBoundUm) << s.dump();
  std::cout << "[ measured ] decoupled benchmark max_error_um " << emax << "\n";
  // Standing at the end: the status's own max_error_um is the last motion's.
  EXPECT_DOUBLE_EQ(s.value("max_error_um", -1.0), emax) << s.dump();
  EXPECT_GT(s.value("cycles", 0ULL), 0ULL) << s.dump();

  // stats: rt::TimingReport's keys.
  const CtlResult st = ctl("--json stats", 15);
  ASSERT_EQ(st.exit_code, 0) << st.describe();
  const json stats = st.out_json();
  ASSERT_TRUE(stats.is_object() && stats.value("ok", false)) << st.describe();
  EXPECT_GT(stats.value("cycles", 0ULL), 4000ULL) << stats.dump();  // at least the benchmark's ~2 s at 2 kHz
  EXPECT_DOUBLE_EQ(stats.value("period_us", 0.0), 500.0) << stats.dump();
  for (const char* k : {"wake_latency", "compute_time"}) {
    ASSERT_TRUE(stats.contains(k) && stats[k].is_object()) << k << ": " << stats.dump();
    const json& d = stats[k];
    for (const char* f : {"count", "min_us", "mean_us", "max_us"})
      EXPECT_TRUE(d.contains(f) && d[f].is_number()) << k << "." << f;
    EXPECT_GT(d.value("count", 0ULL), 0ULL) << k;
    EXPECT_LE(d.value("min_us", 1.0), d.value("mean_us", 0.0)) << k;
    EXPECT_LE(d.value("mean_us", 1.0), d.value("max_us", 0.0)) << k;
  }
  for (const char* k : {"latency_p50_us", "latency_p99_us", "latency_p999_us", "receive_deadline_misses", "overruns",
                        "missed_cycles", "latency_overflow"})
    EXPECT_TRUE(stats.contains(k) && stats[k].is_number()) << k << ": " << stats.dump();
  EXPECT_TRUE(stats.contains("latency_histogram") && stats["latency_histogram"].is_array()) << stats.dump();
  // Loop statistics on this (non-PREEMPT_RT, shared) machine: reported, not asserted.
  json summary = stats;
  for (const char* k : {"latency_histogram", "id", "ok"}) summary.erase(k);
  std::cout << "[ measured ] stats " << summary.dump() << "\n";

  // Human stats: the table pkmctl renders.
  const CtlResult human = ctl("stats", 15);
  EXPECT_EQ(human.exit_code, 0) << human.describe();
  EXPECT_NE(human.out.find("wake latency"), std::string::npos) << human.describe();

  // stop with no motion: ok, nothing happens.
  const CtlResult stop = ctl("stop", 15);
  EXPECT_EQ(stop.exit_code, 0) << stop.describe();
  EXPECT_NE(stop.out.find("no motion"), std::string::npos) << stop.describe();
  EXPECT_EQ(essential(status()), essential(s));

  const CtlResult dis = ctl("disable", 15);
  EXPECT_EQ(dis.exit_code, 0) << dis.describe();
  s = wait_status([](const json& j) { return is_state(j, "disabled"); });
  EXPECT_EQ(s.value("state", ""), "disabled") << s.dump();
  EXPECT_TRUE(s["fault"].is_null()) << s.dump();

  // Human status: a table with the state.
  const CtlResult hs = ctl("status", 15);
  EXPECT_EQ(hs.exit_code, 0) << hs.describe();
  EXPECT_NE(hs.out.find("disabled"), std::string::npos) << hs.describe();
  EXPECT_NE(hs.out.find("benchmark: completed"), std::string::npos) << hs.describe();
}

// The paper's ordering pid > feedforward > decoupled, through `pkmctl mode X` + run. The plant
// runs in lockstep with the loop, so the figures do not depend on this host's scheduling.
TEST_F(PkmdMotion, ModesOrderedPidFeedforwardDecoupled) {
  ASSERT_NO_FATAL_FAILURE(enable());
  std::map<std::string, double> emax;
  for (const std::string mode : {"pid", "feedforward", "decoupled"}) {
    const CtlResult m = ctl("mode " + mode, 15);
    ASSERT_EQ(m.exit_code, 0) << m.describe();
    const json s = wait_status([&](const json& j) { return j.value("mode", "") == mode; });
    ASSERT_EQ(s.value("mode", ""), mode) << s.dump() << "\n" << log_excerpt();
    const json lm = run_benchmark();
    ASSERT_EQ(lm.value("outcome", ""), "completed") << mode << ": " << lm.dump() << "\n" << log_excerpt();
    emax[mode] = lm.value("max_error_um", -1.0);
    std::cout << "[ measured ] " << mode << " benchmark max_error_um " << emax[mode] << "\n";
    const json after = status();
    EXPECT_EQ(after.value("mode", ""), mode) << after.dump();
    EXPECT_TRUE(after["fault"].is_null()) << after.dump();
  }
  EXPECT_GT(emax["pid"], emax["feedforward"]);
  EXPECT_GT(emax["feedforward"], emax["decoupled"]);
  EXPECT_GT(emax["decoupled"], 0.0);
  // Each run starts where the last one stopped, with its standing error (feedforward's is up
  // to 60 um: its deadband against static friction), which the bumpless mode change carries
  // into the decoupled run: 61 um measured. Ordering, not the fresh start's bound (above).
  EXPECT_LT(emax["decoupled"], 3 * kDecoupledMaxErrorBoundUm);
  // The figures the README states (pid 2.7 mm, feedforward 0.30 mm): generous bands, the same
  // simulation in the loop.
  EXPECT_LT(emax["pid"], 5000.0);  // below the following-error limit, else it would have faulted
  EXPECT_GT(emax["pid"], 4.0 * emax["decoupled"]);
}

// `pkmctl settle` waits until the last motion has stopped ringing (pid's heaviest coupled
// mode rings at about 7 Hz, 4 mm peak to peak right after the benchmark): a motion started
// from there gives the same figures whatever ran before it and however long ago. Oracle:
// two feedforward runs, each after a pid run and a settle, end with the same largest error
// (without the settle they differed by up to 0.2 mm in the demo); after a settle the error
// stays where it is; on a disabled machine settle says so and fails.
TEST_F(PkmdMotion, SettleWaitsUntilTheLastMotionHasStoppedRinging) {
  const CtlResult off = ctl("settle --max-wait 1", 15);
  EXPECT_EQ(off.exit_code, 1) << off.describe();
  EXPECT_NE(off.err.find("not enabled (state disabled)"), std::string::npos) << off.describe();
  ASSERT_NO_FATAL_FAILURE(enable());
  std::vector<double> emax;
  for (int round = 0; round < 2; ++round) {
    ASSERT_EQ(ctl("mode pid", 15).exit_code, 0);
    ASSERT_EQ(run_benchmark().value("outcome", ""), "completed") << log_excerpt();
    // The mode changed once pid has stopped ringing: changed while it rings, the bumpless
    // change hands feedforward's integral the ringing's instantaneous force, which it then
    // works off beyond the friction deadband over some 0.3 s, after settle has returned.
    ASSERT_EQ(ctl("settle --within 2 --max-wait 20", 30).exit_code, 0);
    ASSERT_EQ(ctl("mode feedforward", 15).exit_code, 0);
    const CtlResult st = ctl("settle --within 2 --max-wait 20", 30);
    ASSERT_EQ(st.exit_code, 0) << st.describe();
    EXPECT_NE(st.out.find("settled after"), std::string::npos) << st.describe();
    const json a = raw_status();
    std::this_thread::sleep_for(200ms);
    const json b = raw_status();
    ASSERT_TRUE(a["ripple_um"].is_number() && b["ripple_um"].is_number()) << a.dump() << b.dump();
    EXPECT_LE(b["ripple_um"].get<double>(), 2.0) << b.dump();
    // At rest the error stays within a few encoder counts: after settle has returned,
    // feedforward's integral may still work a drive past its friction once (a CI run on a busy
    // host saw one step of exactly 5 um between these two reads). The runs' reproducibility
    // below is the oracle of what settle is for.
    EXPECT_NEAR(a.value("error_um", -1.0), b.value("error_um", 1e9), 10.0) << "at rest, the error stays";
    const json lm = run_benchmark();
    ASSERT_EQ(lm.value("outcome", ""), "completed") << lm.dump();
    emax.push_back(lm.value("max_error_um", -1.0));
    std::cout << "[ measured ] feedforward after pid and settle: max_error_um " << emax.back() << "\n";
  }
  EXPECT_NEAR(emax[0], emax[1], 2.0);
}

// The figures through pkmd (loopback buses, emulated drives, CANopen master, the RT cycle)
// match pkm-sim's closed loop (the controller stepped against the plant directly) on the same
// config, for the sequence pkm-sim simulates: enabled at home, held, the benchmark. Lockstep
// gives both the same timing, so what may differ is what the daemon adds: the error is taken
// from the encoder (1 um counts) rather than from the plant's truth, and the hold before the
// motion lasts as long as the enable and the settle take rather than pkm-sim's 0.25 s. The
// run is recorded from its first cycle to 0.05 s after its end, pkm-sim's window. (A second
// benchmark starts from the first one's end, with the integral of the model modes preloaded
// by it: other figures, as the README's demo shows.)
class PkmdModeFigures : public PkmdMotion, public ::testing::WithParamInterface<const char*> {
 protected:
  std::string adjust_config(std::string text) const override {
    return replace_once(text, "  mode: decoupled ", std::string("  mode: ") + GetParam() + " ");
  }
};

TEST_P(PkmdModeFigures, TheFirstBenchmarkAfterEnablingMatchesPkmSim) {
  expect_first_benchmark_matches_pkm_sim(GetParam());
}

INSTANTIATE_TEST_SUITE_P(EveryMode, PkmdModeFigures, ::testing::Values("pid", "feedforward", "decoupled"));

// config/palida.yaml runs family B (0x6071 in per mille of an 8 A rated current, limits
// raised at commissioning; PkmdModeFigures above). The same benchmark on family A (current in
// mA through 0x2071, its own EDS, identity and PDO defaults) and on a mix of both, with only
// the config's drive lines changed: the tracking is today's, as pkm-sim computes it without
// any bus.
class PkmdDriveFamilies : public PkmdMotion, public ::testing::WithParamInterface<const char*> {
 protected:
  std::string adjust_config(std::string text) const override {
    const bool mixed = std::string(GetParam()) == "mixed";
    const std::string b =
        "eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, rated_current: 2.5, "
        "identity: {product_code: 0x403}}";
    for (int j = 0; j < 6; ++j) {
      if (mixed && j % 3 != 0) continue;  // mixed: drives 0 and 3 of family A
      const std::string node = "    - {node_id: " + std::to_string(j + 1) + ", bus: can" + std::to_string(j / 2) + ", ";
      text = replace_once(text, node + b, node + "eds: builtin:pkmd-emulated-drive.eds}");
    }
    return text;
  }
};

TEST_P(PkmdDriveFamilies, TheBenchmarkTracksAsOnFamilyB) {
  const CtlResult check =
      run_bounded(PKMD_BIN, "--check --json --config " + shell_quote(config_), 120, dir_.file("check.err"));
  ASSERT_EQ(check.exit_code, 0) << check.describe();
  const json plan = check.out_json();
  ASSERT_EQ(plan["drives"].size(), 6U) << check.out;
  EXPECT_EQ(plan["drives"][0].value("eds", ""), "builtin:pkmd-emulated-drive.eds");
  EXPECT_EQ(plan["drives"][1].value("eds", ""), std::string(GetParam()) == "mixed" ? "builtin:pkmd-emulated-drive-b.eds"
                                                                                   : "builtin:pkmd-emulated-drive.eds");
  expect_first_benchmark_matches_pkm_sim("decoupled");
}

INSTANTIATE_TEST_SUITE_P(AOrMixed, PkmdDriveFamilies, ::testing::Values("familyA", "mixed"));

// A motion starts where the desired motion stands: at the pose being held, not at the
// measured one. At standstill the drives' static friction holds the machine off the held pose
// (feedforward mode ends the benchmark up to 50 um off); a motion planned from the measured
// pose stepped q_d by that much in its first cycle and dropped the PD's share of the load.
// Oracle: across the start, q_d moves by no more than the jerk-limited start allows (< 1 um
// in the first cycles), while the standing error is well above that.
TEST_F(PkmdMotion, AMotionStartsFromTheHeldPoseWithoutAStepInTheDesiredMotion) {
  ASSERT_NO_FATAL_FAILURE(enable());
  ASSERT_EQ(ctl("mode feedforward", 15).exit_code, 0);
  ASSERT_EQ(run_benchmark().value("outcome", ""), "completed") << log_excerpt();
  ASSERT_EQ(ctl("settle --within 2 --max-wait 20", 30).exit_code, 0) << log_excerpt();
  const std::string f = dir_.file("start.csv");
  ASSERT_EQ(ctl("record start " + shell_quote(f), 15).exit_code, 0);
  ASSERT_EQ(ctl("home --wait", 60).exit_code, 0) << log_excerpt();
  ASSERT_EQ(ctl("record stop", 15).exit_code, 0);
  const auto rows = test_support::csv_rows(read_file(f));
  ASSERT_GT(rows.size(), 10u);
  const auto col = [&](const std::string& name) {
    return static_cast<std::size_t>(std::find(rows[0].begin(), rows[0].end(), name) - rows[0].begin());
  };
  const std::size_t state = col("state"), qd1 = col("qd1_m"), e1 = col("e1_m");
  std::size_t first = 0;
  for (std::size_t i = 2; i < rows.size() && first == 0; ++i)
    if (rows[i][state] == "moving" && rows[i - 1][state] == "holding") first = i;
  ASSERT_GT(first, 0u) << "no start of a motion in " << f;
  double standing = 0, step = 0;
  for (std::size_t j = 0; j < 6; ++j) {
    standing = std::max(standing, std::abs(std::stod(rows[first - 1][e1 + j])));
    step = std::max(step, std::abs(std::stod(rows[first][qd1 + j]) - std::stod(rows[first - 1][qd1 + j])));
  }
  std::cout << "[ measured ] standing error " << standing * 1e6 << " um, q_d step at the start " << step * 1e6
            << " um\n";
  EXPECT_GT(standing, 5e-6) << "the test needs a machine standing off its held pose";
  EXPECT_LT(step, 1e-6);
}

// The angle [rad] of the rotation between the pose's cardan angles (Rz(c) Ry(b) Rx(a)) and
// none: from the trace, so that (pi, pi, pi), the same orientation as (0, 0, 0), counts as home.
double rotation_from_home(const json& pose) {
  const double a = pose[3].get<double>(), b = pose[4].get<double>(), c = pose[5].get<double>();
  const double trace = std::cos(b) * std::cos(c) + std::sin(a) * std::sin(b) * std::sin(c) + std::cos(a) * std::cos(c) +
                       std::cos(a) * std::cos(b);
  return std::acos(std::clamp(0.5 * (trace - 1.0), -1.0, 1.0));
}

// The machine at home (0, 0, 0.8 m, no rotation) after `pkmctl home --wait`, without a fault.
void expect_sent_home(const CtlResult& home, const std::function<json()>& status_of, const std::string& log) {
  ASSERT_EQ(home.exit_code, 0) << home.describe() << "\n" << log;
  const json s = status_of();
  ASSERT_TRUE(s["last_motion"].is_object()) << s.dump();
  EXPECT_EQ(s["last_motion"].value("name", ""), "home") << s.dump();
  EXPECT_EQ(s["last_motion"].value("outcome", ""), "completed") << s.dump();
  EXPECT_TRUE(s["fault"].is_null()) << s.dump();
  ASSERT_TRUE(s["pose"].is_array() && s["pose"].size() == 6) << s.dump();
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(s["pose"][i].get<double>(), i == 2 ? 0.8 : 0.0, 2e-4) << s.dump();
  EXPECT_LT(rotation_from_home(s["pose"]), 6e-4) << s.dump();
}

// The lockout as an operator met it with ordinary commands: PID sags under the payload, so a
// move to z = 0.548404 m (accepted: its path ends 10 mm inside the stroke) leaves the measured
// pose microns past the motion check's 0.71 m stroke margin (strut 4 at 0.709993 m). Enabled
// again there, the machine held that pose, and `home` was refused at t = 0 ("strut shorter
// than its stroke limit, strut 4: 0.709993 m, limit 0.71 m"), and so was every move. Now home
// is accepted and completes; deeper is still refused, naming where the motion started.
TEST_F(PkmdMotion, AMachineLeftJustPastTheStrokeMarginIsSentHome) {
  ASSERT_EQ(ctl("mode pid", 15).exit_code, 0);
  ASSERT_NO_FATAL_FAILURE(enable());
  const CtlResult down = ctl("move --wait 0 0 0.548404 0 0 0", 60);
  ASSERT_EQ(down.exit_code, 0) << down.describe() << "\n" << log_excerpt();
  ASSERT_EQ(ctl("disable", 15).exit_code, 0);
  ASSERT_TRUE(is_state(wait_status([](const json& j) { return is_state(j, "disabled"); }), "disabled"));
  ASSERT_NO_FATAL_FAILURE(enable());
  const CtlResult deeper = ctl("move 0 0 0.5475 0 0 0", 15);
  EXPECT_EQ(deeper.exit_code, 1) << deeper.describe();
  EXPECT_NE(deeper.err.find("strut shorter than its stroke limit"), std::string::npos) << deeper.describe();
  EXPECT_NE(deeper.err.find("the motion started beyond the limit 0.71 m"), std::string::npos) << deeper.describe();
  expect_sent_home(
      ctl("home --wait", 60), [&] { return status(); }, log_excerpt());
}

// The plant started anywhere between the motion check's limits (stroke 0.71 .. 1.14 m, pitch
// 80 deg) and the mechanical ones (0.70 .. 1.15 m, 90 deg): each enabled, then `home` was
// refused (at 90 deg pitch strut 4 stands at 1.14084 m). From any pose the machine can be
// enabled in, home is accepted and brings it home.
class PkmdStartedPastTheMargins : public PkmdTest, public ::testing::WithParamInterface<const char*> {
 protected:
  std::string adjust_config(std::string text) const override {
    return replace_once(text, "plant:\n", std::string("plant:\n  initial_pose: [") + GetParam() + "]\n");
  }
};

TEST_P(PkmdStartedPastTheMargins, EnablesThereAndIsSentHome) {
  ASSERT_NO_FATAL_FAILURE(enable());
  expect_sent_home(
      ctl("home --wait", 60), [&] { return status(); }, log_excerpt());
}

INSTANTIATE_TEST_SUITE_P(BelowAboveAndPitched, PkmdStartedPastTheMargins,
                         ::testing::Values("0.0, 0.0, 0.543, 0.0, 0.0, 0.0", "0.0, 0.0, 1.052, 0.0, 0.0, 0.0",
                                           "0.0, 0.0, 1.057, 0.0, 0.0, 0.0", "0.0, 0.0, 0.8, 0.0, 1.5707963, 0.0"));

}  // namespace
}  // namespace pkmd::process_test
