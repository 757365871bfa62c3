# SPDX-License-Identifier: Apache-2.0
# The brute-force oracle: 19 body poses from geometry, derivatives by finite differences.
# Independent of pkmd::kinematics and pkmd::dynamics on purpose: it links the model only.
add_library(pkmd_oracle STATIC brute_force.cpp)
add_library(pkmd::oracle ALIAS pkmd_oracle)
target_include_directories(pkmd_oracle PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(pkmd_oracle PUBLIC pkmd::model Eigen3::Eigen PRIVATE pkmd_warnings)

pkmd_add_test(oracle_brute_force_test SOURCES brute_force_test.cpp LIBS pkmd::oracle)
