// SPDX-License-Identifier: Apache-2.0
// sample() runs in the RT thread: it must not allocate. Linked with pkmd::test_support,
// whose operator new and malloc count every allocation of this thread.
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "alloc_counter.hpp"
#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/control/jerk_limited.hpp"
#include "pkmd/control/point_to_point.hpp"
#include "pkmd/control/trajectory_file.hpp"

namespace pkmd {
namespace {

const Model& model() {
  static const Model m = make_model(default_machine());
  return m;
}

// Samples the whole trajectory (and before and after it) at the control period, counting.
std::uint64_t allocations_while_sampling(const Trajectory& tr) {
  TrajectorySample s;
  double checksum = 0.0;
  const test::AllocationScope scope;
  for (double t = -0.01; t <= tr.duration() + 0.01; t += 0.5e-3) {
    tr.sample(t, s);
    checksum += s.q_ddot(0);
  }
  const std::uint64_t n = scope.count();
  EXPECT_TRUE(std::isfinite(checksum));  // keeps the loop from being optimised away
  return n;
}

TEST(TrajectoryAllocations, TheCounterSeesAllocations) {
  const test::AllocationScope scope;
  auto v = std::make_unique<std::vector<double>>(100);
  EXPECT_GE(scope.count(), 1u);
}

TEST(TrajectoryAllocations, SamplingAllocatesNothing) {
  auto circle = BenchmarkCircle::create(model());
  ASSERT_TRUE(circle);
  EXPECT_EQ(allocations_while_sampling(*circle), 0u);

  Pose b = model().machine.home_pose;
  b << 0.05, 0.02, 0.82, 0.02, -0.03, 0.1;
  auto ptp = PointToPoint::create(model(), model().machine.home_pose, b);
  ASSERT_TRUE(ptp);
  EXPECT_EQ(allocations_while_sampling(*ptp), 0u);

  auto file = TrajectoryFile::parse(model(),
                                    "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n0.5,0.02,0,0.8,0,0,0.01\n"
                                    "1.0,0.04,0.01,0.81,0.01,0,0.02\n1.5,0.05,0.01,0.81,0.01,-0.01,0.02\n");
  ASSERT_TRUE(file) << file.error();
  EXPECT_EQ(allocations_while_sampling(*file), 0u);

  Pose away = model().machine.home_pose;
  away(1) += 0.05;
  auto seq = make_benchmark_motion(model(), away);
  ASSERT_TRUE(seq) << seq.error();
  EXPECT_EQ(allocations_while_sampling(*seq), 0u);

  auto prof = JerkLimitedProfile::create(0.5, {1.0, 10.0, 200.0});
  ASSERT_TRUE(prof);
  double x = 0.0;
  const test::AllocationScope scope;
  for (double t = 0.0; t < prof->duration(); t += 1e-3) x += prof->at(t).position;
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GT(x, 0.0);
}

}  // namespace
}  // namespace pkmd
