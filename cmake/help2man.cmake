# SPDX-License-Identifier: Apache-2.0
# cmake -DHELP2MAN=... -DEXE=... -DNAME=... -DDESCRIPTION=... -DVERSION=... -DOUT=... -DPREFIX=...
#       -DBINDIR=... -DSYSCONFDIR=... -DSOURCE_DIR=... -DBINARY_DIR=... -DINCLUDE=... -P help2man.cmake
# One man page from EXE's --help and --version. A program whose --version does not answer with
# its name (exit 0) gets VERSION (the project's) instead of failing the build; help2man reads
# stderr too (--no-discard-stderr), where a usage text may go.
#
# The page describes the installed program: the defaults a --help shows are found from the
# executable's own location (tools/default_paths.hpp), so the program runs here from a stage
# laid out as the install (a hard link at <stage>/<BINDIR>/NAME, away from the build tree's
# marker), and the stage's path in its output becomes PREFIX, the configured prefix (its
# sysconfdir as the installed program finds it: /etc for prefix /usr).
foreach(v HELP2MAN EXE NAME DESCRIPTION VERSION OUT PREFIX BINDIR SYSCONFDIR SOURCE_DIR BINARY_DIR INCLUDE)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "help2man.cmake: -D${v}= missing")
  endif()
endforeach()

get_filename_component(outdir "${OUT}" DIRECTORY)
set(stage "${outdir}/stage-${NAME}")
file(REMOVE_RECURSE "${stage}")
if(IS_ABSOLUTE "${BINDIR}")
  set(staged "${stage}${BINDIR}/${NAME}")
else()
  set(staged "${stage}/${BINDIR}/${NAME}")
endif()
get_filename_component(staged_dir "${staged}" DIRECTORY)
file(MAKE_DIRECTORY "${staged_dir}")
file(CREATE_LINK "${EXE}" "${staged}" COPY_ON_ERROR)

execute_process(COMMAND "${staged}" --version RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_QUIET
                TIMEOUT 30)
set(version_args)
if(NOT rc EQUAL 0 OR NOT out MATCHES "${NAME}")
  set(version_args "--version-string=${VERSION}")
endif()
# A fixed, empty HOME and the C locale: nothing of the build machine's user reaches the page.
execute_process(
  COMMAND ${CMAKE_COMMAND} -E env HOME=/nonexistent LC_ALL=C.UTF-8
          "${HELP2MAN}" --no-info --no-discard-stderr --section=1 "--name=${DESCRIPTION}"
          ${version_args} "--include=${INCLUDE}" "--output=${OUT}.tmp" "${staged}"
  RESULT_VARIABLE rc ERROR_VARIABLE err TIMEOUT 60)
file(REMOVE_RECURSE "${stage}")
if(NOT rc EQUAL 0)
  file(REMOVE "${OUT}.tmp")
  message(FATAL_ERROR "help2man ${NAME} failed (${rc}): ${err}")
endif()
file(READ "${OUT}.tmp" page)
file(REMOVE "${OUT}.tmp")
# In the page a path is roff: help2man writes each "-" as "\-". Both forms are replaced.
macro(_pkmd_page_replace from to)
  string(REPLACE "${from}" "${to}" page "${page}")
  string(REPLACE "-" "\\-" _from "${from}")
  string(REPLACE "-" "\\-" _to "${to}")
  string(REPLACE "${_from}" "${_to}" page "${page}")
endmacro()
string(REGEX REPLACE "/+$" "" prefix "${PREFIX}")
if(NOT IS_ABSOLUTE "${SYSCONFDIR}")
  include(${CMAKE_CURRENT_LIST_DIR}/install_config.cmake)
  set(CMAKE_INSTALL_PREFIX "${prefix}")
  pkmd_install_path(etc "${SYSCONFDIR}" SYSCONF)
  _pkmd_page_replace("${stage}/${SYSCONFDIR}/" "${etc}/")
endif()
_pkmd_page_replace("${stage}" "${prefix}")
# Whether a default exists on the machine that built the page says nothing about the installed one.
string(REPLACE ", not found" "" page "${page}")
foreach(dir "${SOURCE_DIR}" "${BINARY_DIR}")
  string(REPLACE "-" "\\-" dir_roff "${dir}")
  string(FIND "${page}" "${dir}/" at)
  string(FIND "${page}" "${dir_roff}/" at_roff)
  if(at GREATER -1 OR at_roff GREATER -1)
    message(FATAL_ERROR "help2man ${NAME}: the page names a build path (${dir}):\n${page}")
  endif()
endforeach()
file(WRITE "${OUT}" "${page}")
