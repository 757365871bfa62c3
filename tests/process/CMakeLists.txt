# SPDX-License-Identifier: Apache-2.0
# Process-level tests: each starts a real `pkmd` (embedded loopback default: emulated drives
# and the plant in-process, in lockstep with the loop) with a temp socket and a temp copy of
# config/palida.yaml, and drives it through the real `pkmctl` and, for input pkmctl never
# sends, a raw Unix socket. Every wait is bounded; no wall-clock performance assertions (this
# kernel is not PREEMPT_RT and the machine is shared).
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
pkmd_add_test(pkmd_process_tests
  SOURCES motion_test.cpp reload_test.cpp shutdown_test.cpp requests_test.cpp socket_security_test.cpp
          fault_test.cpp recording_test.cpp hostile_test.cpp motion_requests_test.cpp drives_test.cpp
          identification_test.cpp telemetry_test.cpp watch_test.cpp signals_test.cpp
  LIBS pkmd::daemon_protocol pkmd::test_temp_dir nlohmann_json::nlohmann_json yaml-cpp Threads::Threads
  LABELS unit process)
# drives_test reads the drives' identity from the emulated drive's EDS (not from the config)
# and their heartbeat periods from the config (yaml-cpp).
target_compile_definitions(pkmd_process_tests PRIVATE
  PKMD_BIN="$<TARGET_FILE:pkmd>" PKMCTL_BIN="$<TARGET_FILE:pkmctl>" PKM_SIM_BIN="$<TARGET_FILE:pkm-sim>"
  PKM_IDENTIFY_BIN="$<TARGET_FILE:pkm-identify>"
  PKMD_CONFIG="${PROJECT_SOURCE_DIR}/config/palida.yaml"
  PKMD_EDS_DIR="${PROJECT_SOURCE_DIR}/config/eds")
add_dependencies(pkmd_process_tests pkmd pkmctl pkm-sim pkm-identify)

# The config file and the command line: start-up refusals and `pkmd --check` (and pkm-model's
# reading of a config), each through the real binary.
pkmd_add_test(pkmd_config_process_tests SOURCES config_test.cpp
  LIBS pkmd::daemon_protocol pkmd::test_temp_dir nlohmann_json::nlohmann_json Threads::Threads LABELS unit process)
target_compile_definitions(pkmd_config_process_tests PRIVATE
  PKMD_BIN="$<TARGET_FILE:pkmd>" PKMCTL_BIN="$<TARGET_FILE:pkmctl>" PKM_MODEL_BIN="$<TARGET_FILE:pkm-model>"
  PKMD_CONFIG="${PROJECT_SOURCE_DIR}/config/palida.yaml")
add_dependencies(pkmd_config_process_tests pkmd pkmctl pkm-model)
