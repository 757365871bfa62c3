# SPDX-License-Identifier: Apache-2.0
# The daemon's log sinks (pkmd::journal_sink, include/pkmd/daemon/journal_sink.hpp): the systemd
# journal with structured fields under systemd (libsystemd's sd_journal_sendv), stderr otherwise.
# Included by src/daemon/CMakeLists.txt after sd_notify.cmake (whose PKMD_WITH_SYSTEMD option it
# follows); include_guard makes a second include a no-op.
include_guard(GLOBAL)

find_package(spdlog REQUIRED)
add_library(pkmd_journal_sink ${CMAKE_CURRENT_LIST_DIR}/journal_sink.cpp)
add_library(pkmd::journal_sink ALIAS pkmd_journal_sink)
target_include_directories(pkmd_journal_sink PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_LIST_DIR}/../../include> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_journal_sink PUBLIC spdlog::spdlog PRIVATE pkmd_warnings)
if(PKMD_WITH_SYSTEMD)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(PKMD_JOURNAL_SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
  target_link_libraries(pkmd_journal_sink PRIVATE PkgConfig::PKMD_JOURNAL_SYSTEMD)
  target_compile_definitions(pkmd_journal_sink PRIVATE PKMD_HAVE_LIBSYSTEMD=1)
else()
  # Under systemd the messages then go to journald's stream on stderr ("<N>" priority prefixes,
  # one entry per line, no fields).
  target_compile_definitions(pkmd_journal_sink PRIVATE PKMD_HAVE_LIBSYSTEMD=0)
endif()
