#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# build_depends_test.sh SOURCE_DIR
#
# debian/control's Build-Depends and scripts/setup's PACKAGES name the same build: each package
# the build needs is in both (so that `apt-get build-dep ./` on a fresh Debian machine builds
# the package, and scripts/setup installs what the package test builds with), and each package
# of scripts/setup is either a build dependency or one of the test-only or run-time packages
# named below with the reason. A package added to one list and not the other fails here.
set -u
src=$1
control=$src/debian/control
setup=$src/scripts/setup

# Packages of scripts/setup that the package build does not need, and why.
not_build_deps="
build-essential:implied by every Build-Depends (Debian policy 4.2)
libgtest-dev:the test suite (the package build has PKMD_BUILD_TESTS=OFF)
libgmock-dev:the test suite
libbenchmark-dev:the benchmarks (PKMD_BUILD_BENCHMARKS=OFF)
gnuplot-nox:run time of the tools' figures (pkmd-tools Recommends)
libjs-three:run time of pkm-web's page (pkm-web Depends)
libjs-dygraphs:run time of pkm-web's page (pkm-web Depends)
systemd:systemd-analyze and systemd-sysusers of the service tests
ccache:the compiler cache of the test suite's builds (the package test takes build/'s objects from it)
"

# Build-Depends: the field's lines, each entry's package names (every alternative), without
# versions, architectures and build profiles; debhelper's virtual packages are debhelper.
deps=$(sed -n '/^Build-Depends:/,/^[A-Za-z-]*:/p' "$control" | sed '1s/^Build-Depends://;/^[A-Za-z-]*:/d;/^#/d' |
  tr ',|' '\n\n' | sed 's/([^)]*)//g;s/\[[^]]*\]//g;s/<[^>]*>//g' | tr -d ' \t' | sed '/^$/d' |
  sed 's/^debhelper-compat$/debhelper/;s/^dh-sequence-.*/debhelper/' | sort -u)
# scripts/setup: the words of PACKAGES=( ... ) and of every PACKAGES+=( ... ), comments removed.
pkgs=$(sed -n '/^PACKAGES=(/,/^)/p; /PACKAGES+=(/p' "$setup" | sed 's/#.*//;s/PACKAGES+\{0,1\}=(//;s/)//g' |
  tr ' \t' '\n\n' | sed '/^$/d' | sort -u)
if [ -z "$deps" ] || [ -z "$pkgs" ]; then
  echo "FAIL: could not read Build-Depends ($control) or PACKAGES ($setup)"
  exit 1
fi

fails=0
# Every alternative group of Build-Depends needs one of its names in scripts/setup.
groups=$(sed -n '/^Build-Depends:/,/^[A-Za-z-]*:/p' "$control" | sed '1s/^Build-Depends://;/^[A-Za-z-]*:/d;/^#/d' |
  tr ',' '\n' | sed 's/([^)]*)//g;s/\[[^]]*\]//g;s/<[^>]*>//g' | tr -d ' \t' | sed '/^$/d' |
  sed 's/^debhelper-compat$/debhelper/;s/^dh-sequence-.*/debhelper/' | sort -u)
for g in $groups; do
  found=0
  for alt in $(echo "$g" | tr '|' ' '); do
    echo "$pkgs" | grep -qxF "$alt" && found=1
  done
  if [ "$found" = 1 ]; then
    echo "ok   Build-Depends $g: in scripts/setup"
  else
    echo "FAIL Build-Depends $g is not installed by scripts/setup (PACKAGES)"
    fails=$((fails + 1))
  fi
done
# Every package of scripts/setup's main list is a build dependency or named above; the
# --test-tools additions (PACKAGES+=) are the test suite's own.
main=$(sed -n '/^PACKAGES=(/,/^)/p' "$setup" | sed 's/#.*//;s/PACKAGES=(//;s/)//g' | tr ' \t' '\n\n' | sed '/^$/d' | sort -u)
for p in $main; do
  if echo "$deps" | grep -qxF "$p"; then
    continue
  fi
  why=$(printf '%s\n' "$not_build_deps" | sed -n "s/^$p://p")
  if [ -n "$why" ]; then
    echo "ok   $p: not a build dependency: $why"
  else
    echo "FAIL scripts/setup installs $p, which is neither in debian/control's Build-Depends nor named here as test-only"
    fails=$((fails + 1))
  fi
done
[ "$fails" -eq 0 ] || exit 1
echo "Build-Depends and scripts/setup agree"
