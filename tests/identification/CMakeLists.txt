# SPDX-License-Identifier: Apache-2.0
# Identification: one test executable per header (pkmd_add_test), each named <header>_test.
# The excitation's search and the whole loop in closed loop (excitation_test,
# identification_loop_test) are labelled search: each of their cases runs the search again in its
# own process (20-50 s each under ASan + UBSan, 5-6 min in all), so the sanitizer phase leaves
# them out (scripts/sanitize); the estimation, regressor and base-parameter tests, which run the
# same library code on smaller data, stay in it.
file(GLOB pkmd_identification_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${pkmd_identification_tests})
  get_filename_component(name ${src} NAME_WE)
  set(labels unit)
  if(name STREQUAL "excitation_test" OR name STREQUAL "identification_loop_test")
    set(labels unit search)
  endif()
  pkmd_add_test(${name} SOURCES ${src} LIBS pkmd::identification pkmd::sim pkmd::system pkmd::oracle pkmd::test_support
                LABELS ${labels})
  target_compile_definitions(${name} PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
