# SPDX-License-Identifier: Apache-2.0
add_library(pkmd_kinematics kinematics.cpp)
add_library(pkmd::kinematics ALIAS pkmd_kinematics)
target_link_libraries(pkmd_kinematics PUBLIC pkmd::model PRIVATE pkmd_warnings)
