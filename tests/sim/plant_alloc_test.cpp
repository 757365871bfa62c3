// SPDX-License-Identifier: Apache-2.0
// advance() and the drive interface allocate nothing: malloc and operator new are counted
// (tests/support's counter, this thread) over thousands of cycles of a moving, sticking and slipping plant, with fault
// injection.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "alloc_counter.hpp"
#include "pkmd/sim/plant.hpp"

namespace pkmd {
namespace {

TEST(PlantAllocations, CycleAllocatesNothing) {
  const Machine nom = default_machine();
  sim::PlantConfig cfg;
  cfg.current_noise = 0.002;  // its draws are part of the cycle
  sim::Plant p(nom, cfg);
  ASSERT_EQ(p.status(), sim::PlantStatus::ok);
  const StrutVec hold = p.holding_currents();
  const StrutVec q0 = p.q();
  const double res = p.drives().encoder_resolution;
  StrutVec q_prev = q0;
  {
    // The counter itself is checked first: an allocation must be seen.
    // The pointers escape through a volatile so the compiler cannot elide the pairs.
    static void* volatile sink = nullptr;
    test::AllocationScope probe;
    sink = new double[4];
    delete[] static_cast<double*>(sink);
    ASSERT_EQ(probe.count(), 1u);
    if (test::counts_malloc()) {  // not under AddressSanitizer, which owns malloc
      sink = std::malloc(16);
      std::free(sink);
      ASSERT_EQ(probe.count(), 2u);
    }
  }
  std::uint64_t n = 0;
  {
    test::AllocationScope counting;
    for (int k = 0; k < 4000; ++k) {
      p.latch_and_apply();
      // Joint-space PD on the counts: every strut moves +-10 mm at 1 Hz, reversing and sticking.
      StrutVec i = hold;
      for (int j = 0; j < kNumStruts; ++j) {
        const double q = p.latched_counts()[j] * res;
        const double q_d = q0(j) + 0.01 * std::sin(2 * M_PI * 5e-4 * k + j);
        i(j) += 200.0 * (q_d - q) - 4.0 * (q - q_prev(j)) / 5e-4;
        q_prev(j) = q;
      }
      p.set_pending_currents(i);
      // Brief faults only: the PD cannot hold a drive whose encoder is stuck.
      if (k == 1000 || k == 1020) p.set_encoder_stuck(1, k == 1000);
      if (k == 2000) p.block(true);
      if (k == 2200) p.block(false);
      ASSERT_EQ(p.advance(5e-4), sim::PlantStatus::ok) << k;
      (void)p.latched_counts();
      (void)p.total_energy();
      (void)p.holding_currents();
    }
    n = counting.count();
  }
  EXPECT_EQ(n, 0u);
}

}  // namespace
}  // namespace pkmd
