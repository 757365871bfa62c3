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
  pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET GLOBAL libsystemd)
else()
  message(STATUS "pkmd: built without libsystemd; sd_notify calls are no-ops, logs go to stderr")
endif()

# Links libsystemd into TARGET when PKMD_WITH_SYSTEMD is on and tells its sources which it is
# (PKMD_HAVE_LIBSYSTEMD 1 or 0): the one place the option turns into a link (sd_notify here, the
# journal sink in journal_sink.cmake).
function(pkmd_link_libsystemd target)
  if(PKMD_WITH_SYSTEMD)
    target_link_libraries(${target} PRIVATE PkgConfig::SYSTEMD)
    target_compile_definitions(${target} PRIVATE PKMD_HAVE_LIBSYSTEMD=1)
  else()
    target_compile_definitions(${target} PRIVATE PKMD_HAVE_LIBSYSTEMD=0)
  endif()
endfunction()

# Without libsystemd every call returns not_under_systemd, or unsupported when NOTIFY_SOCKET is set.
pkmd_link_libsystemd(pkmd_sd_notify)
