# SPDX-License-Identifier: Apache-2.0
add_library(pkmd_model machine.cpp model.cpp config.cpp yaml_reader.cpp yaml_diff.cpp regular_file.cpp)
add_library(pkmd::model ALIAS pkmd_model)
target_include_directories(pkmd_model PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_model PUBLIC Eigen3::Eigen yaml-cpp PRIVATE pkmd_warnings)  # yaml-cpp: its types are in yaml_reader.hpp
target_compile_definitions(pkmd_model PUBLIC EIGEN_MPL2_ONLY)
