# SPDX-License-Identifier: Apache-2.0
# CANopen floor: frame codecs, PDO layouts, the CiA 402 state machine, the master, the bus
# budget, and the motion core's drive bus over the master (canopen_drive_bus). Built on the
# drivers' frame and Transport interface (pkmd::drivers_api) and the DriveBus interface
# (pkmd::drive_bus, header-only); links no transport implementation and nothing of the model
# or dynamics.
set(PKMD_INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../include)

add_library(pkmd_canopen sdo.cpp sdo_server.cpp commissioning.cpp eds_lookup.cpp pdo.cpp cia402.cpp bus_config.cpp bus_budget.cpp master.cpp canopen_drive_bus.cpp)
add_library(pkmd::canopen ALIAS pkmd_canopen)
target_include_directories(pkmd_canopen PUBLIC
  $<BUILD_INTERFACE:${PKMD_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_canopen PUBLIC pkmd::drivers_api pkmd::drive_bus PRIVATE pkmd_warnings)

# The `can:` section of the YAML config, separate so that the cyclic code does not depend on
# yaml-cpp or on the model floor's YAML reader.
add_library(pkmd_canopen_yaml bus_config_yaml.cpp)
add_library(pkmd::canopen_yaml ALIAS pkmd_canopen_yaml)
target_link_libraries(pkmd_canopen_yaml PUBLIC pkmd_canopen yaml-cpp PRIVATE pkmd::model pkmd_canopen_eds pkmd_warnings)

# The drives' electronic data sheets (CiA 306 EDS, INI), read at start-up with libinih (in
# Debian; no pkg-config module needed beyond inih.pc). Separate so that the cyclic code does
# not link it.
find_package(PkgConfig REQUIRED)
pkg_check_modules(INIH REQUIRED IMPORTED_TARGET inih)
# The shipped EDS files compiled in (builtin_eds()): configure_file re-runs when they change.
set(PKMD_EDS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../config/eds)
file(READ ${PKMD_EDS_DIR}/pkmd-emulated-drive.eds PKMD_EDS_A)
file(READ ${PKMD_EDS_DIR}/pkmd-emulated-drive-b.eds PKMD_EDS_B)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
  ${PKMD_EDS_DIR}/pkmd-emulated-drive.eds ${PKMD_EDS_DIR}/pkmd-emulated-drive-b.eds)
configure_file(builtin_eds.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/builtin_eds.cpp @ONLY)
add_library(pkmd_canopen_eds eds.cpp ${CMAKE_CURRENT_BINARY_DIR}/builtin_eds.cpp)
add_library(pkmd::canopen_eds ALIAS pkmd_canopen_eds)
target_include_directories(pkmd_canopen_eds PUBLIC
  $<BUILD_INTERFACE:${PKMD_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_canopen_eds PUBLIC pkmd_canopen PRIVATE PkgConfig::INIH pkmd::model pkmd_warnings)
