# SPDX-License-Identifier: Apache-2.0
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)

# --version, the install layout, the default files (cmake/build_info.cmake): every tool links it.
include(${PROJECT_SOURCE_DIR}/cmake/build_info.cmake)
pkmd_add_build_info(pkmd_build_info default_paths.cpp)
target_include_directories(pkmd_build_info PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The executables of the build tree take the source tree's defaults (config/palida.yaml, web/).
if(CMAKE_RUNTIME_OUTPUT_DIRECTORY)
  pkmd_build_tree_marker(${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
else()
  pkmd_build_tree_marker(${CMAKE_CURRENT_BINARY_DIR})
endif()

add_library(pkmd_plot STATIC plot.cpp)
target_link_libraries(pkmd_plot PUBLIC pkmd::model PRIVATE pkmd_warnings)
target_include_directories(pkmd_plot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

add_executable(pkm-model pkm_model.cpp)
target_link_libraries(pkm-model PRIVATE pkmd::dynamics pkmd::model pkmd_plot nlohmann_json::nlohmann_json CLI11::CLI11 pkmd_build_info pkmd_warnings)
install(TARGETS pkm-model RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

foreach(tool pkm-sim pkm-plant)
  string(REPLACE "-" "_" src ${tool})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${src}.cpp)
    include(${CMAKE_CURRENT_SOURCE_DIR}/${src}.cmake OPTIONAL)
  endif()
endforeach()

add_executable(pkmd pkmd.cpp)
target_link_libraries(pkmd PRIVATE pkmd::daemon CLI11::CLI11 pkmd_build_info pkmd_warnings)
install(TARGETS pkmd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# pkmctl: the control-socket client; links only the protocol (no model, no RT floor).
add_executable(pkmctl pkmctl.cpp)
target_link_libraries(pkmctl PRIVATE pkmd::daemon_protocol nlohmann_json::nlohmann_json CLI11::CLI11 pkmd_build_info pkmd_warnings)
install(TARGETS pkmctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(pkm-report pkm_report.cpp)
target_link_libraries(pkm-report PRIVATE pkmd_plot pkmd::control nlohmann_json::nlohmann_json CLI11::CLI11 pkmd_build_info pkmd_warnings)
install(TARGETS pkm-report RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# pkm-identify: the dynamic parameters from the machine's own motion (one file per subcommand).
file(GLOB pkm_identify_commands CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/identify_*.cpp)
add_executable(pkm-identify pkm_identify.cpp ${pkm_identify_commands})
target_link_libraries(pkm-identify PRIVATE pkmd::identification pkmd::system pkmd::sim pkmd_plot nlohmann_json::nlohmann_json
                                           CLI11::CLI11 pkmd_build_info pkmd_warnings)
install(TARGETS pkm-identify RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# pkm-web: the live view (a separate process; talks to pkmd over the control socket only).
include(${CMAKE_CURRENT_SOURCE_DIR}/pkm_web.cmake OPTIONAL)
