# SPDX-License-Identifier: Apache-2.0
# CANopen floor tests: one source file per header. Codec and configuration tests share one
# executable to keep the build short on two cores; the master and the allocation test (whose
# binary gets the counting operator new/malloc of pkmd::test_support) have their own.
pkmd_add_test(canopen_unit_tests
  SOURCES cob_id_test.cpp nmt_test.cpp sync_test.cpp emcy_test.cpp
          heartbeat_test.cpp sdo_test.cpp sdo_server_test.cpp pdo_test.cpp cia402_test.cpp bus_config_test.cpp
          bus_budget_test.cpp canopen_drive_bus_test.cpp
  LIBS pkmd::canopen)
pkmd_add_test(canopen_master_tests SOURCES master_test.cpp LIBS pkmd::canopen pkmd::drivers pkmd::sim)
pkmd_add_test(canopen_no_alloc_tests SOURCES master_no_alloc_test.cpp LIBS pkmd::canopen pkmd::drivers pkmd::sim pkmd::test_support)
pkmd_add_test(canopen_yaml_tests SOURCES bus_config_yaml_test.cpp LIBS pkmd::canopen_yaml pkmd::model pkmd::test_temp_dir)
target_compile_definitions(canopen_yaml_tests PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pkmd_add_test(canopen_eds_tests SOURCES eds_test.cpp commissioning_test.cpp LIBS pkmd::canopen_eds pkmd::test_temp_dir)
