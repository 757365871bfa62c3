#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# build_package.sh SOURCE_DIR PACKAGE_DIR LAUNCHER CXX BUILD_TYPE CXX_FLAGS WERROR
#
# The Debian package, built for real: `dpkg-buildpackage -b -uc -us` (debian/rules) in a copy
# of the source tree at PACKAGE_DIR/pkmd-<version>, so that the .debs, .buildinfo and .changes
# land in PACKAGE_DIR (dpkg-buildpackage writes beside the tree it builds) and nothing is left
# in the source tree or its parent. PACKAGE_DIR/build.ok when done (the other package tests and
# tests/systemd-vm take the .debs from there: ctest fixture pkmd_deb).
#
# Cost: a package build compiles everything again (about 7 min of both cores here). When this
# build tree compiles through ccache (LAUNCHER) as Release, the package build uses the same
# compiler, launcher and compile flags (CXX_FLAGS, -Werror as WERROR; dpkg-buildflags'
# CXXFLAGS/CPPFLAGS replaced through DEB_CXXFLAGS_SET / DEB_CPPFLAGS_SET, dpkg's documented
# override; the link flags stay Debian's), and, with CCACHE_BASEDIR the source tree, its
# objects are this build's, from the cache: "match" mode. (The hits need this build tree inside
# the source tree, as build/ is: then the copy's paths relative to its object directory are the
# build's relative to its own. This build must have been compiled with a base_dir covering the
# tree as well.)
# PKMD_PACKAGE_FLAGS=debian builds with the package's own flags (hardening, -g: what
# `dpkg-buildpackage` alone does), the default when this build has no ccache.
# Exit 77 (skip): dpkg-buildpackage or a build dependency missing (scripts/setup --test-tools).
set -u
src=$1 pkgdir=$2 launcher=$3 cxx=$4 build_type=$5 cxx_flags=$6 werror=$7
src=$(cd "$src" && pwd -P) || exit 1

say() { echo "package.build: $*"; }
for tool in dpkg-buildpackage dpkg-checkbuilddeps dpkg-parsechangelog dh; do
  command -v "$tool" >/dev/null 2>&1 || {
    say "skip: $tool not found (apt-get install dpkg-dev debhelper; scripts/setup --test-tools)"
    exit 77
  }
done
version=$(dpkg-parsechangelog -l "$src/debian/changelog" -S Version) || exit 1
arch=$(dpkg --print-architecture) || exit 1

mode=${PKMD_PACKAGE_FLAGS:-}
if [ -z "$mode" ]; then
  mode=debian
  case "$launcher" in *ccache*) [ "$build_type" = Release ] && mode=match ;; esac
fi
case $mode in match | debian) ;; *)
  say "PKMD_PACKAGE_FLAGS=$mode: match or debian"
  exit 2
  ;;
esac

# A fresh directory: no .deb of an earlier run can pass for this one's. (Removed whole: never
# the source tree or a directory above it.)
case $src/ in "${pkgdir%/}"/*) say "PACKAGE_DIR $pkgdir holds the source tree"; exit 2 ;; esac
case $pkgdir in "" | /) say "PACKAGE_DIR '$pkgdir'?"; exit 2 ;; esac
rm -rf "$pkgdir"
mkdir -p "$pkgdir" || exit 1
pkgdir=$(cd "$pkgdir" && pwd -P)
copy=$pkgdir/pkmd-$version
mkdir "$copy" || exit 1

# The copy: what git would commit (tracked and new files, not ignored ones: no build trees),
# or, outside a checkout, the tree without .git and build directories. Never PACKAGE_DIR's
# own build tree, wherever it is.
start=$(date +%s)
build_rel=
case $pkgdir in "$src"/*) build_rel=${pkgdir#"$src"/} build_rel=${build_rel%%/*} ;; esac
if git -C "$src" rev-parse --show-toplevel >/dev/null 2>&1; then
  (cd "$src" && git ls-files -co --exclude-standard) >"$pkgdir/files" || exit 1
else
  (cd "$src" && find . -path ./.git -prune -o -path './build*' -prune -o -path ./out -prune \
    -o -type f -print | sed 's|^\./||') >"$pkgdir/files" || exit 1
fi
while IFS= read -r f; do
  [ -n "$build_rel" ] && case $f in "$build_rel"/*) continue ;; esac
  [ -e "$src/$f" ] && printf '%s\n' "$f" # tracked but deleted in the work tree: not there
done <"$pkgdir/files" >"$pkgdir/files.present"
(cd "$src" && tar -cf - -T "$pkgdir/files.present") | (cd "$copy" && tar -xf -) || {
  say "copying the tree failed"
  exit 1
}
rm -f "$pkgdir/files" "$pkgdir/files.present"

if ! unmet=$(cd "$copy" && dpkg-checkbuilddeps 2>&1); then
  say "skip: $unmet (apt-get build-dep ./ or scripts/setup --test-tools)"
  exit 77
fi

# The package build behaves as outside a checkout (as from a source tarball): git must not
# find the checkout the copy may lie in.
GIT_CEILING_DIRECTORIES=$pkgdir
export GIT_CEILING_DIRECTORIES
DEB_BUILD_OPTIONS="nocheck parallel=$(nproc)"
if [ "$mode" = match ]; then
  DEB_BUILD_OPTIONS="$DEB_BUILD_OPTIONS noautodbgsym"
  DEB_CXXFLAGS_SET=$cxx_flags DEB_CPPFLAGS_SET=
  CXX=$cxx
  # ccache hashes the locale variables (the compiler's messages depend on them), and debhelper
  # runs the build with LC_ALL=C.UTF-8: the compiler runs with this environment's instead, as
  # this build's did (ctest runs where the build ran). Objects do not depend on them.
  wrap="/usr/bin/env;-u;LANG;-u;LC_ALL;-u;LC_CTYPE;-u;LC_MESSAGES"
  for v in LANG LC_ALL LC_CTYPE LC_MESSAGES; do
    eval "set=\${$v+x} val=\${$v-}"
    [ -n "$set" ] && wrap="$wrap;$v=$val"
  done
  # Quoted for the shell of debian/rules' recipe: the launcher is a CMake list (a;b;...).
  PKMD_DEB_CMAKE_ARGS="'-DCMAKE_CXX_COMPILER_LAUNCHER=$wrap;$launcher' -DPKMD_WERROR=$werror"
  CCACHE_BASEDIR=${CCACHE_BASEDIR:-$src}
  # debhelper gives the build a HOME of its own (debian/.debhelper/...), where ccache would
  # find an empty cache and no configuration: name this environment's, as ccache finds them.
  if [ -z "${CCACHE_CONFIGPATH:-}" ]; then
    if [ -n "${CCACHE_DIR:-}" ]; then
      CCACHE_CONFIGPATH=$CCACHE_DIR/ccache.conf
    elif [ -d "$HOME/.ccache" ]; then
      CCACHE_CONFIGPATH=$HOME/.ccache/ccache.conf
    else
      CCACHE_CONFIGPATH=${XDG_CONFIG_HOME:-$HOME/.config}/ccache/ccache.conf
    fi
  fi
  CCACHE_DIR=$(ccache -k cache_dir) || CCACHE_DIR=
  [ -n "$CCACHE_DIR" ] || unset CCACHE_DIR
  export DEB_CXXFLAGS_SET DEB_CPPFLAGS_SET CXX PKMD_DEB_CMAKE_ARGS CCACHE_BASEDIR CCACHE_CONFIGPATH ${CCACHE_DIR+CCACHE_DIR}
  # This build's ccache counters (a log of its own: the cache is shared with other builds).
  CCACHE_STATSLOG=$pkgdir/ccache-stats.log
  export CCACHE_STATSLOG
fi
export DEB_BUILD_OPTIONS
say "dpkg-buildpackage -b -uc -us in $copy ($mode flags; DEB_BUILD_OPTIONS=$DEB_BUILD_OPTIONS)"
built=$(date +%s)
if ! (cd "$copy" && dpkg-buildpackage -b -uc -us) >"$pkgdir/build.log" 2>&1; then
  tail -n 80 "$pkgdir/build.log"
  say "FAIL: dpkg-buildpackage failed (whole log: $pkgdir/build.log; the tree: $copy)"
  exit 1
fi
end=$(date +%s)

missing=
for p in pkmd pkmd-tools pkm-web pkmd-dev; do
  [ -f "$pkgdir/${p}_${version}_${arch}.deb" ] || missing="$missing ${p}_${version}_${arch}.deb"
done
if [ -n "$missing" ]; then
  ls -l "$pkgdir"
  say "FAIL: not built:$missing"
  exit 1
fi
[ -f "$pkgdir/pkmd_${version}_${arch}.changes" ] || {
  say "FAIL: no pkmd_${version}_${arch}.changes"
  exit 1
}
# The source copy with its object tree is large; the log stays.
rm -rf "$copy"
ls -l "$pkgdir"/*.deb
if [ "$mode" = match ] && [ -f "$CCACHE_STATSLOG" ]; then
  ccache --show-log-stats 2>/dev/null | grep -E 'Hits|Misses' | sed 's/^/package.build: ccache /'
fi
say "copy $((built - start)) s, dpkg-buildpackage $((end - built)) s ($mode flags)"
printf '%s\n' "$version" >"$pkgdir/build.ok"
