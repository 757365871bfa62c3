#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# verify_units.sh SYSTEMD_ANALYZE UNIT_FILE...
#
# `systemd-analyze verify` on the units in their verify form: the same templates as the
# installed units (pkmd_configure_units), with the paths pointed at files that exist on this
# machine, because verify fails on an ExecStart= whose executable is missing: pkmd and
# pkm-plant are symlinks to /bin/true in the build tree (only the executable is checked, not
# its arguments), vcan-setup is the source script. Everything else (keys, values, dependencies,
# ordering) is exactly what gets installed.
#
# verify only warns (exit 0) about unknown keys or values it ignores, so any line naming one of
# our units fails the test too. Then `systemd-analyze security`: pkmd.service and pkm-plant.service
# must stay at an exposure of at most 2.5 (of 10), so the sandboxing cannot erode unnoticed.
# Exit 77 (skip) without systemd-analyze (Debian package systemd).
set -u
sa=$1
shift
if [ -z "$sa" ] || [ ! -x "$sa" ]; then
  echo "skip: systemd-analyze not found (apt-get install systemd)"
  exit 77
fi

out=$("$sa" verify --man=no "$@" 2>&1)
rc=$?
[ -n "$out" ] && printf '%s\n' "$out"
status=0
if [ "$rc" -ne 0 ]; then
  echo "FAIL: systemd-analyze verify exited $rc"
  status=1
fi
for u in "$@"; do
  name=$(basename "$u")
  if printf '%s\n' "$out" | grep -qF "$name"; then
    echo "FAIL: systemd-analyze verify has something to say about $name (above)"
    status=1
  fi
done
[ "$status" -eq 0 ] && echo "verify: $# units clean"

for u in "$@"; do
  case $(basename "$u") in
    pkmd.service | pkmd-rig.service | pkm-plant.service) ;;
    *) continue ;;
  esac
  # --offline: judge the file as it is, without a running manager (systemd >= 250).
  if ! "$sa" security --offline=yes --no-pager "$u" >/dev/null 2>&1; then
    echo "note: systemd-analyze security --offline unavailable here; exposure not checked"
    break
  fi
  line=$("$sa" security --offline=yes --no-pager "$u" 2>&1 | grep 'Overall exposure level')
  echo "security: $line"
  if ! "$sa" security --offline=yes --no-pager --threshold=25 "$u" >/dev/null 2>&1; then
    echo "FAIL: $(basename "$u") exposure above 2.5"
    status=1
  fi
done
exit "$status"
