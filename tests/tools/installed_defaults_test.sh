#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# The tools as installed, outside the source and build trees: `cmake --install BUILD --prefix P`
# (the programs and the config: component Unspecified), run from /, then the whole prefix moved
# elsewhere. Each finds its default config (and pkm-web its page) under its own prefix, from its
# own location; --help names it; a missing default is exit 66 naming the path tried.
#   installed_defaults_test.sh CMAKE BUILD_DIR PROJECT_VERSION
set -u
cmake=$1 build=$2 version=$3
tmp=$(mktemp -d "${TMPDIR:-/tmp}/pkmd-installed-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
fails=0
fail() {
  echo "FAIL: $*"
  fails=$((fails + 1))
}
# check WHAT CMD...: CMD must succeed.
check() {
  what=$1
  shift
  "$@" >/dev/null 2>&1 || fail "$what"
}

if ! "$cmake" --install "$build" --prefix "$tmp/p" --component Unspecified >"$tmp/install.log" 2>&1; then
  cat "$tmp/install.log"
  echo "FAIL: cmake --install $build --prefix $tmp/p"
  exit 1
fi
# Nothing of the build tree's marker is installed: the installed tools are not "the build tree".
[ ! -e "$tmp/p/bin/pkmd-build-tree" ] || fail "the build tree's marker was installed"

tools="pkmd pkmctl pkm-plant pkm-sim pkm-model pkm-report pkm-identify"
[ -x "$tmp/p/bin/pkm-web" ] && tools="$tools pkm-web"

# run_in_root OUT ERR CMD...: CMD from /, its exit status in $rc.
run_in_root() {
  out=$1 err=$2
  shift 2
  (cd / && "$@") >"$out" 2>"$err" </dev/null
  rc=$?
}

for prefix in "$tmp/p" "$tmp/moved/q"; do
  if [ "$prefix" = "$tmp/moved/q" ]; then
    # Relocated as a whole (an install tree copied to another machine or directory).
    mkdir -p "$tmp/moved" && mv "$tmp/p" "$prefix" || exit 1
  fi
  for t in $tools; do
    run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/$t" --version
    [ "$rc" = 0 ] || fail "$prefix/bin/$t --version: exit $rc"
    grep -Eq "^$t $version" "$tmp/out" || fail "$t --version: $(cat "$tmp/out")"
  done
  config="$prefix/etc/pkmd/pkmd.yaml"
  [ -f "$config" ] || fail "no $config"
  for t in pkmd pkm-sim; do
    run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/$t" --help
    grep -Fq "default $config (installed)" "$tmp/out" || fail "$t --help does not name $config: $(grep -- --config "$tmp/out")"
  done
  run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/pkm-identify" base --help
  grep -Fq "default $config (installed)" "$tmp/out" || fail "pkm-identify base --help does not name $config"
  if [ -x "$prefix/bin/pkm-web" ]; then
    run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/pkm-web" --help
    grep -Fq "default $prefix/share/pkmd/web (installed)" "$tmp/out" || fail "pkm-web --help: $(grep -A1 -- --assets "$tmp/out")"
  fi
  # The default config is used, from any directory: the loop's design and the base parameters.
  run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/pkm-sim" --design
  [ "$rc" = 0 ] || fail "pkm-sim --design from /: exit $rc: $(cat "$tmp/err")"
  run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/pkm-identify" base --states 50 --json
  [ "$rc" = 0 ] || fail "pkm-identify base from /: exit $rc: $(cat "$tmp/err")"
done

# Through a symlink elsewhere (e.g. ~/bin/pkm-sim): the executable's own place counts.
mkdir -p "$tmp/links" && ln -s "$tmp/moved/q/bin/pkm-sim" "$tmp/links/pkm-sim"
run_in_root "$tmp/out" "$tmp/err" "$tmp/links/pkm-sim" --help
grep -Fq "default $tmp/moved/q/etc/pkmd/pkmd.yaml (installed)" "$tmp/out" || fail "a symlinked pkm-sim looks elsewhere"

# Without the default: exit 66 (EX_NOINPUT), naming the path tried; an explicit --config works.
prefix="$tmp/moved/q"
mv "$prefix/etc/pkmd/pkmd.yaml" "$tmp/kept.yaml" || exit 1
for cmd in "pkmd" "pkmd --check" "pkm-sim --design" "pkm-identify base --states 50"; do
  # shellcheck disable=SC2086 # the command's words
  run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/"$cmd
  [ "$rc" = 66 ] || fail "$cmd without its default config: exit $rc (want 66): $(cat "$tmp/err")"
  grep -Fq "the default config does not exist (tried $prefix/etc/pkmd/pkmd.yaml)" "$tmp/err" ||
    fail "$cmd: the message does not name the path tried: $(cat "$tmp/err")"
done
run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/pkm-sim" --design --config "$tmp/kept.yaml"
[ "$rc" = 0 ] || fail "pkm-sim --config FILE without the default: exit $rc"
if [ -x "$prefix/bin/pkm-web" ]; then
  rm -rf "$prefix/share/pkmd/web"
  run_in_root "$tmp/out" "$tmp/err" "$prefix/bin/pkm-web" --listen 127.0.0.1:0 --socket "$tmp/none.sock"
  [ "$rc" = 66 ] || fail "pkm-web without its page: exit $rc (want 66)"
  grep -Fq "tried $prefix/share/pkmd/web" "$tmp/err" || fail "pkm-web: the message does not name the path: $(cat "$tmp/err")"
fi

[ "$fails" = 0 ] || exit 1
echo "ok: the installed tools find their defaults under their prefix, moved or not"
