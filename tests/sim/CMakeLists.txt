# SPDX-License-Identifier: Apache-2.0
# Simulation tests: the plant, the emulated drive, the fault schedule and the rig (faults
# applied in lockstep against the master), the closed loop, and pkm-plant's command line.
find_package(nlohmann_json 3 REQUIRED)
pkmd_add_test(plant_test SOURCES plant_test.cpp LIBS pkmd::sim LABELS unit plant)
# Own binary: tests/support replaces malloc and operator new in it.
pkmd_add_test(plant_alloc_test SOURCES plant_alloc_test.cpp LIBS pkmd::sim pkmd::test_support LABELS unit plant)
pkmd_add_test(drivers_emulated_drive_tests SOURCES emulated_drive_test.cpp LIBS pkmd::sim)
pkmd_add_test(rig_fault_schedule_test SOURCES fault_schedule_test.cpp LIBS pkmd::sim pkmd::system LABELS unit)
target_compile_definitions(rig_fault_schedule_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pkmd_add_test(rig_faults_test SOURCES rig_faults_test.cpp
  LIBS pkmd::test_machine pkmd::test_support LABELS unit closed_loop)
pkmd_add_test(closed_loop_test SOURCES closed_loop_test.cpp LIBS pkmd::sim pkmd::system LABELS unit closed_loop)
target_compile_definitions(closed_loop_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(TARGET pkm-plant)
  pkmd_add_test(pkm_plant_cli_test SOURCES pkm_plant_cli_test.cpp LIBS nlohmann_json::nlohmann_json LABELS unit tools)
  target_compile_definitions(pkm_plant_cli_test PRIVATE PKM_PLANT="$<TARGET_FILE:pkm-plant>" PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(pkm_plant_cli_test pkm-plant)
endif()
# Label budget: its sixty simulated benchmark runs took 6 min of the sanitizer phase; the code
# they run is the closed loop's, which ClosedLoop.* runs under the sanitizers (scripts/sanitize).
pkmd_add_test(error_budget_test SOURCES error_budget_test.cpp LIBS pkmd::sim pkmd::system LABELS unit closed_loop budget)
target_compile_definitions(error_budget_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
