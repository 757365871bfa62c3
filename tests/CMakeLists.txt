# SPDX-License-Identifier: Apache-2.0
find_package(GTest REQUIRED)
include(GoogleTest)

# pkmd_add_test(<name> SOURCES <files...> LIBS <targets...> [LABELS <labels...>])
# One executable per header under test; ctest sees each GoogleTest case separately.
function(pkmd_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main pkmd_warnings)
  set(labels unit)
  if(T_LABELS)
    set(labels ${T_LABELS})
  endif()
  # gtest_discover_tests (CMake 3.25) keeps only the first element of a LABELS list, so the
  # labels are joined into one: "unit_process". ctest -L/-LE take regular expressions, so
  # `ctest -L process` and `ctest -LE 'process|vm'` still select by each part.
  string(REPLACE ";" "_" label "${labels}")
  # The sanitizer build (scripts/sanitize) runs neither the tests that start processes nor the
  # slow simulation sweeps (its ctest leaves out these labels): it does not build them either,
  # nor what only they need (the tools are built there only as far as a test depends on them).
  if(PKMD_SANITIZE AND label MATCHES "${PKMD_SANITIZE_SKIPPED_LABELS}")
    set_target_properties(${name} PROPERTIES EXCLUDE_FROM_ALL TRUE)
    return()
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${label}" DISCOVERY_TIMEOUT 60)
endfunction()
# What scripts/sanitize's ctest leaves out (-LE): keep the two in step.
set(PKMD_SANITIZE_SKIPPED_LABELS "process|vm|service|budget|search")

set(pkmd_test_areas support common oracle model kinematics dynamics control sim identification system canopen drivers core faults rt daemon tools service install process web fuzz vm systemd-vm package)
if(PKMD_SANITIZE)
  # The sanitizer phase runs the unit and loopback tests only (scripts/sanitize): the tests
  # that start processes, install units or boot a VM are not built there.
  list(REMOVE_ITEM pkmd_test_areas service install process vm package)
endif()
foreach(area ${pkmd_test_areas})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()

# The tree's one layout: every C++ file as .clang-format lays it out (scripts/format applies
# it). Exit 2 (clang-format not installed; scripts/setup --test-tools installs it) is a skip.
add_test(NAME format_check COMMAND ${PROJECT_SOURCE_DIR}/scripts/format --check WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(format_check PROPERTIES LABELS style SKIP_RETURN_CODE 2 TIMEOUT 120)
