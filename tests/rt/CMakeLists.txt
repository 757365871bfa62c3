# SPDX-License-Identifier: Apache-2.0
# rt floor tests: one source per header. Pure logic and the two-thread stresses share one
# executable (short build on two cores); RT set-up (forks children, may change scheduling) and
# the allocation counter (replaces operator new/malloc for the whole binary) have their own.
pkmd_add_test(rt_tests
  SOURCES spsc_ring_test.cpp seqlock_test.cpp
          timing_stats_test.cpp timing_report_test.cpp cyclic_timer_test.cpp lock_free_check_test.cpp
  LIBS pkmd::rt pkmd::test_clocks
  LABELS unit rt)
# is_lock_free() on a runtime object may call libatomic's __atomic_is_lock_free (clang at -O1
# does not fold it: the sanitizer build); the RT code itself needs no libatomic.
target_link_libraries(rt_tests PRIVATE atomic)
pkmd_add_test(rt_setup_tests SOURCES rt_setup_test.cpp LIBS pkmd::rt LABELS unit rt)
pkmd_add_test(rt_no_alloc_tests SOURCES no_alloc_test.cpp LIBS pkmd::rt pkmd::test_support pkmd::test_clocks LABELS unit rt)
