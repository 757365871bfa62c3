# SPDX-License-Identifier: Apache-2.0
# Control floor tests: one executable per header (trajectories), plus the allocation test,
# which links the counting operator new / malloc of tests/support.
pkmd_add_test(trajectory_test SOURCES trajectory_test.cpp LIBS pkmd::control)
pkmd_add_test(jerk_limited_test SOURCES jerk_limited_test.cpp LIBS pkmd::control)
pkmd_add_test(point_to_point_test SOURCES point_to_point_test.cpp LIBS pkmd::control)
pkmd_add_test(benchmark_circle_test SOURCES benchmark_circle_test.cpp LIBS pkmd::control)
pkmd_add_test(trajectory_file_test SOURCES trajectory_file_test.cpp LIBS pkmd::control pkmd::test_temp_dir)
pkmd_add_test(motion_check_test SOURCES motion_check_test.cpp LIBS pkmd::control)
pkmd_add_test(trajectory_alloc_test SOURCES trajectory_alloc_test.cpp LIBS pkmd::control pkmd::test_support)
# The mode table and the per-mode gains (header-only).
pkmd_add_test(control_mode_test SOURCES control_mode_test.cpp LIBS pkmd::control)
pkmd_add_test(gains_test SOURCES gains_test.cpp LIBS pkmd::control)
pkmd_add_test(gain_design_test SOURCES gain_design_test.cpp LIBS pkmd::control)
pkmd_add_test(controller_test SOURCES controller_test.cpp LIBS pkmd::control pkmd::sim pkmd::test_support)
pkmd_add_test(controller_config_test SOURCES controller_config_test.cpp LIBS pkmd::control pkmd::system)
target_compile_definitions(controller_config_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
