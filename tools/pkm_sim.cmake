# SPDX-License-Identifier: Apache-2.0
add_executable(pkm-sim pkm_sim.cpp)
target_link_libraries(pkm-sim PRIVATE pkmd::sim pkmd::system pkmd_plot nlohmann_json::nlohmann_json CLI11::CLI11 pkmd_build_info pkmd_warnings)
install(TARGETS pkm-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
