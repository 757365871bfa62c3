// enable -> run benchmark -> status/stats -> stop -> disable, and the three controller modes
// on the benchmark circle, through the real pkmctl against a real pkmd.
#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

// Bounds on the benchmark's max |q_d - q| in the in-process plant (lockstep: deterministic).
// The simulation gives ~76 um decoupled (docs/results.md: 75.9); the bound leaves 2x.
constexpr double kDecoupledMaxErrorBoundUm = 150.0;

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
  EXPECT_LT(emax["decoupled"], kDecoupledMaxErrorBoundUm);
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
    ASSERT_EQ(ctl("mode feedforward", 15).exit_code, 0);
    const CtlResult st = ctl("settle --within 2 --max-wait 20", 30);
    ASSERT_EQ(st.exit_code, 0) << st.describe();
    EXPECT_NE(st.out.find("settled after"), std::string::npos) << st.describe();
    const json a = raw_status();
    std::this_thread::sleep_for(200ms);
    const json b = raw_status();
    ASSERT_TRUE(a["ripple_um"].is_number() && b["ripple_um"].is_number()) << a.dump() << b.dump();
    EXPECT_LE(b["ripple_um"].get<double>(), 2.0) << b.dump();
    EXPECT_NEAR(a.value("error_um", -1.0), b.value("error_um", 1e9), 2.0) << "at rest, the error stays";
    const json lm = run_benchmark();
    ASSERT_EQ(lm.value("outcome", ""), "completed") << lm.dump();
    emax.push_back(lm.value("max_error_um", -1.0));
    std::cout << "[ measured ] feedforward after pid and settle: max_error_um " << emax.back() << "\n";
  }
  EXPECT_NEAR(emax[0], emax[1], 2.0);
}

}  // namespace
}  // namespace pkmd::process_test
