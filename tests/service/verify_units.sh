#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# verify_units.sh SYSTEMD_ANALYZE UNIT_FILE...
#
# `systemd-analyze verify` on the units in their verify form: the same templates as the
# installed units (pkmd_configure_units), with the paths pointed at files that exist on this
# machine, because verify fails on an Exec*= line whose executable is missing: pkmd, pkm-plant
# and pkmctl (pkmd's ExecReload=) are symlinks to /bin/true in the build tree (only the
# executable is checked, not its arguments), vcan-setup is the source script. Everything else (keys, values, dependencies,
# ordering) is exactly what gets installed.
#
# verify only warns (exit 0) about unknown keys or values it ignores, so any line naming one of
# our units fails the test too. Then `systemd-analyze security`: pkmd.service and pkm-plant.service
# must stay at an exposure of at most 2.5 (of 10), so the sandboxing cannot erode unnoticed.
# And what verify cannot know (the qemu test of tests/systemd-vm found both):
#   - every Exec*= command is one of the package's own executables (here: beside the verify
#     form's pkmd, i.e. in its bin/ or libexec/), never a program of another package that
#     nothing makes pkmd depend on (ExecReload=/bin/kill: procps, absent on a minimal Debian);
#   - pkm-plant.service, the stand-in for drives that answer within pkmd's receive deadline,
#     runs SCHED_FIFO above pkmd's RT thread (its default priority 80).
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

# The package's own executables: the directory of the verify form's bin/ and libexec/.
own=
for u in "$@"; do
  case $(basename "$u") in pkmd.service) own=$(sed -n 's/^ExecStart=\([^ ]*\)\/bin\/pkmd .*/\1/p' "$u") ;; esac
done
if [ -z "$own" ]; then
  echo "FAIL: no pkmd.service among the units, or its ExecStart= is not <dir>/bin/pkmd"
  status=1
fi
for u in "$@"; do
  # Exec*= lines; a command may carry the prefixes - @ : + ! (systemd.service(5)).
  bad=$(sed -n 's/^\(Exec[A-Za-z]*\)=[-@:+!]*\([^ ]*\).*/\1=\2/p' "$u" | while IFS= read -r l; do
    case ${l#*=} in "$own"/bin/* | "$own"/libexec/*) ;; *) printf '%s ' "$l" ;; esac
  done)
  if [ -n "$bad" ]; then
    echo "FAIL: $(basename "$u") runs a program the package does not install: $bad"
    status=1
  fi
done
for u in "$@"; do
  [ "$(basename "$u")" = pkm-plant.service ] || continue
  policy=$(sed -n 's/^CPUSchedulingPolicy=//p' "$u" | tail -n 1)
  prio=$(sed -n 's/^CPUSchedulingPriority=//p' "$u" | tail -n 1)
  if [ "$policy" != fifo ] || [ "${prio:-0}" -le 80 ] 2>/dev/null; then
    echo "FAIL: pkm-plant.service must run SCHED_FIFO above pkmd's RT thread (80): CPUSchedulingPolicy=${policy:-unset}, CPUSchedulingPriority=${prio:-unset}"
    status=1
  else
    echo "pkm-plant.service: SCHED_FIFO $prio (above pkmd's 80)"
  fi
done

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
