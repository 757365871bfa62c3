# SPDX-License-Identifier: Apache-2.0
# package area (label `package`): the Debian package of debian/, built for real with
# dpkg-buildpackage from a copy of the tree, then installed into a scratch root and checked.
#   package.build          dpkg-buildpackage -b; the .debs in ${PROJECT_BINARY_DIR}/package/
#                          (ctest fixture pkmd_deb: tests/systemd-vm installs them)
#   package.install        dpkg --root into a scratch root: layout, --version, systemd-analyze
#                          verify, conffiles, enabled-not-started, edited conffiles across a
#                          reinstall and an upgrade, pkmd-dev's CMake package, purge; the host
#                          left alone
#   package.lintian        lintian: no error (warnings listed)
#   package.build_depends  debian/control's Build-Depends and scripts/setup's PACKAGES agree
# Skips (77) with the reason where the tools are missing (scripts/setup --test-tools installs
# them) or, for package.install, without root.
set(pkmd_package_dir ${PROJECT_BINARY_DIR}/package)

# The package build shares this build's compiled objects through ccache when this build uses
# it: same compiler, same flags (tests/package/build_package.sh).
set(pkmd_package_launcher "${CMAKE_CXX_COMPILER_LAUNCHER}")
add_test(NAME package.build
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/build_package.sh ${PROJECT_SOURCE_DIR} ${pkmd_package_dir}
          "${pkmd_package_launcher}" "${CMAKE_CXX_COMPILER}" "${CMAKE_BUILD_TYPE}" "${CMAKE_CXX_FLAGS}"
          "${PKMD_WERROR}")
# Generous: a build without ccache hits is a full compile (~7 min of both cores here, longer
# on a loaded machine).
set_tests_properties(package.build PROPERTIES LABELS package FIXTURES_SETUP pkmd_deb
                     SKIP_RETURN_CODE 77 TIMEOUT 2400)

find_program(PKMD_PACKAGE_SYSTEMD_ANALYZE systemd-analyze)
if(NOT PKMD_PACKAGE_SYSTEMD_ANALYZE)
  set(PKMD_PACKAGE_SYSTEMD_ANALYZE "")
endif()
add_test(NAME package.install
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install_package_test.sh ${pkmd_package_dir} "${PKMD_PACKAGE_SYSTEMD_ANALYZE}"
          ${PROJECT_SOURCE_DIR} ${CMAKE_COMMAND})
add_test(NAME package.lintian COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/lintian_test.sh ${pkmd_package_dir})
set_tests_properties(package.install package.lintian PROPERTIES LABELS package FIXTURES_REQUIRED pkmd_deb
                     SKIP_RETURN_CODE 77 TIMEOUT 600)

add_test(NAME package.build_depends
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/build_depends_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(package.build_depends PROPERTIES LABELS package TIMEOUT 60)
