# SPDX-License-Identifier: Apache-2.0
# The headless-browser test of pkm-web's page (issue #19): Chromium driven over the DevTools
# protocol on --remote-debugging-pipe (devtools_client.hpp: no websocket, no port), the page's
# window.pkmWeb and DOM read while a real pkmd runs the benchmark and faults. Every test here
# skips, never fails, where Chromium is not installed (scripts/setup --test-tools installs it).
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
# Screenshots arrive base64-encoded: OpenSSL's decoder (libssl-dev, which libcpp-httplib-dev
# already depends on).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

add_library(pkmd_test_devtools STATIC devtools_client.cpp)
target_include_directories(pkmd_test_devtools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pkmd_test_devtools PUBLIC nlohmann_json::nlohmann_json PRIVATE OpenSSL::Crypto pkmd_warnings)

# The judgements on made-up input (no browser).
pkmd_add_test(web_browser_checks_tests SOURCES browser_checks_test.cpp LIBS pkmd_test_devtools Eigen3::Eigen
  LABELS unit web)

# The client on pages of its own (starts Chromium).
pkmd_add_test(web_browser_client_tests SOURCES devtools_client_test.cpp
  LIBS pkmd_test_devtools pkmd::test_temp_dir LABELS process web)

# The page against a real pkmd and pkm-web. The screenshot of the page mid-benchmark goes to
# this directory of the build (pkm-web-benchmark.png; the README shows it).
if(TARGET pkm-web)
  pkmd_add_test(web_browser_tests SOURCES browser_test.cpp
    LIBS pkmd_test_devtools pkmd::system pkmd::daemon_protocol pkmd::test_temp_dir PkgConfig::CPP_HTTPLIB
         nlohmann_json::nlohmann_json yaml-cpp Threads::Threads
    LABELS process web)
  target_include_directories(web_browser_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/process ${PROJECT_SOURCE_DIR}/tests/web)
  target_compile_definitions(web_browser_tests PRIVATE
    PKMD_BIN="$<TARGET_FILE:pkmd>" PKMCTL_BIN="$<TARGET_FILE:pkmctl>" PKM_WEB_BIN="$<TARGET_FILE:pkm-web>"
    PKMD_CONFIG="${PROJECT_SOURCE_DIR}/config/palida.yaml"
    PKM_WEB_ASSETS="${PROJECT_SOURCE_DIR}/web" PKM_WEB_JS_DIR="/usr/share/javascript"
    PKM_WEB_BROWSER_OUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
  add_dependencies(web_browser_tests pkmd pkmctl pkm-web)
endif()
