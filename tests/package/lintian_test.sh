#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# lintian_test.sh PACKAGE_DIR
#
# lintian on what package.build made (its .changes: the four .debs and the .buildinfo): no
# error. Warnings, info and pedantic tags are listed (the output says what each means with
# --info), not failed: they are reported and fixed where reasonable.
# Exit 77 (skip): no package built, or lintian missing (scripts/setup --test-tools).
set -u
pkgdir=$1
if [ ! -f "$pkgdir/build.ok" ]; then
  echo "package.lintian: skip: no package in $pkgdir (package.build did not finish)"
  exit 77
fi
if ! command -v lintian >/dev/null 2>&1; then
  echo "package.lintian: skip: lintian not found (apt-get install lintian; scripts/setup --test-tools)"
  exit 77
fi
version=$(cat "$pkgdir/build.ok")
changes=$pkgdir/pkmd_${version}_$(dpkg --print-architecture).changes
start=$(date +%s)
# --fail-on error: exit 1 only for an error tag. --display-info: the info tags too.
lintian --fail-on error --display-info --tag-display-limit 0 "$changes"
rc=$?
echo "package.lintian: $(($(date +%s) - start)) s, exit $rc"
[ "$rc" -eq 0 ] || { echo "FAIL: lintian reports errors (E: above)"; exit 1; }
echo "lintian: no errors"
