# SPDX-License-Identifier: Apache-2.0
# sd_notify wrapper (pkmd::sd_notify): READY/WATCHDOG/RELOADING/STOPPING/STATUS for the
# Type=notify service, and the watchdog period. Included by src/daemon/CMakeLists.txt
# (`include(${CMAKE_CURRENT_SOURCE_DIR}/sd_notify.cmake)`); tests/service includes it itself
# when the target does not exist yet. Paths are relative to this file, so it works from any
# including directory; include_guard makes a second include a no-op.
include_guard(GLOBAL)

option(PKMD_WITH_SYSTEMD "Link libsystemd for sd_notify (READY/WATCHDOG of the service)" ON)

add_library(pkmd_sd_notify ${CMAKE_CURRENT_LIST_DIR}/sd_notify.cpp)
add_library(pkmd::sd_notify ALIAS pkmd_sd_notify)
target_include_directories(pkmd_sd_notify PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_LIST_DIR}/../../include> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_sd_notify PRIVATE pkmd_warnings)

if(PKMD_WITH_SYSTEMD)
  # libsystemd-dev (scripts/setup installs it). Required when ON: a daemon built without it never
  # sends READY=1, and a Type=notify unit would kill it at TimeoutStartSec.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
  target_link_libraries(pkmd_sd_notify PRIVATE PkgConfig::SYSTEMD)
  target_compile_definitions(pkmd_sd_notify PRIVATE PKMD_HAVE_LIBSYSTEMD=1)
else()
  # Every call returns not_under_systemd, or unsupported when NOTIFY_SOCKET is set.
  message(STATUS "pkmd: built without libsystemd; sd_notify calls are no-ops")
  target_compile_definitions(pkmd_sd_notify PRIVATE PKMD_HAVE_LIBSYSTEMD=0)
endif()
