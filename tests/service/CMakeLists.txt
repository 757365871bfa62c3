# SPDX-License-Identifier: Apache-2.0
# service area: the systemd units (systemd-analyze verify, security exposure), the install
# layout, the sysusers file, the scripts (vcan-setup, vcan-test), and the sd_notify wrapper.
# Labels: service (all), unit (the C++ test), install.
set_property(GLOBAL PROPERTY PKMD_SERVICE_TESTS_ADDED ON)

# Also when this directory is added from systemd/CMakeLists.txt (outside tests/, where
# tests/CMakeLists.txt's imported GTest targets are not visible).
find_package(GTest REQUIRED)
include(GoogleTest)
include(${PROJECT_SOURCE_DIR}/systemd/units.cmake)
if(NOT TARGET pkmd::sd_notify)
  include(${PROJECT_SOURCE_DIR}/src/daemon/sd_notify.cmake)
endif()

# sd_notify wrapper against a notification socket of the test's own.
pkmd_add_test(service_sd_notify_tests SOURCES sd_notify_test.cpp LIBS pkmd::sd_notify LABELS unit service)

# The units in their verify form: the installed templates, with the executables they name
# pointed at files that exist here (systemd-analyze verify checks that ExecStart's executable
# exists; it does not run it): pkmd, pkm-plant and pkmctl (ExecReload=) -> /bin/true, vcan-setup ->
# the source script.
find_program(PKMD_TRUE_EXE true PATHS /bin /usr/bin REQUIRED)
set(verify_dir ${CMAKE_CURRENT_BINARY_DIR}/verify)
file(MAKE_DIRECTORY ${verify_dir}/bin ${verify_dir}/libexec)
foreach(exe pkmd pkm-plant pkmctl)
  file(CREATE_LINK ${PKMD_TRUE_EXE} ${verify_dir}/bin/${exe} SYMBOLIC)
endforeach()
file(CREATE_LINK ${PROJECT_SOURCE_DIR}/scripts/vcan-setup ${verify_dir}/libexec/vcan-setup SYMBOLIC)
pkmd_configure_units(${verify_dir}/units ${verify_dir}/bin ${verify_dir}/libexec
  ${PROJECT_SOURCE_DIR}/config verify_units)

find_program(PKMD_SYSTEMD_ANALYZE systemd-analyze)
find_program(PKMD_SYSTEMD_SYSUSERS systemd-sysusers)
if(NOT PKMD_SYSTEMD_ANALYZE)
  set(PKMD_SYSTEMD_ANALYZE "")
endif()
if(NOT PKMD_SYSTEMD_SYSUSERS)
  set(PKMD_SYSTEMD_SYSUSERS "")
endif()

add_test(NAME service.units_verify
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/verify_units.sh "${PKMD_SYSTEMD_ANALYZE}" ${verify_units})
add_test(NAME service.sysusers
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/sysusers_test.sh "${PKMD_SYSTEMD_SYSUSERS}"
          ${PROJECT_SOURCE_DIR}/systemd/pkmd.sysusers)
# Installs the whole build tree into temporary prefixes (--prefix P alone: nothing outside P;
# DESTDIR with prefix /usr) and an operator's edited config survives a second install: needs
# everything built (as after scripts/setup). The directories as configured.
add_test(NAME service.install
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR}
          ${PROJECT_SOURCE_DIR} ${PKMD_SYSTEMD_UNITDIR} ${PKMD_SYSUSERSDIR} ${PKMD_UDEV_RULESDIR}
          ${PKMD_LIBEXECDIR} ${CMAKE_INSTALL_SYSCONFDIR} ${CMAKE_INSTALL_BINDIR} ${CMAKE_INSTALL_DATADIR})
add_test(NAME service.scripts COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/scripts_test.sh ${PROJECT_SOURCE_DIR})

set_tests_properties(service.units_verify service.sysusers PROPERTIES
  LABELS "service" SKIP_RETURN_CODE 77 TIMEOUT 60)
# RESOURCE_LOCK: cmake --install of the whole tree writes BUILD/install_manifest.txt, which the
# test reads; another whole-tree install at the same time would write it too.
set_tests_properties(service.install PROPERTIES LABELS "service;install" TIMEOUT 120
                     RESOURCE_LOCK pkmd_install_manifest)
set_tests_properties(service.scripts PROPERTIES LABELS "service" TIMEOUT 60)
