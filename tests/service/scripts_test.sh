#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# scripts_test.sh SOURCE_DIR
# The service's shell scripts: they parse (sh -n; vcan-setup under busybox sh too when that is
# installed: the qemu guest runs it), pass shellcheck when it is installed, and vcan-setup's
# argument handling and its refusal to touch links that are not virtual CAN. Nothing here
# creates or deletes a link or loads a module.
set -u
src=$1
fails=0
ok() { echo "ok   $*"; }
bad() {
  echo "FAIL $*"
  fails=$((fails + 1))
}
expect_rc() { # expect_rc RC WHAT COMMAND...
  want=$1 what=$2
  shift 2
  out=$("$@" 2>&1)
  got=$?
  if [ "$got" = "$want" ]; then ok "$what (exit $got)"; else bad "$what: exit $got, want $want: $out"; fi
}

posix="$src/scripts/vcan-setup"
for f in $posix; do
  if sh -n "$f"; then ok "sh -n $f"; else bad "sh -n $f"; fi
  if command -v busybox >/dev/null 2>&1; then
    if busybox sh -n "$f"; then ok "busybox sh -n $f"; else bad "busybox sh -n $f"; fi
  fi
done
# scripts/vcan-test (the host run of the VM test's scenario) when it is there.
vt=$src/scripts/vcan-test
[ -f "$vt" ] || vt=
if [ -n "$vt" ]; then
  if bash -n "$vt"; then ok "bash -n vcan-test"; else bad "bash -n vcan-test"; fi
fi
if command -v shellcheck >/dev/null 2>&1; then
  for f in $posix "$src"/tests/service/*.sh; do
    if shellcheck -s sh "$f"; then ok "shellcheck $f"; else bad "shellcheck $f"; fi
  done
  if [ -n "$vt" ]; then
    if shellcheck "$vt"; then ok "shellcheck vcan-test"; else bad "shellcheck vcan-test"; fi
  fi
else
  echo "note: shellcheck not installed; lint skipped"
fi

vs=$src/scripts/vcan-setup
expect_rc 2 "vcan-setup: unknown action" "$vs" frobnicate
expect_rc 2 "vcan-setup: zero buses" "$vs" create 0
expect_rc 2 "vcan-setup: count not a number" "$vs" create three
expect_rc 2 "vcan-setup: too many arguments" "$vs" create 3 4
expect_rc 1 "vcan-setup: status of missing buses" env VCAN_PREFIX=pkmdtestnone "$vs" status 2
out=$(VCAN_PREFIX=pkmdtestnone "$vs" status 2)
case $out in *"pkmdtestnone0 missing"*"pkmdtestnone1 missing"*) ok "status names each missing bus" ;;
  *) bad "status output: $out" ;; esac
expect_rc 0 "vcan-setup: deleting buses that do not exist" env VCAN_PREFIX=pkmdtestnone "$vs" delete 2
if command -v busybox >/dev/null 2>&1; then
  expect_rc 1 "vcan-setup under busybox sh: status of missing buses" \
    env VCAN_PREFIX=pkmdtestnone busybox sh "$vs" status 2
  expect_rc 2 "vcan-setup under busybox sh: usage" busybox sh "$vs" create 0
fi

# An existing link that is not CAN (eth0, lo's kin, ...) named like bus 0 of some prefix: create
# refuses before touching it (it never gets to ip link set).
victim=
for d in /sys/class/net/*0; do
  [ -e "$d" ] || continue
  [ "$(cat "$d/type")" = 280 ] && continue
  victim=$(basename "$d")
  break
done
if [ -n "$victim" ]; then
  out=$(VCAN_PREFIX=${victim%0} "$vs" create 1 2>&1)
  rc=$?
  case "$rc:$out" in 1:*"not a virtual CAN link"*) ok "create refuses to touch $victim" ;;
    *) bad "create on $victim: exit $rc: $out" ;; esac
else
  echo "note: no non-CAN link named *0 here; refusal not exercised"
fi

if [ -n "$vt" ]; then
  expect_rc 0 "vcan-test --help" "$vt" --help
  expect_rc 2 "vcan-test: unknown argument" "$vt" --frobnicate
fi

[ "$fails" -eq 0 ] || exit 1
echo "scripts ok"
