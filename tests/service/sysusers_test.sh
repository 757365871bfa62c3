#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# sysusers_test.sh SYSTEMD_SYSUSERS SYSUSERS_FILE
# systemd-sysusers, run on an empty root, creates system user and group pkmd from our file:
# the User=/Group= of pkmd.service, with no login shell. Exit 77 (skip) without systemd-sysusers.
set -u
sysusers=$1 file=$2
if [ -z "$sysusers" ] || [ ! -x "$sysusers" ]; then
  echo "skip: systemd-sysusers not found (apt-get install systemd)"
  exit 77
fi
root=$(mktemp -d "${TMPDIR:-/tmp}/pkmd-sysusers.XXXXXX") || exit 1
trap 'rm -rf "$root"' EXIT
mkdir -p "$root/etc"
"$sysusers" --root="$root" "$file" || {
  echo "FAIL: systemd-sysusers rejected $file"
  exit 1
}
cat "$root/etc/passwd" "$root/etc/group"
user=$(grep '^pkmd:' "$root/etc/passwd") || {
  echo "FAIL: no user pkmd"
  exit 1
}
grep -q '^pkmd:' "$root/etc/group" || {
  echo "FAIL: no group pkmd"
  exit 1
}
uid=$(echo "$user" | cut -d: -f3)
shell=$(echo "$user" | cut -d: -f7)
# A system user (below 1000 on Debian) that cannot log in.
[ "$uid" -lt 1000 ] || {
  echo "FAIL: uid $uid is not a system uid"
  exit 1
}
case $shell in */nologin | */false) ;; *)
  echo "FAIL: login shell $shell"
  exit 1
  ;;
esac
echo "sysusers ok: $user"
