# SPDX-License-Identifier: Apache-2.0
find_package(nlohmann_json 3 REQUIRED)
pkmd_add_test(tools_test SOURCES tools_test.cpp LIBS pkmd::dynamics pkmd::model pkmd::test_temp_dir nlohmann_json::nlohmann_json Threads::Threads LABELS unit tools)
target_compile_definitions(tools_test PRIVATE
  PKM_MODEL="$<TARGET_FILE:pkm-model>" PKM_SIM="$<TARGET_FILE:pkm-sim>" PKM_REPORT="$<TARGET_FILE:pkm-report>"
  PKMCTL="$<TARGET_FILE:pkmctl>" PKM_PLANT="$<TARGET_FILE:pkm-plant>" PKMD="$<TARGET_FILE:pkmd>" PKM_IDENTIFY="$<TARGET_FILE:pkm-identify>" PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(tools_test pkm-model pkm-sim pkm-report pkmctl pkm-plant pkmd pkm-identify)

# What every executable says of itself and how it ends (docs/exit-codes.md): --version, usage
# errors, the exit codes in --help, the installed default config (tools/default_paths.hpp),
# pkmctl's protocol warning against a stand-in pkmd.
set(pkmd_tool_files
  PKMD="$<TARGET_FILE:pkmd>" PKMCTL="$<TARGET_FILE:pkmctl>" PKM_PLANT="$<TARGET_FILE:pkm-plant>"
  PKM_SIM="$<TARGET_FILE:pkm-sim>" PKM_MODEL="$<TARGET_FILE:pkm-model>" PKM_REPORT="$<TARGET_FILE:pkm-report>"
  PKM_IDENTIFY="$<TARGET_FILE:pkm-identify>")
set(pkmd_tool_targets pkmd pkmctl pkm-plant pkm-sim pkm-model pkm-report pkm-identify)
# Not pkm-web under the sanitizers: their build leaves it out (scripts/sanitize).
if(TARGET pkm-web AND NOT PKMD_SANITIZE)
  list(APPEND pkmd_tool_files PKM_WEB="$<TARGET_FILE:pkm-web>")
  list(APPEND pkmd_tool_targets pkm-web)
endif()
pkmd_add_test(tools_versions_test SOURCES versions_test.cpp
  LIBS pkmd_build_info pkmd::daemon_server pkmd::test_temp_dir nlohmann_json::nlohmann_json Threads::Threads
  LABELS unit tools)
target_include_directories(tools_versions_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/daemon)
target_compile_definitions(tools_versions_test PRIVATE ${pkmd_tool_files} PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PKMD_PROJECT_VERSION="${PROJECT_VERSION}")
add_dependencies(tools_versions_test ${pkmd_tool_targets})

# pkmd's start-up exit codes and a running pkmd's version, through the real binary.
pkmd_add_test(tools_daemon_exit_test SOURCES daemon_exit_test.cpp
  LIBS pkmd_build_info pkmd::daemon_protocol pkmd::test_temp_dir nlohmann_json::nlohmann_json Threads::Threads
  LABELS unit process)
target_include_directories(tools_daemon_exit_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/process)
target_compile_definitions(tools_daemon_exit_test PRIVATE PKMD_BIN="$<TARGET_FILE:pkmd>"
  PKMCTL_BIN="$<TARGET_FILE:pkmctl>" PKMD_CONFIG="${PROJECT_SOURCE_DIR}/config/palida.yaml")
add_dependencies(tools_daemon_exit_test pkmd pkmctl)

# Scripts that exercise CMake itself (an install tree, a scratch project with git): nothing of
# them differs under the sanitizers, whose build does not build every tool (tools/ is not in ALL).
if(NOT PKMD_SANITIZE)
  # The real tools run from an install tree (cmake --install BUILD --prefix TMP), moved, with
  # their default config and page found there, and missing.
  add_test(NAME tools.installed_defaults
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/installed_defaults_test.sh ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR}
            ${PROJECT_VERSION})
  set_tests_properties(tools.installed_defaults PROPERTIES LABELS "tools_install" TIMEOUT 120)
  # --version's commit follows a new commit at the next build without re-running cmake, and an
  # unchanged one rebuilds nothing (a scratch project with cmake/build_info.cmake and git).
  find_package(Git QUIET)
  if(GIT_EXECUTABLE)
    add_test(NAME tools.build_info_git
      COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/build_info_git_test.sh ${CMAKE_COMMAND} ${GIT_EXECUTABLE}
              ${PROJECT_SOURCE_DIR} ${CMAKE_CXX_COMPILER} "${CMAKE_GENERATOR}" ${CMAKE_MAKE_PROGRAM})
    set_tests_properties(tools.build_info_git PROPERTIES LABELS "tools" TIMEOUT 180 SKIP_RETURN_CODE 77)
  endif()
endif()
