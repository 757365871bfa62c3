# SPDX-License-Identifier: Apache-2.0
# Daemon floor: the supervisor side of pkmd. Libraries, each as small as its users need:
#   pkmd::daemon_protocol  the control-socket wire format and its line client (nlohmann-json
#                          only: the fuzz target and pkmctl link it without the model or the
#                          RT floor)
#   pkmd::daemon_server    the Unix-socket server that frames, authorises and answers requests
# Further daemon libraries (supervisor, recorder, ...) join below.
find_package(nlohmann_json 3 REQUIRED)
set(PKMD_INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../include)

add_library(pkmd_daemon_protocol protocol.cpp line_client.cpp sandbox_hint.cpp)
add_library(pkmd::daemon_protocol ALIAS pkmd_daemon_protocol)
target_include_directories(pkmd_daemon_protocol PUBLIC
  $<BUILD_INTERFACE:${PKMD_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_daemon_protocol PUBLIC nlohmann_json::nlohmann_json PRIVATE pkmd_warnings)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/control_server.cpp)
  add_library(pkmd_daemon_server control_server.cpp)
  add_library(pkmd::daemon_server ALIAS pkmd_daemon_server)
  target_link_libraries(pkmd_daemon_server PUBLIC pkmd::daemon_protocol PRIVATE pkmd_warnings)
endif()

# The daemon itself (supervisor + RT loop wiring; bus_setup.cpp builds the field bus) and its
# sd_notify wrapper.
include(${CMAKE_CURRENT_SOURCE_DIR}/sd_notify.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/journal_sink.cmake)
find_package(spdlog REQUIRED)
add_library(pkmd_daemon daemon.cpp request_policy.cpp motion_plan.cpp record_requests.cpp rt_side.cpp bus_setup.cpp recorder.cpp
  telemetry_stream.cpp flight_recorder.cpp
  check_config.cpp drive_diagnostics.cpp)
add_library(pkmd::daemon ALIAS pkmd_daemon)
target_link_libraries(pkmd_daemon PUBLIC pkmd::core pkmd::sim pkmd::system pkmd::rt pkmd::daemon_server pkmd::sd_notify
  PRIVATE pkmd::drivers pkmd::journal_sink spdlog::spdlog Threads::Threads pkmd_warnings)
