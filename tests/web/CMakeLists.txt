# SPDX-License-Identifier: Apache-2.0
# web area: pkm-web, the live web view. Labels: web on every test; unit for the pure ones
# (policy, options, fan-out, the upstream against an in-process fake pkmd), process for
# those that start pkm-web (against the fake, and against a real pkmd).
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

pkmd_add_test(web_policy_tests SOURCES http_policy_test.cpp options_test.cpp fanout_test.cpp
  LIBS pkmd::web_policy pkmd::test_temp_dir nlohmann_json::nlohmann_json Threads::Threads LABELS unit web)

if(TARGET pkmd::web)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

  pkmd_add_test(web_upstream_tests SOURCES upstream_test.cpp
    LIBS pkmd::web pkmd::test_temp_dir nlohmann_json::nlohmann_json Threads::Threads LABELS unit web)

  # What starts processes or checks units is left out of a sanitizer build (as tests/CMakeLists
  # does for the process areas), so that this area's unit tests can run there.
  if(PKMD_SANITIZE)
    return()
  endif()

  # pkm-web as a process, against the fake pkmd (no daemon needed).
  pkmd_add_test(pkm_web_process_tests SOURCES pkm_web_process_test.cpp
    LIBS pkmd::web_policy pkmd::test_temp_dir PkgConfig::CPP_HTTPLIB nlohmann_json::nlohmann_json Threads::Threads
    LABELS process web)
  target_compile_definitions(pkm_web_process_tests PRIVATE
    PKM_WEB_BIN="$<TARGET_FILE:pkm-web>" PKM_WEB_ASSETS="${PROJECT_SOURCE_DIR}/web" PKM_WEB_JS_DIR="/usr/share/javascript")
  add_dependencies(pkm_web_process_tests pkm-web)

  # pkm-web against a real pkmd (tests/process/pkmd_process.hpp's fixture).
  if(TARGET pkmd AND TARGET pkmctl)
    pkmd_add_test(pkm_web_pkmd_tests SOURCES pkm_web_pkmd_test.cpp
      LIBS pkmd::daemon_protocol pkmd::test_temp_dir PkgConfig::CPP_HTTPLIB nlohmann_json::nlohmann_json Threads::Threads
      LABELS process web)
    target_include_directories(pkm_web_pkmd_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/process)
    target_compile_definitions(pkm_web_pkmd_tests PRIVATE
      PKM_WEB_BIN="$<TARGET_FILE:pkm-web>" PKM_WEB_ASSETS="${PROJECT_SOURCE_DIR}/web" PKM_WEB_JS_DIR="/usr/share/javascript"
      PKMD_BIN="$<TARGET_FILE:pkmd>" PKMCTL_BIN="$<TARGET_FILE:pkmctl>" PKMD_CONFIG="${PROJECT_SOURCE_DIR}/config/palida.yaml")
    add_dependencies(pkm_web_pkmd_tests pkm-web pkmd pkmctl)
  endif()
endif()

# The headless-browser test of the page (another helper's; same contract).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/browser/CMakeLists.txt)
  add_subdirectory(browser)
endif()

# pkm-web.service: systemd-analyze verify and its exposure (as tests/service does for pkmd's
# units), on the installed template with ExecStart pointed at /bin/true.
include(${PROJECT_SOURCE_DIR}/systemd/units.cmake)
find_program(PKM_WEB_TRUE_EXE true PATHS /bin /usr/bin REQUIRED)
find_program(PKM_WEB_SYSTEMD_ANALYZE systemd-analyze)
if(NOT PKM_WEB_SYSTEMD_ANALYZE)
  set(PKM_WEB_SYSTEMD_ANALYZE "")
endif()
set(pkm_web_verify_dir ${CMAKE_CURRENT_BINARY_DIR}/verify)
file(MAKE_DIRECTORY ${pkm_web_verify_dir}/bin)
file(CREATE_LINK ${PKM_WEB_TRUE_EXE} ${pkm_web_verify_dir}/bin/pkm-web SYMBOLIC)
pkmd_configure_web_unit(${pkm_web_verify_dir}/units ${pkm_web_verify_dir}/bin ${PROJECT_SOURCE_DIR}/web pkm_web_verify_unit)
add_test(NAME web.unit_verify
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/unit_verify.sh "${PKM_WEB_SYSTEMD_ANALYZE}" ${pkm_web_verify_unit})
set_tests_properties(web.unit_verify PROPERTIES LABELS "service;web" SKIP_RETURN_CODE 77 TIMEOUT 60)
