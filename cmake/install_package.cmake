# SPDX-License-Identifier: Apache-2.0
# The installable package of the public floors (component "development"): their headers,
# static libraries and an exported CMake package, so that another program can
#   find_package(pkmd 0.1 REQUIRED)  target_link_libraries(app PRIVATE pkmd::dynamics)
# The daemon's own floors (CANopen, drivers, core, daemon, simulation) are not part of it.
include(CMakePackageConfigHelpers)
set(pkmd_public_floors common model kinematics dynamics control)
foreach(floor ${pkmd_public_floors})
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/pkmd/${floor} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/pkmd
          COMPONENT development)
endforeach()
foreach(t model kinematics dynamics control)
  set_target_properties(pkmd_${t} PROPERTIES EXPORT_NAME ${t})
endforeach()
# pkmd_warnings only appears as $<LINK_ONLY:...> of the static libraries (no flags reach a
# consumer), but an exported target must name every target it links.
install(TARGETS pkmd_model pkmd_kinematics pkmd_dynamics pkmd_control pkmd_warnings EXPORT pkmdTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT development
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(pkmd_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/pkmd)
install(EXPORT pkmdTargets NAMESPACE pkmd:: DESTINATION ${pkmd_cmake_dir} COMPONENT development)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/pkmdConfig.cmake.in
  ${PROJECT_BINARY_DIR}/pkmdConfig.cmake INSTALL_DESTINATION ${pkmd_cmake_dir})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/pkmdConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/pkmdConfig.cmake ${PROJECT_BINARY_DIR}/pkmdConfigVersion.cmake
        DESTINATION ${pkmd_cmake_dir} COMPONENT development)
