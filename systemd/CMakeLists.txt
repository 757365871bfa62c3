# SPDX-License-Identifier: Apache-2.0
# The service: systemd units, the daemon's system user, the udev rule for /dev/cpu_dma_latency,
# the vcan helper of the test rig. The binaries (pkmd, pkmctl, pkm-plant) are installed by their
# own CMake, the config (etc/pkmd/pkmd.yaml) by the top CMakeLists.
#
#   cmake -S . -B build -DCMAKE_INSTALL_PREFIX=/usr && cmake --build build
#   cmake --install build                 # then: systemd-sysusers pkmd.conf; udevadm trigger;
#                                         # systemctl daemon-reload (see pkmd.service.in)
# Directories: PKMD_SYSTEMD_UNITDIR, PKMD_SYSUSERSDIR, PKMD_UDEV_RULESDIR, PKMD_LIBEXECDIR
# (units.cmake); relative ones are under the install prefix (the one given to cmake --install,
# --prefix P, if any), absolute ones as they are (DESTDIR prepended). Component "service".
include(${CMAKE_CURRENT_SOURCE_DIR}/units.cmake)

# The units are made at install time (install_units.cmake), for the prefix given then: `cmake
# --install BUILD --prefix P` installs units that name P/bin/pkmd, P/etc/pkmd/pkmd.yaml, ...
# (and with prefix /usr: /usr/bin/pkmd, /etc/pkmd/pkmd.yaml). pkm-web.service (the live web
# view) is installed with them, not enabled.
install(CODE "set(_PKMD_BINDIR \"${CMAKE_INSTALL_BINDIR}\")
set(_PKMD_LIBEXECDIR \"${PKMD_LIBEXECDIR}\")
set(_PKMD_SYSCONFDIR \"${CMAKE_INSTALL_SYSCONFDIR}\")
set(_PKMD_DATADIR \"${CMAKE_INSTALL_DATADIR}\")
set(_PKMD_UNITDIR \"${PKMD_SYSTEMD_UNITDIR}\")
set(_PKMD_OUTDIR \"${CMAKE_CURRENT_BINARY_DIR}/units-installed\")
include(\"${CMAKE_CURRENT_SOURCE_DIR}/install_units.cmake\")" COMPONENT service)
install(FILES pkmd.sysusers DESTINATION ${PKMD_SYSUSERSDIR} RENAME pkmd.conf COMPONENT service)
install(FILES 60-pkmd.rules DESTINATION ${PKMD_UDEV_RULESDIR} COMPONENT service)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/vcan-setup DESTINATION ${PKMD_LIBEXECDIR} COMPONENT service)

# The service tests (tests/service) are normally added by tests/CMakeLists.txt's list of areas;
# until `service` is in that list, add them from here. A global property says whether they are.
get_property(_pkmd_service_tests GLOBAL PROPERTY PKMD_SERVICE_TESTS_ADDED)
if(PKMD_BUILD_TESTS AND NOT _pkmd_service_tests AND EXISTS ${PROJECT_SOURCE_DIR}/tests/service/CMakeLists.txt)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/service ${PROJECT_BINARY_DIR}/tests/service)
endif()
