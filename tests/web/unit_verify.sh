#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# unit_verify.sh SYSTEMD_ANALYZE UNIT_FILE
#
# pkm-web.service in its verify form (the installed template, its ExecStart pointed at
# /bin/true: verify checks that the executable exists, not what it does): `systemd-analyze
# verify` must say nothing about it, and `systemd-analyze security` must rate its exposure at
# most 2.0 of 10, so that the sandbox cannot erode unnoticed. Exit 77 (skip) without
# systemd-analyze (Debian package systemd).
set -u
sa=$1 unit=$2
if [ -z "$sa" ] || [ ! -x "$sa" ]; then
  echo "skip: systemd-analyze not found (apt-get install systemd)"
  exit 77
fi
name=$(basename "$unit")
out=$("$sa" verify --man=no "$unit" 2>&1)
rc=$?
[ -n "$out" ] && printf '%s\n' "$out"
status=0
if [ "$rc" -ne 0 ]; then
  echo "FAIL: systemd-analyze verify exited $rc"
  status=1
fi
if printf '%s\n' "$out" | grep -qF "$name"; then
  echo "FAIL: systemd-analyze verify has something to say about $name (above)"
  status=1
fi
[ "$status" -eq 0 ] && echo "verify: $name clean"
if "$sa" security --offline=yes --no-pager "$unit" >/dev/null 2>&1; then
  echo "security: $("$sa" security --offline=yes --no-pager "$unit" 2>&1 | grep 'Overall exposure level')"
  if ! "$sa" security --offline=yes --no-pager --threshold=20 "$unit" >/dev/null 2>&1; then
    echo "FAIL: $name exposure above 2.0"
    status=1
  fi
else
  echo "note: systemd-analyze security --offline unavailable here; exposure not checked"
fi
# Not enabled by anything but an operator: no unit of the package wants it.
if ! grep -qx 'WantedBy=multi-user.target' "$unit"; then
  echo "FAIL: $name has no [Install] WantedBy=multi-user.target"
  status=1
fi
exit "$status"
