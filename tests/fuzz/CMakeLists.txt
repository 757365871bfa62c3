# SPDX-License-Identifier: Apache-2.0
# Fuzz targets. Two ways to build each:
#  - PKMD_FUZZ=ON (clang, scripts/fuzz, build-fuzz/): a libFuzzer binary, everything compiled
#    with -fsanitize=fuzzer-no-link,address,undefined (top CMakeLists.txt) and the target
#    linked with -fsanitize=fuzzer. Only these targets and the libraries they need are built.
#  - otherwise (the ordinary suite, and build-asan/): the same source with replay_main.cpp,
#    run by ctest over the seed corpus, so a regression shows without clang.
find_package(nlohmann_json 3 REQUIRED)
set(PKMD_FUZZ_CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus)

function(pkmd_fuzz_target name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  if(PKMD_FUZZ)
    add_executable(${name} ${name}.cpp)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${name} ${name}.cpp replay_main.cpp)
    add_test(NAME fuzz.${name}.corpus COMMAND ${name} ${PKMD_FUZZ_CORPUS}/${name})
    set_tests_properties(fuzz.${name}.corpus PROPERTIES LABELS "unit;fuzz" TIMEOUT 300)
  endif()
  target_link_libraries(${name} PRIVATE ${F_LIBS} pkmd_warnings)
endfunction()

pkmd_fuzz_target(fuzz_can_frames LIBS pkmd::drivers pkmd::canopen pkmd::sim)
pkmd_fuzz_target(fuzz_config LIBS pkmd::system pkmd::model)
pkmd_fuzz_target(fuzz_request LIBS pkmd::daemon_protocol)
pkmd_fuzz_target(fuzz_eds LIBS pkmd::canopen_eds)
pkmd_fuzz_target(fuzz_web_request LIBS pkmd::web_policy nlohmann_json::nlohmann_json)

if(PKMD_FUZZ)
  add_custom_target(pkmd_fuzz_targets DEPENDS fuzz_can_frames fuzz_config fuzz_request fuzz_eds fuzz_web_request)
endif()
