#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# install_test.sh CMAKE BUILD_DIR UNITDIR SYSUSERSDIR UDEVRULESDIR LIBEXECDIR SYSCONFDIR BINDIR
#
# `cmake --install BUILD_DIR --prefix <tmp>` (with DESTDIR=<tmp>/destdir, so that a directory
# configured absolute cannot reach the live system either) puts the units, the sysusers file,
# the udev rule, the config and vcan-setup where they belong, and the units name the configured
# paths. The directories are as configured: relative ones are under the prefix.
# BINDIR and SYSCONFDIR are the absolute paths the units must name.
set -u
cmake=$1 build=$2 unitdir=$3 sysusersdir=$4 udevdir=$5 libexecdir=$6 sysconfdir=$7 bindir=$8

tmp=$(mktemp -d "${TMPDIR:-/tmp}/pkmd-install-test.XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
prefix=$tmp/prefix
DESTDIR=$tmp/destdir
export DESTDIR
if ! "$cmake" --install "$build" --prefix "$prefix" >"$tmp/install.log" 2>&1; then
  cat "$tmp/install.log"
  echo "FAIL: cmake --install failed (is everything built? cmake --build $build)"
  exit 1
fi

at() { # where a directory ends up: absolute under DESTDIR, relative under DESTDIR/prefix
  case $1 in
    /*) echo "$DESTDIR$1" ;;
    *) echo "$DESTDIR$prefix/$1" ;;
  esac
}
fails=0
expect() { # expect TEST PATH WHAT
  if test "$1" "$2"; then
    echo "ok   $3: ${2#"$DESTDIR"}"
  else
    echo "FAIL $3: ${2#"$DESTDIR"} missing"
    fails=$((fails + 1))
  fi
}
expect_line() { # expect_line FILE LINE
  if grep -qxF "$2" "$1"; then
    echo "ok   $(basename "$1"): $2"
  else
    echo "FAIL $(basename "$1") has no line '$2'"
    fails=$((fails + 1))
  fi
}

units=$(at "$unitdir")
for u in pkmd.service pkmd-rig.service pkm-plant.service pkmd-vcan.service pkmd-rig.target pkm-web.service; do
  expect -f "$units/$u" "unit $u"
done
expect -f "$(at "$sysusersdir")/pkmd.conf" "sysusers file"
# pkm-web's page, where the binary looks for it by default (share/pkmd/web of the prefix).
for f in index.html pkm-web.js pkm-web.css; do
  expect -f "$(at share/pkmd/web)/$f" "pkm-web page"
done
expect -f "$(at "$udevdir")/60-pkmd.rules" "udev rule"
expect -x "$(at "$libexecdir")/vcan-setup" "vcan-setup (executable)"
# The config: exactly where the units look for it (the absolute sysconfdir, /etc/pkmd for
# prefix /usr). Before, it went to <prefix>/etc/pkmd, i.e. /usr/etc/pkmd, and the service
# failed at its first start.
expect -f "$DESTDIR$sysconfdir/pkmd.yaml" "config"
# The rig's config: the same machine on vcan, so that the rig's pkmd runs no plant of its own.
expect -f "$DESTDIR$sysconfdir/pkmd-rig.yaml" "rig config"
expect -f "$DESTDIR$sysconfdir/eds/pkmd-emulated-drive.eds" "EDS of family A"
expect -f "$DESTDIR$sysconfdir/eds/pkmd-emulated-drive-b.eds" "EDS of family B"
if [ -f "$DESTDIR$sysconfdir/pkmd-rig.yaml" ]; then
  if grep -q 'spec: *"loopback' "$DESTDIR$sysconfdir/pkmd-rig.yaml"; then
    echo "FAIL pkmd-rig.yaml still has a loopback bus (a second plant inside pkmd)"
    fails=$((fails + 1))
  fi
  expect_line "$DESTDIR$sysconfdir/pkmd-rig.yaml" '    - {name: can0, spec: "socketcan:vcan0", bitrate: 1.0e6, load_limit: 0.70}'
fi

# The units name the configured locations, and no placeholder survived.
if [ -f "$units/pkmd.service" ]; then
  expect_line "$units/pkmd.service" \
    "ExecStart=$bindir/pkmd --config $sysconfdir/pkmd.yaml --socket-group pkmd --rt-cpu \${PKMD_RT_CPU} \$PKMD_OPTIONS"
  expect_line "$units/pkmd-rig.service" \
    "ExecStart=$bindir/pkmd --config $sysconfdir/pkmd-rig.yaml --socket-group pkmd --rt-cpu \${PKMD_RT_CPU} \$PKMD_OPTIONS"
  expect_line "$units/pkmd-rig.service" "Conflicts=pkmd.service"
  expect_line "$units/pkmd.service" "Conflicts=pkmd-rig.service"
  expect_line "$units/pkmd-rig.target" "Wants=pkmd-vcan.service pkm-plant.service pkmd-rig.service"
  expect_line "$units/pkm-plant.service" \
    "ExecStart=$bindir/pkm-plant --config $sysconfdir/pkmd-rig.yaml --bus socketcan:vcan0 --bus socketcan:vcan1 --bus socketcan:vcan2 --clock wall"
  case $libexecdir in /*) lx=$libexecdir ;; *) lx=$(dirname "$bindir")/$libexecdir ;; esac
  expect_line "$units/pkmd-vcan.service" "ExecStart=$lx/vcan-setup create \${PKMD_VCAN_COUNT}"
  if grep -n '@[A-Z_]*@' "$units"/*; then
    echo "FAIL: unreplaced @placeholders@ in the installed units"
    fails=$((fails + 1))
  fi
fi

# A file installed with the service but not listed here is fine; nothing may land outside the
# prefix unless configured absolute.
outside=
for f in $(cd "$DESTDIR" && find . -type f); do # no blanks in these paths (mktemp, ours)
  p=${f#.}
  case $p in "$prefix"/*) continue ;; esac
  allowed=0
  for d in "$unitdir" "$sysusersdir" "$udevdir" "$libexecdir" "$sysconfdir"; do
    case $d in /*) case $p in "$d"/*) allowed=1 ;; esac ;; esac
  done
  [ "$allowed" = 1 ] || outside="$outside $p"
done
if [ -n "$outside" ]; then
  echo "FAIL: installed outside the prefix: $outside"
  fails=$((fails + 1))
fi

[ "$fails" -eq 0 ] || exit 1
echo "install layout ok"
