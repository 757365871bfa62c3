# SPDX-License-Identifier: Apache-2.0
pkmd_add_test(motion_core_test SOURCES motion_core_test.cpp LIBS pkmd::test_machine pkmd::sim pkmd::test_support LABELS unit closed_loop)
# The fault tables: codes, texts, stop categories, and docs/faults.md's list of them.
pkmd_add_test(faults_test SOURCES faults_test.cpp LIBS pkmd::core)
target_compile_definitions(faults_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The core over a fake drive bus: no CANopen, no plant, no system config (the seam's proof).
pkmd_add_test(motion_core_fake_bus_test SOURCES motion_core_fake_bus_test.cpp LIBS pkmd::core pkmd::test_fake_bus LABELS unit)
target_compile_definitions(motion_core_fake_bus_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
