# SPDX-License-Identifier: Apache-2.0
# The service: systemd units, the daemon's system user, the udev rule for /dev/cpu_dma_latency,
# the vcan helper of the test rig. The binaries (pkmd, pkmctl, pkm-plant) are installed by their
# own CMake, the config (etc/pkmd/pkmd.yaml) by the top CMakeLists.
#
#   cmake -S . -B build -DCMAKE_INSTALL_PREFIX=/usr && cmake --build build
#   cmake --install build                 # then: systemd-sysusers pkmd.conf; udevadm trigger;
#                                         # systemctl daemon-reload (see pkmd.service.in)
# Directories: PKMD_SYSTEMD_UNITDIR, PKMD_SYSUSERSDIR, PKMD_UDEV_RULESDIR, PKMD_LIBEXECDIR
# (units.cmake); relative ones are under the install prefix. Component "service".
include(${CMAKE_CURRENT_SOURCE_DIR}/units.cmake)

pkmd_configure_units(${CMAKE_CURRENT_BINARY_DIR}/units
  "${PKMD_UNIT_BINDIR}" "${PKMD_UNIT_LIBEXECDIR}" "${PKMD_UNIT_SYSCONFDIR}" pkmd_units)

install(FILES ${pkmd_units} DESTINATION ${PKMD_SYSTEMD_UNITDIR} COMPONENT service)
# pkm-web.service: the live web view (installed, not enabled).
pkmd_configure_web_unit(${CMAKE_CURRENT_BINARY_DIR}/units "${PKMD_UNIT_BINDIR}" "${PKM_WEB_UNIT_ASSETSDIR}" pkm_web_unit)
install(FILES ${pkm_web_unit} DESTINATION ${PKMD_SYSTEMD_UNITDIR} COMPONENT service)
install(FILES pkmd.sysusers DESTINATION ${PKMD_SYSUSERSDIR} RENAME pkmd.conf COMPONENT service)
install(FILES 60-pkmd.rules DESTINATION ${PKMD_UDEV_RULESDIR} COMPONENT service)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/vcan-setup DESTINATION ${PKMD_LIBEXECDIR} COMPONENT service)

# The service tests (tests/service) are normally added by tests/CMakeLists.txt's list of areas;
# until `service` is in that list, add them from here. A global property says whether they are.
get_property(_pkmd_service_tests GLOBAL PROPERTY PKMD_SERVICE_TESTS_ADDED)
if(PKMD_BUILD_TESTS AND NOT _pkmd_service_tests AND EXISTS ${PROJECT_SOURCE_DIR}/tests/service/CMakeLists.txt)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/service ${PROJECT_BINARY_DIR}/tests/service)
endif()
