# The rig: fault schedule parsing, faults applied in a lockstep rig against the master, and
# pkm-plant's command line (run as a process).
find_package(nlohmann_json 3 REQUIRED)
pkmd_add_test(rig_fault_schedule_test SOURCES fault_schedule_test.cpp LIBS pkmd::rig_faults pkmd::system LABELS unit)
target_compile_definitions(rig_fault_schedule_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

pkmd_add_test(rig_faults_test SOURCES rig_faults_test.cpp
  LIBS pkmd::test_machine pkmd::test_support LABELS unit closed_loop)

if(TARGET pkm-plant)
  pkmd_add_test(pkm_plant_cli_test SOURCES pkm_plant_cli_test.cpp LIBS nlohmann_json::nlohmann_json LABELS unit tools)
  target_compile_definitions(pkm_plant_cli_test PRIVATE PKM_PLANT="$<TARGET_FILE:pkm-plant>" PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(pkm_plant_cli_test pkm-plant)
endif()
