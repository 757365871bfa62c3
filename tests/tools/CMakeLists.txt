# SPDX-License-Identifier: Apache-2.0
find_package(nlohmann_json 3 REQUIRED)
pkmd_add_test(tools_test SOURCES tools_test.cpp LIBS pkmd::dynamics pkmd::model pkmd::test_temp_dir nlohmann_json::nlohmann_json LABELS unit tools)
target_compile_definitions(tools_test PRIVATE
  PKM_MODEL="$<TARGET_FILE:pkm-model>" PKM_SIM="$<TARGET_FILE:pkm-sim>" PKM_REPORT="$<TARGET_FILE:pkm-report>"
  PKMCTL="$<TARGET_FILE:pkmctl>" PKM_PLANT="$<TARGET_FILE:pkm-plant>" PKMD="$<TARGET_FILE:pkmd>" PKM_IDENTIFY="$<TARGET_FILE:pkm-identify>" PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(tools_test pkm-model pkm-sim pkm-report pkmctl pkm-plant pkmd pkm-identify)
