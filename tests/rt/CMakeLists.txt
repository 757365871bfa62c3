# rt floor tests: one source per header. Pure logic and the two-thread stresses share one
# executable (short build on two cores); RT set-up (forks children, may change scheduling) and
# the allocation counter (replaces operator new/malloc for the whole binary) have their own.
pkmd_add_test(rt_tests
  SOURCES test_spsc_ring.cpp test_triple_buffer.cpp test_realtime_box.cpp test_seqlock.cpp
          test_timing_stats.cpp test_timing_report.cpp test_cyclic_timer.cpp test_lock_free_check.cpp
  LIBS pkmd::rt
  LABELS unit rt)
# is_lock_free() on a runtime object may call libatomic's __atomic_is_lock_free (clang at -O1
# does not fold it: the sanitizer build); the RT code itself needs no libatomic.
target_link_libraries(rt_tests PRIVATE atomic)
pkmd_add_test(rt_setup_tests SOURCES test_rt_setup.cpp LIBS pkmd::rt LABELS unit rt)
pkmd_add_test(rt_no_alloc_tests SOURCES test_no_alloc.cpp LIBS pkmd::rt pkmd::test_support LABELS unit rt)
