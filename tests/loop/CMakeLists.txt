pkmd_add_test(rt_loop_test SOURCES rt_loop_test.cpp LIBS pkmd::daemon pkmd::test_support pkmd::test_locks pkmd::test_fake_bus pkmd::drivers
  LABELS unit loop)
target_compile_definitions(rt_loop_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
