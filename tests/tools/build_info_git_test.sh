#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# cmake/build_info.cmake in a scratch project of its own (the project's build-info files
# copied, a program printing version_line()), in a scratch git repository:
#  - built from a checkout, --version names the commit; after a new commit, the next build
#    names the new one without re-running cmake;
#  - a build with nothing changed rebuilds and relinks nothing;
#  - without .git (a tarball, a package build from a copy), the version alone, even inside
#    another repository; -DPKMD_VERSION_SUFFIX is appended.
#   build_info_git_test.sh CMAKE GIT SOURCE_DIR CXX GENERATOR [MAKE_PROGRAM]
set -u
cmake=$1 git=$2 src=$3 cxx=$4 generator=$5 make_program=${6:-}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/pkmd-build-info-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
fails=0
fail() {
  echo "FAIL: $*"
  fails=$((fails + 1))
}
g() { "$git" -C "$tmp/proj" -c user.name=test -c user.email=test@example.invalid -c commit.gpgsign=false "$@"; }

proj=$tmp/proj
mkdir -p "$proj/cmake" "$proj/include/pkmd"
cp "$src/cmake/build_info.cmake" "$src/cmake/build_info_git.cmake" "$src/cmake/build_info.cpp.in" "$proj/cmake/" &&
  cp "$src/include/pkmd/build_info.hpp" "$proj/include/pkmd/" || exit 1
cat >"$proj/CMakeLists.txt" <<'EOF'
cmake_minimum_required(VERSION 3.20)
project(pkmd VERSION 9.8.7 LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
add_library(pkmd_warnings INTERFACE)
include(cmake/build_info.cmake)
pkmd_add_build_info(pkmd_build_info)
add_executable(v main.cpp)
target_link_libraries(v PRIVATE pkmd_build_info)
EOF
cat >"$proj/main.cpp" <<'EOF'
#include <cstdio>
#include "pkmd/build_info.hpp"
int main() { std::puts(pkmd::build_info::version_line("v").c_str()); }
EOF

# configure DIR [ARGS]; build DIR: quiet unless they fail.
configure() {
  dir=$1
  shift
  # No optimisation: the test is of the build, not of the code (and the machine is shared).
  set -- -S "$proj" -B "$dir" -G "$generator" -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE= "$@"
  [ -n "$make_program" ] && set -- "$@" -DCMAKE_MAKE_PROGRAM="$make_program"
  command -v ccache >/dev/null 2>&1 && set -- "$@" -DCMAKE_CXX_COMPILER_LAUNCHER=ccache
  "$cmake" "$@" >"$tmp/configure.log" 2>&1 || {
    cat "$tmp/configure.log"
    fail "configure $dir"
    return 1
  }
}
build() {
  "$cmake" --build "$1" >"$tmp/build.log" 2>&1 || {
    cat "$tmp/build.log"
    fail "build $1"
    return 1
  }
}

g init -q || exit 1
g add -A && g commit -q -m one || exit 1
one=$(g rev-parse --short=7 HEAD)
configure "$tmp/b" && build "$tmp/b" || exit 1
got=$("$tmp/b/v")
[ "$got" = "v 9.8.7 (git $one)" ] || fail "first build: '$got', want 'v 9.8.7 (git $one)'"

# A new commit: the next build says it, cmake not re-run by hand.
g commit -q --allow-empty -m two || exit 1
two=$(g rev-parse --short=7 HEAD)
build "$tmp/b" || exit 1
got=$("$tmp/b/v")
[ "$got" = "v 9.8.7 (git $two)" ] || fail "after a new commit: '$got', want 'v 9.8.7 (git $two)'"

# Nothing changed: nothing rebuilt or relinked (the program's file untouched).
before=$(ls -l --time-style=full-iso "$tmp/b/v" "$tmp/b/generated/build_info/build_info_git.cpp")
sleep 1
build "$tmp/b" || exit 1
after=$(ls -l --time-style=full-iso "$tmp/b/v" "$tmp/b/generated/build_info/build_info_git.cpp")
[ "$before" = "$after" ] || fail "an unchanged commit rebuilt something:
$before
$after"

# Outside a checkout, inside another repository (a package built from a copy in a work tree):
# the version alone, at the next build; then the suffix, at the next configure.
rm -rf "$proj/.git" && "$git" -C "$tmp" init -q || exit 1
build "$tmp/b" || exit 1
got=$("$tmp/b/v")
[ "$got" = "v 9.8.7" ] || fail "outside a checkout: '$got', want 'v 9.8.7'"
configure "$tmp/b" -DPKMD_VERSION_SUFFIX=-3 && build "$tmp/b" || exit 1
got=$("$tmp/b/v")
[ "$got" = "v 9.8.7-3" ] || fail "with PKMD_VERSION_SUFFIX=-3: '$got', want 'v 9.8.7-3'"

[ "$fails" = 0 ] || exit 1
echo "ok: the commit follows new commits at build time; an unchanged one rebuilds nothing; none outside a checkout"
