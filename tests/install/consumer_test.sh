#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# Installs pkmd's development component (headers, static libraries, CMake package) from the
# build tree into a temporary prefix, builds tests/install/consumer against it with nothing but
# find_package(pkmd), and runs it. Fails if the package does not configure, link or run.
#   consumer_test.sh CMAKE BUILD_DIR SOURCE_DIR
set -eu
cmake=$1 build=$2 src=$3
tmp=$(mktemp -d "${TMPDIR:-/tmp}/pkmd-consumer.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
"$cmake" --install "$build" --prefix "$tmp/prefix" --component development >/dev/null
for f in lib/cmake/pkmd/pkmdConfig.cmake include/pkmd/dynamics/mass_matrix.hpp; do
  [ -f "$tmp/prefix/$f" ] || { echo "consumer_test: $f not installed"; exit 1; }
done
# Only the installed prefix: the build tree is not on the search path.
"$cmake" -S "$src/tests/install/consumer" -B "$tmp/build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF >"$tmp/configure.log" 2>&1 ||
  { cat "$tmp/configure.log"; exit 1; }
"$cmake" --build "$tmp/build" >"$tmp/build.log" 2>&1 || { cat "$tmp/build.log"; exit 1; }
"$tmp/build/consumer"
