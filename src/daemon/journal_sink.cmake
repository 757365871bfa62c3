# SPDX-License-Identifier: Apache-2.0
# The daemon's log sinks (pkmd::journal_sink, include/pkmd/daemon/journal_sink.hpp): the systemd
# journal with structured fields under systemd (libsystemd's sd_journal_sendv), stderr otherwise.
# Included by src/daemon/CMakeLists.txt after sd_notify.cmake (whose pkmd_link_libsystemd() it
# uses); include_guard makes a second include a no-op.
include_guard(GLOBAL)

find_package(spdlog REQUIRED)
add_library(pkmd_journal_sink ${CMAKE_CURRENT_LIST_DIR}/journal_sink.cpp)
add_library(pkmd::journal_sink ALIAS pkmd_journal_sink)
target_include_directories(pkmd_journal_sink PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_LIST_DIR}/../../include> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_journal_sink PUBLIC spdlog::spdlog PRIVATE pkmd_warnings)
# Without libsystemd the messages go to journald's stream on stderr under systemd ("<N>" priority
# prefixes, one entry per line, no fields).
pkmd_link_libsystemd(pkmd_journal_sink)
