// SPDX-License-Identifier: Apache-2.0
// Speed of the per-cycle model computations (Google Benchmark). Wall-clock figures on a
// shared machine are noisy, so the figures that matter are ratios measured in the same run:
// direct / chain for M, and the whole cycle against the 500 us period.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/direct_mass_matrix.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/kinematics/forward_kinematics.hpp"
#ifdef PKMD_BENCH_ORACLE
#include "oracle/brute_force.hpp"
#endif

namespace {
using namespace pkmd;

const Model& model() {
  static const Model k = make_model(default_machine());
  return k;
}

// 64 poses on and around the benchmark circle, cycled through so that branch predictors
// and caches see realistic variety rather than one repeated pose.
const std::vector<Pose>& poses() {
  static const std::vector<Pose> ps = [] {
    std::vector<Pose> v;
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> d(-0.1, 0.1), a(-0.1, 0.1);
    IkData<double> ik;
    while (v.size() < 64) {
      Pose p = model().machine.home_pose;
      p(0) += d(rng);
      p(1) += d(rng);
      p(2) += 0.5 * d(rng);
      for (int i = 3; i < 6; ++i) p(i) += a(rng);
      if (inverse_kinematics_checked(model(), p, ik) == KinStatus::ok) v.push_back(p);
    }
    return v;
  }();
  return ps;
}

void BM_InverseKinematics(benchmark::State& st) {
  IkData<double> ik;
  std::size_t i = 0;
  for (auto _ : st) {
    inverse_kinematics(model(), poses()[i++ & 63], ik);
    benchmark::DoNotOptimize(ik);
  }
}

void BM_ForwardKinematicsWarm(benchmark::State& st) {
  // Warm start one cycle away (0.5 mm, 0.5 mrad), as in the 2 kHz loop at 1 m/s.
  std::vector<StrutVec> q;
  IkData<double> ik;
  for (const auto& p : poses()) {
    inverse_kinematics(model(), p, ik);
    q.push_back(ik.q);
  }
  std::size_t i = 0;
  for (auto _ : st) {
    const std::size_t k = i++ & 63;
    Pose est = poses()[k];
    est.array() += 5e-4;
    benchmark::DoNotOptimize(forward_kinematics(model(), q[k], est, ik));
  }
}

void BM_MassMatrixChain(benchmark::State& st) {
  IkData<double> ik;
  MassMatrixData<double> data;
  Mat6 M;
  std::size_t i = 0;
  for (auto _ : st) {
    inverse_kinematics(model(), poses()[i++ & 63], ik);
    mass_matrix(model(), ik, data, M);
    benchmark::DoNotOptimize(M);
  }
}

void BM_MassMatrixDirect(benchmark::State& st) {
  IkData<double> ik;
  Mat6 M;
  std::size_t i = 0;
  for (auto _ : st) {
    inverse_kinematics(model(), poses()[i++ & 63], ik);
    direct_mass_matrix(model(), ik, M);
    benchmark::DoNotOptimize(M);
  }
}

#ifdef PKMD_BENCH_ORACLE
void BM_MassMatrixOracle(benchmark::State& st) {
  std::size_t i = 0;
  for (auto _ : st) benchmark::DoNotOptimize(oracle::mass_matrix(model().machine, poses()[i++ & 63]));
}
#endif

void BM_ActuatorMassMatrix(benchmark::State& st) {
  IkData<double> ik;
  Mat6 M;
  ActuatorSpace as;
  std::size_t i = 0;
  for (auto _ : st) {
    inverse_kinematics(model(), poses()[i++ & 63], ik);
    mass_matrix(model(), ik, M);
    as.compute(actuator_jacobian(ik), 1e-3);
    benchmark::DoNotOptimize(as.mass_matrix(M));
  }
}

void BM_InverseDynamics(benchmark::State& st) {
  IkData<double> ik;
  Twist tw;
  tw << 0.7, -0.5, 0.5, 0.1, -0.2, 0.3;
  Vec6 acc;
  acc << 5.0, 3.0, -4.0, 1.0, 2.0, -1.0;
  std::size_t i = 0;
  for (auto _ : st) {
    inverse_kinematics(model(), poses()[i++ & 63], ik);
    benchmark::DoNotOptimize(inverse_dynamics(model(), ik, tw, acc));
  }
}

// What the controller computes each cycle: FK from the encoders (warm), M, J_q's LU, M_q,
// inverse dynamics at the desired state, strut forces.
void BM_WholeCycleModel(benchmark::State& st) {
  std::vector<StrutVec> q;
  IkData<double> ik;
  for (const auto& p : poses()) {
    inverse_kinematics(model(), p, ik);
    q.push_back(ik.q);
  }
  MassMatrixData<double> data;
  Mat6 M;
  ActuatorSpace as;
  Twist tw;
  tw << 0.7, -0.5, 0.5, 0.0, 0.0, 0.0;
  Vec6 acc;
  acc << 5.0, 3.0, -4.0, 0.0, 0.0, 0.0;
  std::size_t i = 0;
  for (auto _ : st) {
    const std::size_t k = i++ & 63;
    Pose est = poses()[k];
    est.array() += 5e-4;
    forward_kinematics(model(), q[k], est, ik);
    mass_matrix(model(), ik, data, M);
    as.compute(actuator_jacobian(ik), 1e-3);
    const Mat6 Mq = as.mass_matrix(M);
    const StrutVec f = as.strut_forces(inverse_dynamics(model(), ik, tw, acc));
    benchmark::DoNotOptimize(Mq);
    benchmark::DoNotOptimize(f);
  }
}

BENCHMARK(BM_InverseKinematics);
BENCHMARK(BM_ForwardKinematicsWarm);
BENCHMARK(BM_MassMatrixChain);
BENCHMARK(BM_MassMatrixDirect);
#ifdef PKMD_BENCH_ORACLE
BENCHMARK(BM_MassMatrixOracle);
#endif
BENCHMARK(BM_ActuatorMassMatrix);
BENCHMARK(BM_InverseDynamics);
BENCHMARK(BM_WholeCycleModel);

// Keeps the median of each benchmark so main() can print the ratios of this run.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  std::map<std::string, double> median_ns;
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& r : runs) {
      if (r.aggregate_name == "median" ||
          (r.run_type == Run::RT_Iteration && !median_ns.count(r.run_name.function_name)))
        median_ns[r.run_name.function_name] = r.GetAdjustedCPUTime();  // CPU: robust to preemption by other load
    }
    ConsoleReporter::ReportRuns(runs);
  }
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter rep;
  benchmark::RunSpecifiedBenchmarks(&rep);
  auto get = [&](const char* n) { return rep.median_ns.count(n) ? rep.median_ns[n] : 0.0; };
  const double chain = get("BM_MassMatrixChain"), direct = get("BM_MassMatrixDirect");
  const double cycle = get("BM_WholeCycleModel");
  if (chain > 0 && direct > 0) std::printf("ratio direct/chain (M incl. IK, CPU time medians): %.2f\n", direct / chain);
  if (chain > 0 && get("BM_MassMatrixOracle") > 0)
    std::printf("ratio oracle/chain: %.0f\n", get("BM_MassMatrixOracle") / chain);
  if (cycle > 0)
    std::printf("whole per-cycle model (CPU time): %.2f us = %.2f %% of the 500 us period\n", cycle / 1e3, cycle / 5e3);
  return 0;
}
