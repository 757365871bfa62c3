# SPDX-License-Identifier: Apache-2.0
# pkmd_configure_units() and pkmd_configure_web_unit(): the units from their templates (*.in
# beside this file) with the given absolute paths filled in. Script-safe (only configure_file):
# used at configure time (tests/service, tests/web: the verify form) and at install time
# (install_units.cmake: the installed units, with the install-time prefix's paths).

# pkmd_configure_units(<outdir> <bindir> <libexecdir> <sysconfdir> <out-var>): write every unit
# into outdir with the given absolute paths filled in for the placeholders @PKMD_BINDIR@,
# @PKMD_LIBEXECDIR@, @PKMD_SYSCONFDIR@ of the templates (*.in); <out-var> receives the files.
function(pkmd_configure_units outdir bindir libexecdir sysconfdir out_var)
  set(templates pkmd.service.in pkm-plant.service.in pkmd-vcan.service.in)
  set(plain pkmd-rig.target)
  set(PKMD_BINDIR "${bindir}")
  set(PKMD_LIBEXECDIR "${libexecdir}")
  set(PKMD_SYSCONFDIR "${sysconfdir}")
  set(files)
  # pkmd.service: the machine's config; pkmd-rig.service (below): the rig's.
  set(PKMD_UNIT_NAME pkmd.service)
  set(PKMD_UNIT_ROLE "")
  set(PKMD_CONFIG_FILE pkmd.yaml)
  set(PKMD_UNIT_DESCRIPTION "pkmd hexapod motion-control daemon (2 kHz, CANopen CiA 402)")
  set(PKMD_UNIT_CONFLICTS pkmd-rig.service)
  set(PKMD_UNIT_PARTOF "")
  set(PKMD_UNIT_WANTEDBY multi-user.target)
  foreach(t IN LISTS templates)
    string(REGEX REPLACE "\\.in$" "" name "${t}")
    configure_file(${CMAKE_CURRENT_FUNCTION_LIST_DIR}/${t} ${outdir}/${name} @ONLY)
    list(APPEND files ${outdir}/${name})
  endforeach()
  set(PKMD_UNIT_NAME pkmd-rig.service)
  set(PKMD_UNIT_ROLE " on the test rig (vcan buses, pkm-plant)")
  set(PKMD_CONFIG_FILE pkmd-rig.yaml)
  set(PKMD_UNIT_DESCRIPTION "pkmd hexapod motion-control daemon on the test rig (vcan, pkm-plant)")
  set(PKMD_UNIT_CONFLICTS pkmd.service)
  set(PKMD_UNIT_PARTOF "PartOf=pkmd-rig.target")
  set(PKMD_UNIT_WANTEDBY pkmd-rig.target)
  configure_file(${CMAKE_CURRENT_FUNCTION_LIST_DIR}/pkmd.service.in ${outdir}/pkmd-rig.service @ONLY)
  list(APPEND files ${outdir}/pkmd-rig.service)
  foreach(f IN LISTS plain)
    configure_file(${CMAKE_CURRENT_FUNCTION_LIST_DIR}/${f} ${outdir}/${f} COPYONLY)
    list(APPEND files ${outdir}/${f})
  endforeach()
  set(${out_var} ${files} PARENT_SCOPE)
endfunction()

# pkmd_configure_web_unit(<outdir> <bindir> <assetsdir> <out-var>): pkm-web.service (the live web
# view, systemd/pkm-web.service.in) with @PKMD_BINDIR@ and @PKM_WEB_ASSETS@ (the page's files)
# filled in; <out-var> receives the file. Separate from pkmd_configure_units: its own binary
# and data directory.
function(pkmd_configure_web_unit outdir bindir assetsdir out_var)
  set(PKMD_BINDIR "${bindir}")
  set(PKM_WEB_ASSETS "${assetsdir}")
  configure_file(${CMAKE_CURRENT_FUNCTION_LIST_DIR}/pkm-web.service.in ${outdir}/pkm-web.service @ONLY)
  set(${out_var} ${outdir}/pkm-web.service PARENT_SCOPE)
endfunction()
