// SPDX-License-Identifier: Apache-2.0
// The telemetry stream's cost on the supervisor: one sample line per streamed cycle (up to the
// cycle rate), built once and shared by every subscriber. Measured against the baseline it
// replaced in the design: the same object through nlohmann-json's DOM and dump(), in the same
// run. Report the ratio, not the times (a shared machine's wall clock proves nothing alone).
#include <benchmark/benchmark.h>

#include <random>

#include "pkmd/daemon/telemetry_stream.hpp"

namespace {

using nlohmann::json;
using pkmd::core::Telemetry;

Telemetry sample() {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Telemetry t;
  t.cycle = 123456;
  t.t = 61.728;
  t.state = pkmd::core::MachineState::moving;
  for (pkmd::core::Six* v : {&t.q_d, &t.q, &t.error, &t.current, &t.inertia, &t.pose, &t.pose_d})
    for (double& x : *v) x = u(rng);
  t.pose_measured = true;
  t.motion_id = 3;
  t.motion_t = 1.25;
  t.motion_duration = 1.99;
  return t;
}

// The baseline: the same keys and values through a DOM.
std::string dom_line(const Telemetry& t) {
  json j = {{"stream", "sample"},
            {"cycle", t.cycle},
            {"t", t.t},
            {"state", "moving"},
            {"mode", "decoupled"},
            {"q_d", t.q_d},
            {"q", t.q},
            {"error", t.error},
            {"current", t.current},
            {"inertia", t.inertia},
            {"pose", t.pose},
            {"pose_d", t.pose_d},
            {"fresh", t.fresh_mask},
            {"saturated", t.saturated},
            {"fault", nullptr}};
  j["motion"] = {{"id", t.motion_id}, {"t", t.motion_t}, {"duration", t.motion_duration}};
  return j.dump() + "\n";
}

void BM_SampleLine(benchmark::State& state) {
  const Telemetry t = sample();
  std::string line;
  for (auto _ : state) {
    pkmd::daemon::sample_line(line, t);
    benchmark::DoNotOptimize(line.data());
  }
  state.counters["bytes"] = static_cast<double>(line.size());
}
BENCHMARK(BM_SampleLine);

void BM_SampleLineThroughDom(benchmark::State& state) {
  const Telemetry t = sample();
  std::string line;
  for (auto _ : state) {
    line = dom_line(t);
    benchmark::DoNotOptimize(line.data());
  }
  state.counters["bytes"] = static_cast<double>(line.size());
}
BENCHMARK(BM_SampleLineThroughDom);

}  // namespace

BENCHMARK_MAIN();
