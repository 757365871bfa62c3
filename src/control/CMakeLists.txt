# SPDX-License-Identifier: Apache-2.0
# Control floor: trajectory generation (this list) and the per-cycle controller. Extend
# PKMD_CONTROL_SOURCES for further files of the floor; controller.cpp joins when present.
set(PKMD_CONTROL_SOURCES
  trajectory.cpp
  jerk_limited.cpp
  point_to_point.cpp
  benchmark_circle.cpp
  trajectory_file.cpp
  motion_check.cpp)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/controller.cpp)
  list(APPEND PKMD_CONTROL_SOURCES controller.cpp gain_design.cpp controller_config.cpp)
endif()
add_library(pkmd_control ${PKMD_CONTROL_SOURCES})
add_library(pkmd::control ALIAS pkmd_control)
target_link_libraries(pkmd_control PUBLIC pkmd::kinematics pkmd::dynamics PRIVATE yaml-cpp pkmd_warnings)
