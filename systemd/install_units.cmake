# SPDX-License-Identifier: Apache-2.0
# Install time (systemd/CMakeLists.txt's install(CODE)): the units, made now from their
# templates with the paths of this install's prefix (CMAKE_INSTALL_PREFIX here is --prefix P if
# given), so that they name where pkmd, vcan-setup, the config and pkm-web's page really are;
# then installed into the unit directory (DESTDIR prepended by file(INSTALL)). Expects the
# configured directories as _PKMD_BINDIR, _PKMD_LIBEXECDIR, _PKMD_SYSCONFDIR, _PKMD_DATADIR,
# _PKMD_UNITDIR (each relative to the prefix or absolute) and _PKMD_OUTDIR (a build directory
# for the generated files).
include(${CMAKE_CURRENT_LIST_DIR}/configure_units.cmake)
include(${CMAKE_CURRENT_LIST_DIR}/../cmake/install_config.cmake)

pkmd_install_path(_bindir "${_PKMD_BINDIR}")
pkmd_install_path(_libexecdir "${_PKMD_LIBEXECDIR}")
pkmd_install_path(_etcdir "${_PKMD_SYSCONFDIR}/pkmd" SYSCONF)
pkmd_install_path(_assetsdir "${_PKMD_DATADIR}/pkmd/web")
pkmd_install_path(_unitdir "${_PKMD_UNITDIR}")
# A fresh directory each time: no unit of an earlier prefix is installed by mistake.
file(REMOVE_RECURSE "${_PKMD_OUTDIR}")
pkmd_configure_units("${_PKMD_OUTDIR}" "${_bindir}" "${_libexecdir}" "${_etcdir}" _units)
pkmd_configure_web_unit("${_PKMD_OUTDIR}" "${_bindir}" "${_assetsdir}" _web_unit)
file(INSTALL ${_units} ${_web_unit} DESTINATION "${_unitdir}"
     PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
