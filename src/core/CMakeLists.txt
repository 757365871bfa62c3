# SPDX-License-Identifier: Apache-2.0
# The drive-bus interface (header-only, no dependency): what the cycle reads from and writes to
# the drives. Bus implementations (the CANopen adapter in the canopen floor) link it; so does
# the core, which links no bus.
add_library(pkmd_drive_bus INTERFACE)
add_library(pkmd::drive_bus ALIAS pkmd_drive_bus)
target_include_directories(pkmd_drive_bus INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)

# The machine's cycle: drive bus + controller + machine state machine (what the RT thread runs).
add_library(pkmd_core motion_core.cpp faults.cpp)
add_library(pkmd::core ALIAS pkmd_core)
target_link_libraries(pkmd_core PUBLIC pkmd::control pkmd::drive_bus PRIVATE pkmd_warnings)
