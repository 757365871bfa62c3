# SPDX-License-Identifier: Apache-2.0
cmake_minimum_required(VERSION 3.20)
project(pkmd VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the RT budget (500 us per cycle) is only meaningful optimised.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(PKMD_BUILD_TESTS "Build the GoogleTest suite" ON)
option(PKMD_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(PKMD_WERROR "Treat warnings as errors" OFF)
option(PKMD_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)

add_library(pkmd_warnings INTERFACE)
target_compile_options(pkmd_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wnull-dereference
  -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
if(PKMD_WERROR)
  target_compile_options(pkmd_warnings INTERFACE -Werror)
endif()
if(PKMD_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# libFuzzer build (scripts/fuzz, build-fuzz/): only tests/fuzz's targets and the libraries they
# need; every object instrumented for coverage and ASan/UBSan, any UB report fatal.
option(PKMD_FUZZ "Build only the libFuzzer targets of tests/fuzz (clang)" OFF)
if(PKMD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PKMD_FUZZ=ON needs clang (libFuzzer); this is ${CMAKE_CXX_COMPILER_ID} "
                        "${CMAKE_CXX_COMPILER}. Configure a separate build directory with "
                        "-DCMAKE_CXX_COMPILER=clang++ (scripts/fuzz does).")
  endif()
  set(PKMD_BUILD_TESTS OFF)
  set(PKMD_BUILD_BENCHMARKS OFF)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)

# Each floor of the architecture is its own target; a floor links only to the ones below it.
add_subdirectory(src)
foreach(dir drivers tools)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

if(NOT PKMD_FUZZ)
  include(cmake/install_package.cmake)
endif()

if(PKMD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PKMD_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

# The config files under <sysconfdir>/pkmd (cmake/install_config.cmake): relative to the
# install-time prefix (`cmake --install BUILD --prefix P` writes P/etc/pkmd, nothing outside P;
# prefix /usr gives /etc/pkmd; Debian's -DCMAKE_INSTALL_SYSCONFDIR=/etc is taken as it is).
# An existing file is never overwritten: the default goes beside it as <name>.default.
include(cmake/install_config.cmake)
pkmd_install_config(config/palida.yaml . pkmd.yaml)
# The test rig's config (pkmd-rig.service, pkm-plant.service): the same file with its loopback
# buses on vcan (socketcan:vcanN), generated here so that it cannot drift from the main one.
file(READ config/palida.yaml _pkmd_rig_text)
string(REGEX REPLACE "spec: *\"loopback:can([0-9]+)\"" "spec: \"socketcan:vcan\\1\"" _pkmd_rig_text "${_pkmd_rig_text}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/pkmd-rig.yaml
  "# pkmd-rig.yaml: the test rig's config, generated from config/palida.yaml by CMake with the\n"
  "# buses on the vcan interfaces of pkmd-vcan.service (pkmd-rig.target). Do not edit the\n"
  "# installed copy for the machine: that is pkmd.yaml.\n${_pkmd_rig_text}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/config/palida.yaml)
pkmd_install_config(${CMAKE_CURRENT_BINARY_DIR}/pkmd-rig.yaml . pkmd-rig.yaml)
# The shipped device descriptions, for can.drives[].eds (relative to the config's directory).
file(GLOB _pkmd_eds CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/config/eds/*.eds)
foreach(_eds IN LISTS _pkmd_eds)
  get_filename_component(_name "${_eds}" NAME)
  pkmd_install_config(${_eds} eds ${_name})
endforeach()
# Man pages of the executables (help2man; -DPKMD_MAN_PAGES=ON, as the Debian package builds).
include(cmake/manpages.cmake)

# The service: systemd units, sysusers, udev rule, vcan helper (and, until tests/ lists it, tests/service).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/systemd/CMakeLists.txt)
  add_subdirectory(systemd)
endif()

if(PKMD_SANITIZE)
  # The sanitizer phase runs tests, not the programs: a tool is built there only where a test
  # depends on it (tools_test, the pkmctl tests), pkm-web and the benchmarks not at all.
  set_property(DIRECTORY tools PROPERTY EXCLUDE_FROM_ALL TRUE)
endif()

if(PKMD_FUZZ)
  add_subdirectory(tests/fuzz)
  # Everything else is built only as far as the fuzz targets need it.
  get_property(pkmd_subdirs DIRECTORY PROPERTY SUBDIRECTORIES)
  foreach(dir IN LISTS pkmd_subdirs)
    if(NOT dir STREQUAL "${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz")
      set_property(DIRECTORY ${dir} PROPERTY EXCLUDE_FROM_ALL TRUE)
    endif()
  endforeach()
endif()
