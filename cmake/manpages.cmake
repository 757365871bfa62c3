# SPDX-License-Identifier: Apache-2.0
# Man pages (section 1) of every executable, made by help2man from its own --help and --version
# at build time, so that a page cannot drift from the program. -DPKMD_MAN_PAGES=ON (the Debian
# package does); off by default: the main build does not need help2man. Installed to
# share/man/man1 with the programs. cmake/help2man.cmake is the per-page step.
option(PKMD_MAN_PAGES "Generate and install man pages with help2man" OFF)
if(NOT PKMD_MAN_PAGES OR PKMD_FUZZ)
  return()
endif()
find_program(PKMD_HELP2MAN help2man)
if(NOT PKMD_HELP2MAN)
  message(FATAL_ERROR "PKMD_MAN_PAGES=ON needs help2man (apt-get install help2man)")
endif()

# Each executable and the one-line description of its NAME section.
set(_pkmd_man_pages
  "pkmd|hexapod motion-control daemon (2 kHz, CANopen CiA 402 drives)"
  "pkmctl|control client of pkmd (its control socket)"
  "pkm-plant|emulated drives and plant on CAN buses, the test rig of pkmd"
  "pkm-sim|closed-loop simulation of the hexapod and its controller"
  "pkm-model|the hexapod's model: mass matrix, inverse dynamics, operation counts"
  "pkm-report|error tables and figures from pkmd's recordings"
  "pkm-identify|identification of the hexapod's dynamic parameters"
  "pkm-web|live web view of pkmd")
set(_pkmd_man_outputs)
foreach(entry IN LISTS _pkmd_man_pages)
  string(REPLACE "|" ";" entry "${entry}")
  list(GET entry 0 exe)
  list(GET entry 1 description)
  if(NOT TARGET ${exe})
    continue()
  endif()
  set(out ${CMAKE_BINARY_DIR}/man/${exe}.1)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DHELP2MAN=${PKMD_HELP2MAN} -DEXE=$<TARGET_FILE:${exe}> -DNAME=${exe}
            "-DDESCRIPTION=${description}" -DVERSION=${PROJECT_VERSION} -DOUT=${out}
            -DPREFIX=${CMAKE_INSTALL_PREFIX} -DBINDIR=${CMAKE_INSTALL_BINDIR}
            -DSYSCONFDIR=${CMAKE_INSTALL_SYSCONFDIR}
            -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR}
            -DINCLUDE=${CMAKE_CURRENT_LIST_DIR}/man-common.h2m -P ${CMAKE_CURRENT_LIST_DIR}/help2man.cmake
    DEPENDS ${exe} ${CMAKE_CURRENT_LIST_DIR}/help2man.cmake ${CMAKE_CURRENT_LIST_DIR}/man-common.h2m
    COMMENT "help2man ${exe}.1" VERBATIM)
  list(APPEND _pkmd_man_outputs ${out})
endforeach()
add_custom_target(pkmd_man_pages ALL DEPENDS ${_pkmd_man_outputs})
install(FILES ${_pkmd_man_outputs} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
