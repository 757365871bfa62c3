# SPDX-License-Identifier: Apache-2.0
# Install-time paths and the config files' installation, shared by the top CMakeLists.txt (the
# config under etc/pkmd), systemd/CMakeLists.txt (the units, which name those paths) and the
# install scripts they generate. Script-safe (no target, no cache): `cmake --install` includes it
# again at install time, where CMAKE_INSTALL_PREFIX is the prefix given there (--prefix P), not
# the configured one. So `cmake --install BUILD --prefix P` puts everything relative under P and
# the units name P's paths; DESTDIR stages the same paths without changing what the units say.

# pkmd_install_path(<out> <dir> [SYSCONF]): the absolute path of install directory <dir> for the
# current CMAKE_INSTALL_PREFIX, as install(DESTINATION <dir>) places it: absolute as it is,
# relative under the prefix. SYSCONF: GNUInstallDirs' rule for the system prefixes, applied at
# install time: with prefix / or /usr the configuration is in /<dir> (/etc), never /usr/etc,
# where nothing looks. (/opt/<pkg> stays <prefix>/etc, inside the prefix, unlike
# GNUInstallDirs' /etc/opt/<pkg>: an install under /opt must not write outside it.)
function(pkmd_install_path out dir)
  cmake_parse_arguments(A "SYSCONF" "" "" ${ARGN})
  if(IS_ABSOLUTE "${dir}")
    set(path "${dir}")
  else()
    string(REGEX REPLACE "/+$" "" prefix "${CMAKE_INSTALL_PREFIX}")
    if(A_SYSCONF AND (prefix STREQUAL "" OR prefix STREQUAL "/usr"))
      set(path "/${dir}")
    else()
      set(path "${prefix}/${dir}")
    endif()
  endif()
  set(${out} "${path}" PARENT_SCOPE)
endfunction()

# pkmd_install_config_file(<src> <dir> <name>): install time. Installs <src> as <dir>/<name>
# (DESTDIR prepended) unless something is there already: an operator's edited config is never
# overwritten, nor written through (a symlink, even a dangling one, is left as it is). When the
# existing file differs from <src>, the default goes beside it as <name>.default, and a message
# says so. Everything written is in install_manifest.txt (file(INSTALL) lists it in
# CMAKE_INSTALL_MANIFEST_FILES, a variable of this function's scope: passed up to the install
# script's, which writes the manifest).
function(pkmd_install_config_file src dir name)
  set(dest "$ENV{DESTDIR}${dir}/${name}")
  if(NOT EXISTS "${dest}" AND NOT IS_SYMLINK "${dest}")
    file(INSTALL "${src}" DESTINATION "${dir}" RENAME "${name}"
         PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
    set(CMAKE_INSTALL_MANIFEST_FILES "${CMAKE_INSTALL_MANIFEST_FILES}" PARENT_SCOPE)
    return()
  endif()
  if(NOT IS_SYMLINK "${dest}" AND NOT IS_DIRECTORY "${dest}")
    file(SHA256 "${src}" new)
    file(SHA256 "${dest}" old)
    if(new STREQUAL old)  # the default itself: "Up-to-date" (and in the manifest)
      file(INSTALL "${src}" DESTINATION "${dir}" RENAME "${name}"
           PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
      set(CMAKE_INSTALL_MANIFEST_FILES "${CMAKE_INSTALL_MANIFEST_FILES}" PARENT_SCOPE)
      return()
    endif()
  endif()
  set(default "${dest}.default")
  if(IS_DIRECTORY "${default}" AND NOT IS_SYMLINK "${default}")
    message(WARNING "pkmd: kept ${dest} (not the default); ${default} is a directory: the default is not installed")
    return()
  endif()
  # Replace, never write through, a symlink left at <name>.default.
  if(IS_SYMLINK "${default}")
    file(REMOVE "${default}")
  endif()
  file(INSTALL "${src}" DESTINATION "${dir}" RENAME "${name}.default"
       PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
  set(CMAKE_INSTALL_MANIFEST_FILES "${CMAKE_INSTALL_MANIFEST_FILES}" PARENT_SCOPE)
  message(STATUS "pkmd: kept ${dest} (it is not this version's default); "
                 "the default is installed beside it as ${name}.default")
endfunction()

# pkmd_install_config(<src> <subdir> <name> [COMPONENT <c>]): configure time. At install
# time, <src> is installed as <sysconfdir>/pkmd/<subdir>/<name> (<subdir> "." for none) by
# pkmd_install_config_file, <sysconfdir> as pkmd_install_path(SYSCONF) gives it for the
# install-time prefix.
function(pkmd_install_config src subdir name)
  cmake_parse_arguments(A "" "COMPONENT" "" ${ARGN})
  set(component)
  if(A_COMPONENT)
    set(component COMPONENT ${A_COMPONENT})
  endif()
  get_filename_component(src "${src}" ABSOLUTE)
  set(rel "${CMAKE_INSTALL_SYSCONFDIR}/pkmd")
  if(NOT subdir STREQUAL ".")
    string(APPEND rel "/${subdir}")
  endif()
  install(CODE "include(\"${CMAKE_CURRENT_FUNCTION_LIST_FILE}\")
pkmd_install_path(_pkmd_dir \"${rel}\" SYSCONF)
pkmd_install_config_file(\"${src}\" \"\${_pkmd_dir}\" \"${name}\")" ${component})
endfunction()
