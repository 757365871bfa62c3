# SPDX-License-Identifier: Apache-2.0
# What the executables say of themselves (include/pkmd/build_info.hpp): the project version
# (with -DPKMD_VERSION_SUFFIX, e.g. the Debian revision), the git commit when built from a
# checkout, and the install layout they find their default files by (tools/default_paths.hpp:
# the install prefix from their own location, then the files by cmake/install_config.cmake's
# rule).
#
#   pkmd_add_build_info(<target> [<source>...])   a static library <target> with all of it (and
#                                                 the sources given: the code that uses it)
#
# The commit is written by a custom target at every build into a file of its own, rewritten
# only when the commit changed: a new commit is in the next build's --version without
# re-running cmake, and an unchanged one rebuilds and relinks nothing. Outside a checkout (a
# source tarball, the Debian package build without .git) the version alone.
include_guard(GLOBAL)
include(GNUInstallDirs)

set(PKMD_VERSION_SUFFIX "" CACHE STRING
  "appended verbatim to the project version in --version and pkmctl status (e.g. -1, the Debian revision)")

function(pkmd_add_build_info target)
  set(gen ${CMAKE_BINARY_DIR}/generated/build_info)
  # The install layout as configured: an executable finds its prefix from its own location and
  # bindir, then its files by the rule the install uses (cmake/install_config.cmake).
  set(PKMD_LAYOUT_PREFIX "${CMAKE_INSTALL_PREFIX}")
  set(PKMD_LAYOUT_BINDIR "${CMAKE_INSTALL_BINDIR}")
  set(PKMD_LAYOUT_SYSCONFDIR "${CMAKE_INSTALL_SYSCONFDIR}")
  set(PKMD_LAYOUT_DATADIR "${CMAKE_INSTALL_DATADIR}")
  set(PKMD_FULL_VERSION "${PROJECT_VERSION}${PKMD_VERSION_SUFFIX}")
  # C++ string literals: a backslash or a quote in a path or the suffix must not end them.
  foreach(v PKMD_LAYOUT_PREFIX PKMD_LAYOUT_BINDIR PKMD_LAYOUT_SYSCONFDIR PKMD_LAYOUT_DATADIR PKMD_FULL_VERSION)
    string(REPLACE "\\" "\\\\" ${v} "${${v}}")
    string(REPLACE "\"" "\\\"" ${v} "${${v}}")
    string(REPLACE "\n" "\\n" ${v} "${${v}}")
  endforeach()
  configure_file(${PROJECT_SOURCE_DIR}/cmake/build_info.cpp.in ${gen}/build_info.cpp @ONLY)

  find_package(Git QUIET)
  set(git_args -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${gen}/build_info_git.cpp
               -DGIT_EXECUTABLE=${GIT_EXECUTABLE} -P ${PROJECT_SOURCE_DIR}/cmake/build_info_git.cmake)
  # Once now, so that the file exists for any generator; then at every build.
  execute_process(COMMAND ${CMAKE_COMMAND} ${git_args})
  add_custom_target(${target}_git COMMAND ${CMAKE_COMMAND} ${git_args} BYPRODUCTS ${gen}/build_info_git.cpp VERBATIM)

  add_library(${target} STATIC ${gen}/build_info.cpp ${gen}/build_info_git.cpp ${ARGN})
  add_dependencies(${target} ${target}_git)
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(${target} PRIVATE pkmd_warnings)
endfunction()

# pkmd_build_tree_marker(<dir>): the file next to the executables of the build tree that tells
# them they run from it, and where the source tree's defaults are (its config, the web page).
# Never installed: an installed executable has none beside it.
function(pkmd_build_tree_marker dir)
  file(CONFIGURE OUTPUT ${dir}/pkmd-build-tree CONTENT
       "# The executables here run from pkmd's build tree: their defaults come from the source tree.\nconfig=@PROJECT_SOURCE_DIR@/config/palida.yaml\nweb=@PROJECT_SOURCE_DIR@/web\n"
       @ONLY)
endfunction()
