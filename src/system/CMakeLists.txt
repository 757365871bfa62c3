# SPDX-License-Identifier: Apache-2.0
# The whole configuration file, composed from every floor's section parser.
add_library(pkmd_system system_config.cpp)
add_library(pkmd::system ALIAS pkmd_system)
target_link_libraries(pkmd_system PUBLIC pkmd::control pkmd::core pkmd::sim pkmd::canopen PRIVATE pkmd::canopen_yaml yaml-cpp pkmd_warnings)
