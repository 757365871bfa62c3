# SPDX-License-Identifier: Apache-2.0
add_executable(pkm-plant pkm_plant.cpp)
target_link_libraries(pkm-plant PRIVATE pkmd::sim pkmd::core pkmd::system pkmd_plot nlohmann_json::nlohmann_json CLI11::CLI11
                                        pkmd_build_info pkmd_warnings)
install(TARGETS pkm-plant RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
