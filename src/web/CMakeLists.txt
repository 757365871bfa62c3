# SPDX-License-Identifier: Apache-2.0
# web floor: pkm-web, the live web view, as two libraries:
#   pkmd::web_policy  the pure admission and routing decision (http_policy.hpp), the start-up
#                     checks (listen address, token file) and the fan-out to the browsers;
#                     nlohmann-json only, so that the fuzz target builds it without httplib
#   pkmd::web         the upstream connection to pkmd and the HTTP server (cpp-httplib)
# pkm-web talks to pkmd over its control socket only: nothing here links the daemon.
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
set(PKMD_INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../include)

add_library(pkmd_web_policy http_policy.cpp options.cpp fanout.cpp log.cpp)
add_library(pkmd::web_policy ALIAS pkmd_web_policy)
target_include_directories(pkmd_web_policy PUBLIC
  $<BUILD_INTERFACE:${PKMD_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_web_policy PUBLIC nlohmann_json::nlohmann_json Threads::Threads PRIVATE pkmd_warnings)

if(NOT PKMD_FUZZ)
  # Debian's cpp-httplib is a compiled library: its configuration macros (TLS, zlib, brotli
  # support) change the classes' layout and must be the ones it was built with, from pkg-config.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
  add_library(pkmd_web upstream.cpp server.cpp)
  add_library(pkmd::web ALIAS pkmd_web)
  target_link_libraries(pkmd_web PUBLIC pkmd::web_policy PRIVATE PkgConfig::CPP_HTTPLIB pkmd_warnings)
endif()
