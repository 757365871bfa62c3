# SPDX-License-Identifier: Apache-2.0
# Identification of the machine's dynamic parameters (pkm-identify): the regressor of the drive
# forces, the base parameters, the excitation trajectory, the recording reader and the
# estimation (weighted least squares, then the physically consistent solution with Ceres).
# Off the RT path throughout. Each source file is one header's implementation.
find_package(Ceres REQUIRED)
file(GLOB pkmd_identification_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(pkmd_identification ${pkmd_identification_sources})
add_library(pkmd::identification ALIAS pkmd_identification)
target_link_libraries(pkmd_identification PUBLIC pkmd::control pkmd::dynamics PRIVATE Ceres::ceres pkmd_warnings)
