# SPDX-License-Identifier: Apache-2.0
# The service files' install directories and pkmd_configure_units(), shared by
# systemd/CMakeLists.txt (the installed units) and tests/service (the same templates, with
# paths that exist on the build machine, for systemd-analyze verify). Either may include it
# first, and both do: it only sets cache variables (kept once set), plain variables of the
# including directory and functions, so including it again is harmless.
include(GNUInstallDirs)

# A directory that pkg-config reports (e.g. systemd's systemdsystemunitdir = /lib/systemd/system),
# made relative to the package's own prefix (/usr) or rootprefix (""), so that it lands under
# CMAKE_INSTALL_PREFIX: `cmake --install --prefix /tmp/x` must never write to the live /lib.
# `fallback` when pkg-config or the variable is missing.
function(_pkmd_relative_pkg_dir out pkg var fallback)
  set(dir "${fallback}")
  find_package(PkgConfig QUIET)
  if(PKG_CONFIG_FOUND)
    pkg_get_variable(abs ${pkg} ${var})
    if(abs)
      pkg_get_variable(prefix ${pkg} prefix)
      pkg_get_variable(rootprefix ${pkg} rootprefix)
      foreach(p "${prefix}/" "${rootprefix}/")
        string(LENGTH "${p}" n)
        string(SUBSTRING "${abs}" 0 ${n} head)
        if(head STREQUAL p)
          string(SUBSTRING "${abs}" ${n} -1 dir)
          break()
        endif()
      endforeach()
    endif()
  endif()
  set(${out} "${dir}" PARENT_SCOPE)
endfunction()

_pkmd_relative_pkg_dir(_unitdir systemd systemdsystemunitdir lib/systemd/system)
_pkmd_relative_pkg_dir(_sysusersdir systemd sysusersdir lib/sysusers.d)
_pkmd_relative_pkg_dir(_udevdir udev udevdir lib/udev)
set(PKMD_SYSTEMD_UNITDIR "${_unitdir}" CACHE STRING
  "systemd system units; relative: under CMAKE_INSTALL_PREFIX (default from pkg-config systemd's systemdsystemunitdir)")
set(PKMD_SYSUSERSDIR "${_sysusersdir}" CACHE STRING
  "sysusers.d files; relative: under CMAKE_INSTALL_PREFIX (default from pkg-config systemd's sysusersdir)")
set(PKMD_UDEV_RULESDIR "${_udevdir}/rules.d" CACHE STRING
  "udev rules; relative: under CMAKE_INSTALL_PREFIX")
set(PKMD_LIBEXECDIR "${CMAKE_INSTALL_LIBEXECDIR}/pkmd" CACHE STRING
  "helper scripts (vcan-setup); relative: under CMAKE_INSTALL_PREFIX")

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

# Where the installed units say the files are: the configure-time prefix. `cmake --install
# --prefix P` relocates the files but not these paths written into them; configure with
# -DCMAKE_INSTALL_PREFIX=/usr for a system install (then sysconfdir is /etc).
set(PKMD_UNIT_BINDIR "${CMAKE_INSTALL_FULL_BINDIR}")
if(IS_ABSOLUTE "${PKMD_LIBEXECDIR}")
  set(PKMD_UNIT_LIBEXECDIR "${PKMD_LIBEXECDIR}")
else()
  set(PKMD_UNIT_LIBEXECDIR "${CMAKE_INSTALL_PREFIX}/${PKMD_LIBEXECDIR}")
endif()
set(PKMD_UNIT_SYSCONFDIR "${CMAKE_INSTALL_FULL_SYSCONFDIR}/pkmd")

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
set(PKM_WEB_UNIT_ASSETSDIR "${CMAKE_INSTALL_FULL_DATADIR}/pkmd/web")
