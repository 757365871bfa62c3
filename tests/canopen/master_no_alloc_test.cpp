// SPDX-License-Identifier: Apache-2.0
// The cyclic path allocates nothing: pkmd::test_support replaces global operator new (and,
// outside sanitizer builds, malloc) with counting versions; after start-up and enable,
// thousands of master + emulated drive cycles over the loopback buses must not add to the
// count, faults, EMCY, fault reset and quick stop included.
#include <gtest/gtest.h>

#include "../support/can_rig.hpp"
#include "alloc_counter.hpp"

namespace pkmd::canopen {
namespace {

TEST(MasterNoAlloc, TheCounterCounts) {
  test::AllocationScope scope;
  int* volatile p = new int(3);  // volatile: the compiler may not elide the allocation
  delete p;
  EXPECT_EQ(scope.count(), 1U);
}

TEST(MasterNoAlloc, CyclicPathAllocatesNothing) {
  test::CanRig rig;
  ASSERT_TRUE(rig.start_up());
  ASSERT_TRUE(rig.enable());
  test::AllocationScope scope;
  for (int k = 0; k < 4000; ++k) {
    for (std::size_t j = 0; j < 6; ++j) {
      rig.hw[j].position += static_cast<std::int32_t>(j) + 1;
      rig.master->set_current(j, 0.001 * (k % 100));
    }
    rig.cycle();
    if (k == 1000) rig.drives[1]->inject_fault(emcy_code::kTemperature, error_register::kTemperature, rig.now);
    if (k == 1100) rig.master->fault_reset(1, rig.now);
    if (k == 2000) rig.master->set_target(Cia402Target::quick_stop, rig.now);
    if (k == 2100) rig.master->set_target(Cia402Target::operation_enabled, rig.now);
    (void)rig.master->bus_health(static_cast<std::size_t>(k % 3));
  }
  const std::uint64_t allocations = scope.count();
  EXPECT_EQ(allocations, 0U) << (test::counts_malloc() ? "operator new and malloc counted"
                                                       : "operator new counted (sanitizer build)");
  EXPECT_TRUE(rig.master->all_reached());
  EXPECT_GT(rig.master->drive(1).emcy_count, 0U);
  EXPECT_EQ(rig.master->drive(5).position_counts, 6 * 4000);
}

}  // namespace
}  // namespace pkmd::canopen
