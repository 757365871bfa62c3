# SPDX-License-Identifier: Apache-2.0
add_library(pkmd_dynamics dynamics.cpp actuator_space.cpp opcount_report.cpp)
add_library(pkmd::dynamics ALIAS pkmd_dynamics)
target_link_libraries(pkmd_dynamics PUBLIC pkmd::kinematics PRIVATE pkmd_warnings)
