# SPDX-License-Identifier: Apache-2.0
# Daemon floor tests: the protocol (pure), its line client (against a socket of the test), the
# control server (sockets in a temp dir, the server on a thread of the test), pkmctl end to end
# (the binary against an in-process server).
find_package(nlohmann_json 3 REQUIRED)
pkmd_add_test(daemon_protocol_tests SOURCES protocol_test.cpp LIBS pkmd::daemon_protocol LABELS unit daemon)
pkmd_add_test(daemon_line_client_tests SOURCES line_client_test.cpp LIBS pkmd::daemon_server pkmd::test_temp_dir Threads::Threads LABELS unit daemon)
pkmd_add_test(daemon_server_tests SOURCES control_server_test.cpp LIBS pkmd::daemon_server pkmd::test_temp_dir Threads::Threads LABELS unit daemon)
pkmd_add_test(daemon_pkmctl_tests SOURCES pkmctl_test.cpp LIBS pkmd::daemon_server pkmd::test_temp_dir Threads::Threads LABELS unit daemon tools)
target_compile_definitions(daemon_pkmctl_tests PRIVATE PKMCTL="$<TARGET_FILE:pkmctl>")
add_dependencies(daemon_pkmctl_tests pkmctl)
pkmd_add_test(daemon_sandbox_hint_tests SOURCES sandbox_hint_test.cpp LIBS pkmd::daemon_protocol LABELS unit daemon)
pkmd_add_test(daemon_recorder_tests SOURCES recorder_test.cpp LIBS pkmd::daemon pkmd::daemon_server pkmd::test_temp_dir LABELS unit daemon)
pkmd_add_test(daemon_error_window_tests SOURCES error_window_test.cpp LIBS pkmd::daemon_protocol LABELS unit daemon)
pkmd_add_test(daemon_request_policy_tests SOURCES request_policy_test.cpp LIBS pkmd::daemon LABELS unit daemon)
pkmd_add_test(daemon_motion_plan_tests SOURCES motion_plan_test.cpp LIBS pkmd::daemon pkmd::daemon_server pkmd::test_temp_dir LABELS unit daemon)
pkmd_add_test(daemon_record_requests_tests SOURCES record_requests_test.cpp LIBS pkmd::daemon pkmd::daemon_server pkmd::test_temp_dir LABELS unit daemon)
# The drives' status published by the RT side for `pkmctl drives` and the reply built from it.
pkmd_add_test(daemon_drive_diagnostics_tests SOURCES drive_diagnostics_test.cpp
  LIBS pkmd::daemon pkmd::test_support pkmd::test_locks Threads::Threads LABELS unit daemon)
target_compile_definitions(daemon_drive_diagnostics_tests PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pkmd_add_test(daemon_bus_setup_tests SOURCES bus_setup_test.cpp LIBS pkmd::daemon LABELS unit daemon)
target_compile_definitions(daemon_bus_setup_tests PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The RT side's loop and cycle (rt_side.hpp) over the in-process plant and over a fake bus.
pkmd_add_test(rt_side_test SOURCES rt_side_test.cpp LIBS pkmd::daemon pkmd::test_support pkmd::test_locks pkmd::test_fake_bus pkmd::drivers
  LABELS unit loop)
target_compile_definitions(rt_side_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# pkmctl watch: its view of the telemetry stream (tools/watch_view.hpp) from the lines pkmd's own
# builders make, and the binary against a fake pkmd, on a pipe and on a pseudo-terminal.
pkmd_add_test(daemon_pkmctl_watch_tests SOURCES pkmctl_watch_test.cpp LIBS pkmd::daemon pkmd::test_temp_dir Threads::Threads
  LABELS unit daemon tools)
target_include_directories(daemon_pkmctl_watch_tests PRIVATE ${PROJECT_SOURCE_DIR}/tools)
target_compile_definitions(daemon_pkmctl_watch_tests PRIVATE PKMCTL="$<TARGET_FILE:pkmctl>")
add_dependencies(daemon_pkmctl_watch_tests pkmctl)
# The telemetry stream: the server's side (bounded queues, decimation), its lines, the flight recorder.
pkmd_add_test(daemon_server_stream_tests SOURCES control_server_stream_test.cpp LIBS pkmd::daemon_server pkmd::test_temp_dir Threads::Threads LABELS unit daemon)
pkmd_add_test(daemon_telemetry_stream_tests SOURCES telemetry_stream_test.cpp LIBS pkmd::daemon LABELS unit daemon)
pkmd_add_test(daemon_flight_recorder_tests SOURCES flight_recorder_test.cpp LIBS pkmd::daemon pkmd::test_temp_dir LABELS unit daemon)
