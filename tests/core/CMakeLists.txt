pkmd_add_test(motion_core_test SOURCES motion_core_test.cpp LIBS pkmd::test_machine pkmd::sim pkmd::test_support LABELS unit closed_loop)
