// SPDX-License-Identifier: Apache-2.0
// Speed of the estimation (identification/estimation.hpp) from a 60 s recording at 2 kHz:
// preparation (filter, differences, FK), the base regressor stacked, OLS and WLS, and the
// physically consistent solution, reported as seconds per run. The synthetic recording (the
// default machine with a 2 kg payload and +-15 % friction per drive, 0.2 % current noise) is
// made once, outside the timing; reading its CSV is timed on its own.
#include <benchmark/benchmark.h>

#include "pkmd/identification/estimation.hpp"
#include "pkmd/identification/regressor.hpp"

namespace {
using namespace pkmd;
using namespace pkmd::ident;

struct Fixture {
  EstimationSetup setup;
  Recording rec;
  std::string csv;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    const Machine nominal = default_machine();
    Machine truth = nominal;
    truth.platform.mass += 2.0;  // a payload beside the centre
    truth.platform.com = Vec3(0.0043, 0.0, 0.04);
    DriveFriction fr;
    fr.coulomb << 15.0, 16.5, 13.5, 15.75, 14.25, 17.25;
    fr.viscous << 40.0, 36.0, 44.0, 42.0, 34.0, 38.0;
    const ParameterLayout layout;
    SyntheticOptions so;
    so.duration = 60;
    so.current_noise = 0.002;
    x.rec = synthetic_recording(make_model(nominal), layout, pack(layout, truth, fr), so);
    x.csv = recording_csv(x.rec);
    x.setup.model = make_model(nominal);
    x.setup.friction.coulomb.setConstant(15);
    x.setup.friction.viscous.setConstant(40);
    return x;
  }();
  return f;
}

void BM_Estimate60s(benchmark::State& state) {
  const Fixture& f = fixture();
  double cond = 0;
  for (auto _ : state) {
    const Estimate e = estimate(f.rec, f.setup);
    cond = e.condition_number;
    benchmark::DoNotOptimize(e.p.data());
  }
  state.counters["condition_number"] = cond;
}
BENCHMARK(BM_Estimate60s)->Unit(benchmark::kSecond)->UseRealTime();

void BM_ReadRecording60s(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) {
    const Recording r = parse_recording(f.csv, "bench.csv");
    benchmark::DoNotOptimize(r.t.data());
  }
  state.counters["MiB"] = static_cast<double>(f.csv.size()) / (1 << 20);
}
BENCHMARK(BM_ReadRecording60s)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
