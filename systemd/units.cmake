# SPDX-License-Identifier: Apache-2.0
# The service files' install directories (cache variables) and, from configure_units.cmake,
# pkmd_configure_units(), shared by systemd/CMakeLists.txt (the installed units) and
# tests/service, tests/web (the same templates, with paths that exist on the build machine, for
# systemd-analyze verify). Either may include it first, and both do: it only sets cache
# variables (kept once set), plain variables of the including directory and functions, so
# including it again is harmless.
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

include(${CMAKE_CURRENT_LIST_DIR}/configure_units.cmake)
include(${CMAKE_CURRENT_LIST_DIR}/../cmake/install_config.cmake)

# Where the units say the files are for an install with the configured prefix (`cmake
# --install BUILD` without --prefix). The installed units themselves are made at install time
# (systemd/CMakeLists.txt, install_units.cmake), for the prefix given there.
pkmd_install_path(PKMD_UNIT_BINDIR "${CMAKE_INSTALL_BINDIR}")
pkmd_install_path(PKMD_UNIT_LIBEXECDIR "${PKMD_LIBEXECDIR}")
pkmd_install_path(PKMD_UNIT_SYSCONFDIR "${CMAKE_INSTALL_SYSCONFDIR}/pkmd" SYSCONF)
pkmd_install_path(PKM_WEB_UNIT_ASSETSDIR "${CMAKE_INSTALL_DATADIR}/pkmd/web")
