#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# install_test.sh CMAKE BUILD_DIR SOURCE_DIR UNITDIR SYSUSERSDIR UDEVRULESDIR LIBEXECDIR SYSCONFDIR BINDIR DATADIR
#
# `cmake --install` of the whole build tree, as configured (the directories are the configured
# ones: CMAKE_INSTALL_SYSCONFDIR, ..., each relative to the prefix or absolute):
#  A. `cmake --install BUILD --prefix P`, DESTDIR unset, HOME a fresh empty directory: every
#     path in install_manifest.txt is under P, nothing appeared in /usr/local/etc/pkmd or the
#     configured prefix's etc/pkmd, HOME stays empty; the units, sysusers file, udev rule, config,
#     rig config, EDS files, vcan-setup and pkm-web's page are in place and the units name P's
#     paths. Then an operator's edits: pkmd.yaml edited, pkmd-rig.yaml a dangling symlink; a
#     second install keeps both as they are (nothing written through the symlink), installs the
#     defaults beside them as <name>.default and says so.
#  B. DESTDIR=D `cmake --install BUILD --prefix /usr`: the staged system install (as a package
#     build does): the config in D/etc/pkmd (not D/usr/etc), the units name /usr/bin/pkmd and
#     /etc/pkmd/pkmd.yaml, every file is under D.
# Part A needs every directory relative (an absolute one is written as it is, outside any
# prefix): with one absolute, only B runs.
set -u
cmake=$1 build=$2 src=$3 unitdir=$4 sysusersdir=$5 udevdir=$6 libexecdir=$7 sysconfdir=$8 bindir=$9
shift 9
datadir=$1

tmp=$(mktemp -d "${TMPDIR:-/tmp}/pkmd-install-test.XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
fails=0
fail() {
  echo "FAIL $*"
  fails=$((fails + 1))
}
expect() { # expect TEST PATH WHAT
  if test "$1" "$2"; then
    echo "ok   $3: $2"
  else
    fail "$3: $2 missing"
  fi
}
expect_line() { # expect_line FILE LINE
  if grep -qxF "$2" "$1"; then
    echo "ok   $(basename "$1"): $2"
  else
    fail "$(basename "$1") has no line '$2'"
  fi
}
# under PREFIX DIR [SYSCONF]: where DIR is for an install with PREFIX (cmake/install_config.cmake's
# pkmd_install_path: relative under the prefix; sysconfdir with prefix / or /usr is /etc).
under() {
  case $2 in
    /*) echo "$2" ;;
    *)
      p=${1%/}
      if [ "${3:-}" = sysconf ] && { [ -z "$p" ] || [ "$p" = /usr ]; }; then echo "/$2"; else echo "$p/$2"; fi
      ;;
  esac
}
run_install() { # run_install LOG ARGS...: cmake --install, output in LOG
  log=$1
  shift
  if ! "$cmake" --install "$build" "$@" >"$log" 2>&1; then
    cat "$log"
    fail "cmake --install $* failed (is everything built? cmake --build $build)"
    return 1
  fi
}

# check_layout ROOT PREFIX: the installed files under ROOT (DESTDIR or empty) for PREFIX, and
# what the units say (the paths without ROOT).
check_layout() {
  root=$1 prefix=$2
  units=$root$(under "$prefix" "$unitdir")
  etc=$(under "$prefix" "$sysconfdir/pkmd" sysconf)
  bin=$(under "$prefix" "$bindir")
  lx=$(under "$prefix" "$libexecdir")
  web=$(under "$prefix" "$datadir/pkmd/web")
  for u in pkmd.service pkmd-rig.service pkm-plant.service pkmd-vcan.service pkmd-rig.target pkm-web.service; do
    expect -f "$units/$u" "unit $u"
  done
  expect -f "$root$(under "$prefix" "$sysusersdir")/pkmd.conf" "sysusers file"
  for f in index.html pkm-web.js pkm-web.css; do
    expect -f "$root$web/$f" "pkm-web page"
  done
  expect -f "$root$(under "$prefix" "$udevdir")/60-pkmd.rules" "udev rule"
  expect -x "$root$lx/vcan-setup" "vcan-setup (executable)"
  expect -x "$root$bin/pkmd" "pkmd"
  # The config where the units look: <prefix>/etc/pkmd, /etc/pkmd for prefix /usr (before,
  # it went to /usr/etc/pkmd for a system install, and the service failed at its first start;
  # then to the configured prefix's /usr/local/etc/pkmd whatever --prefix said).
  expect -f "$root$etc/pkmd.yaml" "config"
  expect -f "$root$etc/pkmd-rig.yaml" "rig config"
  expect -f "$root$etc/eds/pkmd-emulated-drive.eds" "EDS of family A"
  expect -f "$root$etc/eds/pkmd-emulated-drive-b.eds" "EDS of family B"
  if [ -f "$root$etc/pkmd.yaml" ] && ! cmp -s "$src/config/palida.yaml" "$root$etc/pkmd.yaml"; then
    fail "the installed pkmd.yaml is not config/palida.yaml"
  fi
  # The rig's config: the same machine on vcan, so that the rig's pkmd runs no plant of its own.
  if [ -f "$root$etc/pkmd-rig.yaml" ]; then
    if grep -q 'spec: *"loopback' "$root$etc/pkmd-rig.yaml"; then
      fail "pkmd-rig.yaml still has a loopback bus (a second plant inside pkmd)"
    fi
    expect_line "$root$etc/pkmd-rig.yaml" '    - {name: can0, spec: "socketcan:vcan0", bitrate: 1.0e6, load_limit: 0.70}'
  fi
  [ -f "$units/pkmd.service" ] || return 0
  # The units name where the files are for this prefix; no placeholder survived.
  expect_line "$units/pkmd.service" \
    "ExecStart=$bin/pkmd --config $etc/pkmd.yaml --socket-group pkmd --rt-cpu \${PKMD_RT_CPU} \$PKMD_OPTIONS"
  expect_line "$units/pkmd-rig.service" \
    "ExecStart=$bin/pkmd --config $etc/pkmd-rig.yaml --socket-group pkmd --rt-cpu \${PKMD_RT_CPU} \$PKMD_OPTIONS"
  expect_line "$units/pkmd-rig.service" "Conflicts=pkmd.service"
  expect_line "$units/pkmd.service" "Conflicts=pkmd-rig.service"
  expect_line "$units/pkmd-rig.target" "Wants=pkmd-vcan.service pkm-plant.service pkmd-rig.service"
  expect_line "$units/pkm-plant.service" \
    "ExecStart=$bin/pkm-plant --config $etc/pkmd-rig.yaml --bus socketcan:vcan0 --bus socketcan:vcan1 --bus socketcan:vcan2 --clock wall"
  expect_line "$units/pkmd-vcan.service" "ExecStart=$lx/vcan-setup create \${PKMD_VCAN_COUNT}"
  if ! grep -q "^ExecStart=$bin/pkm-web .*--assets $web " "$units/pkm-web.service"; then
    fail "pkm-web.service does not run $bin/pkm-web with --assets $web"
  fi
  if grep -n '@[A-Z_]*@' "$units"/*; then
    fail "unreplaced @placeholders@ in the installed units"
  fi
}

all_relative=1
for d in "$unitdir" "$sysusersdir" "$udevdir" "$libexecdir" "$sysconfdir" "$bindir" "$datadir"; do
  case $d in /*) all_relative=0 ;; esac
done
manifest=$build/install_manifest.txt

# --- A: --prefix P, no DESTDIR -----------------------------------------------------------------
if [ "$all_relative" = 1 ]; then
  echo "== A: cmake --install --prefix P (no DESTDIR)"
  prefix=$tmp/prefix
  mkdir "$tmp/home"
  configured_prefix=$(sed -n 's/^CMAKE_INSTALL_PREFIX:PATH=//p' "$build/CMakeCache.txt")
  # The places a config used to leak to (the configured prefix's, fixed at configure time).
  watch=/usr/local/etc/pkmd
  w=$(under "$configured_prefix" "$sysconfdir/pkmd" sysconf)
  [ "$w" = "$watch" ] || watch="$watch $w"
  existed=
  for w in $watch; do [ -e "$w" ] && existed="$existed $w"; done
  (
    unset DESTDIR
    HOME=$tmp/home
    export HOME
    run_install "$tmp/install1.log" --prefix "$prefix"
  ) || fails=$((fails + 1))
  outside=$(grep -v "^$prefix/" "$manifest")
  if [ -n "$outside" ]; then
    fail "installed outside the prefix $prefix: $outside"
  else
    echo "ok   install_manifest.txt: all $(wc -l <"$manifest") paths under the prefix"
  fi
  for w in $watch; do
    case " $existed " in *" $w "*) continue ;; esac
    [ -e "$w" ] && fail "$w created by an install into $prefix"
  done
  [ -z "$(ls -A "$tmp/home")" ] || fail "the install wrote into HOME: $(ls -A "$tmp/home")"
  check_layout "" "$prefix"

  echo "== A: an operator's edits survive a second install"
  etc=$(under "$prefix" "$sysconfdir/pkmd" sysconf)
  echo "# edited by the operator" >>"$etc/pkmd.yaml"
  cp "$etc/pkmd.yaml" "$tmp/edited.yaml"
  rm -f "$etc/pkmd-rig.yaml"
  ln -s "$tmp/outside/pkmd-rig.yaml" "$etc/pkmd-rig.yaml" # dangling: where would a write go?
  (
    unset DESTDIR
    run_install "$tmp/install2.log" --prefix "$prefix"
  ) || fails=$((fails + 1))
  if cmp -s "$tmp/edited.yaml" "$etc/pkmd.yaml"; then
    echo "ok   the edited pkmd.yaml is kept"
  else
    fail "the edited pkmd.yaml was overwritten"
  fi
  if cmp -s "$src/config/palida.yaml" "$etc/pkmd.yaml.default"; then
    echo "ok   the default is beside it: pkmd.yaml.default"
  else
    fail "no pkmd.yaml.default with the default beside the edited pkmd.yaml"
  fi
  if grep -q "kept $etc/pkmd.yaml .*pkmd.yaml.default" "$tmp/install2.log"; then
    echo "ok   the install says so: $(grep "kept $etc/pkmd.yaml " "$tmp/install2.log")"
  else
    cat "$tmp/install2.log"
    fail "the second install does not say that pkmd.yaml was kept and pkmd.yaml.default installed"
  fi
  if [ -L "$etc/pkmd-rig.yaml" ] && [ ! -e "$tmp/outside" ]; then
    echo "ok   the symlink pkmd-rig.yaml is left as it is, nothing written through it"
  else
    fail "the install replaced or wrote through the symlink pkmd-rig.yaml"
  fi
  expect -f "$etc/pkmd-rig.yaml.default" "rig config's default beside the symlink"
  # Unedited files are just up to date: no .default for them.
  [ -e "$etc/eds/pkmd-emulated-drive.eds.default" ] && fail "an unedited EDS file got a .default"
  grep -qxF "$etc/pkmd.yaml.default" "$manifest" || fail "pkmd.yaml.default is not in install_manifest.txt"
  outside=$(grep -v "^$prefix/" "$manifest")
  [ -z "$outside" ] || fail "the second install wrote outside the prefix: $outside"
else
  echo "== A skipped: a directory is configured absolute (written as it is, outside any prefix)"
fi

# --- B: DESTDIR=D --prefix /usr -------------------------------------------------------------------
echo "== B: DESTDIR=D cmake --install --prefix /usr"
DESTDIR=$tmp/destdir
export DESTDIR
run_install "$tmp/install3.log" --prefix /usr || true
unset DESTDIR
check_layout "$tmp/destdir" /usr
case $sysconfdir in
  /*) ;;
  *) [ -e "$tmp/destdir/usr/$sysconfdir/pkmd" ] && fail "prefix /usr: the config went to /usr/$sysconfdir/pkmd" ;;
esac
# The manifest lists the paths without DESTDIR: each must be a file under it.
while IFS= read -r f; do
  [ -e "$tmp/destdir$f" ] || [ -L "$tmp/destdir$f" ] || fail "$f (install_manifest.txt) is not under DESTDIR"
done <"$manifest"

[ "$fails" -eq 0 ] || exit 1
echo "install layout ok"
