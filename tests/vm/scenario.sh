#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# The end-to-end scenario over real SocketCAN (vcan): emulated drives and plant (pkm-plant) on
# the buses, pkmd bringing the drives up over CANopen, the benchmark circle through pkmctl, a
# candump of the buses, a SIGTERM, the checks; then (SCENARIO_SIGKILL=1) a second pkmd killed
# with SIGKILL mid-motion and the drives' own watchdogs. One script for both places it runs:
#   - the qemu guest of the VM test (tests/vm/run-vm-test, ctest -L vm): its /init loads the
#     CAN modules, creates the buses and runs this with the binaries in its PATH;
#   - a Linux host with vcan, as root: scripts/vcan-test (creates the buses, finds the binaries
#     in build/, runs this).
# POSIX sh, busybox-compatible: needs sh, sleep, kill, cat, grep, sed, awk, mkdir, rm, mktemp,
# wc, tail, sort, the three project binaries, and candump (can-utils) for the frame checks.
#
# The buses must exist and be up (scripts/vcan-setup create 3). Run as root to get real time
# (SCHED_FIFO, mlockall: --require-rt).
#
# Phase 1 (always). pkm-plant on the buses (--clock wall, as pkmd's machine time is its cycle
# grid's clock time; see SCENARIO_PLANT_CLOCK); pkmd; the
# drives up (pkmctl status answers); `pkmctl enable` -> state enabled (every drive in operation
# enabled); `pkmctl mode decoupled`; `pkmctl run benchmark --wait` while candump records every
# bus; checks: motion completed, no fault, largest tracking error <= SCENARIO_MAX_TRACKING_UM;
# `pkmctl stats` printed under SCENARIO_TIMING_LABEL; SIGTERM -> a controlled stop (the log
# says so and reaches state disabled, no "did not finish in time"), exit 0; pkm-plant SIGTERMed,
# its summary: every drive disabled by the master, no watchdog trip (sync/RPDO timeouts 0), no
# EMCY. The frames (default layout of canopen::default_bus_layout, as config/palida.yaml has no
# can.drives: bus vcanI carries nodes 2I+1 and 2I+2):
#   SYNC 0x080, 0 bytes; position TPDO1 0x180+node, 4 bytes; one shared current RPDO1 per bus
#   at 0x200 + its first node, 4 bytes; statusword TPDO2 0x280+node and controlword RPDO2
#   0x300+node, 2 bytes, event-driven; heartbeat 0x700+node, 1 byte. Nothing else while
#   running (an EMCY, an SDO or an NMT command there fails the check).
#   Per cycle (SYNC to next SYNC) on each bus: exactly one TPDO1 of each drive and one RPDO1,
#   in at least SCENARIO_MIN_EXACT_CYCLES percent of the captured cycles, and in total (the
#   counts of each TPDO1/RPDO1 within 2 of the SYNC count: a frame late past the next SYNC
#   moves to the next cycle, none may be missing).
# Phase 2 (SCENARIO_SIGKILL=1). A fresh pkm-plant and pkmd; enable; the benchmark; once the
# motion is under way (the progress of `pkmctl run --wait` past t = SCENARIO_KILL_AFTER_S),
# SIGKILL pkmd. Every drive must disable its output by itself: in pkm-plant's summary every
# drive is out of operation enabled with a SYNC or RPDO watchdog trip; on the buses each drive's EMCY (0x8100 SYNC lost,
# 0x8250 RPDO lost) follows its bus's last SYNC by no more than its watchdog time
# (SCENARIO_DRIVE_TIMEOUT_MS) plus SCENARIO_KILL_SLACK_MS.
#
# Environment (all optional):
#   PKMD, PKM_PLANT, PKMCTL  the binaries                 (default: from PATH)
#   CANDUMP                  candump                      (default: from PATH; "none": skip
#                                                          the frame checks, a host without
#                                                          can-utils)
#   PKMD_CONFIG              pkmd's and the plant's config; its buses must be the ones below
#                                                          (default: config/palida-vcan.yaml)
#   PKMD_BUSES               the buses, space-separated    (default: "vcan0 vcan1 vcan2")
#   PKMD_REQUIRE_RT          1: pkmd --require-rt          (default: 1 as root, else 0)
#   PKMD_DRIVES              drives (default: 6)
#   PKMD_EXTRA_ARGS          more pkmd options, e.g. "--receive-deadline-us 450"
#   SCENARIO_MODE            controller mode for the run   (default: decoupled)
#   SCENARIO_PLANT_CLOCK     pkm-plant --clock             (default: wall. pkmd over SocketCAN
#                            runs its machine time on the clock of its cycle grid and skips the
#                            slots it wakes up too late for; a lockstep plant advances one period
#                            per SYNC and would fall behind the trajectory by every skipped slot)
#   SCENARIO_PLANT_PRIORITY  SCHED_FIFO priority of pkm-plant, through chrt; 0: normal
#                            scheduling (default: 90, above pkmd's 80, as root with chrt; else 0)
#   SCENARIO_MAX_TRACKING_UM bound on the run's largest tracking error [um] (default: 1000;
#                            the simulation gives 24 um in mode decoupled. Under emulation a
#                            cycle is often late, the TPDOs miss the receive deadline and are
#                            extrapolated, the current lands a cycle later; the bound checks
#                            that the loop tracks, not how well it does on real time)
#   SCENARIO_MIN_EXACT_CYCLES percent of captured cycles with exactly the cycle's frames
#                            (default: 90)
#   SCENARIO_CAPTURE_FRAMES  frames candump records in phase 1 (default: 6000, about 500
#                            cycles on three buses)
#   SCENARIO_STOP            after: SIGTERM once the run has ended (default);
#                            during: SIGTERM mid-motion (a controlled stop from speed)
#   SCENARIO_SIGKILL         1: phase 2 (the VM test sets it)
#   SCENARIO_KILL_AFTER_S    motion time reached before the SIGKILL [s] (default: 1.0)
#   SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS  the drives' watchdog in SYNC periods, pkm-plant
#                            --sync-timeout-periods (default: 10, the drives' default)
#   SCENARIO_DRIVE_TIMEOUT_MS the drives' watchdog time (default: those periods at the config's
#                            control.rate_hz: 5 ms at 2 kHz, 40 ms at the VM test's 250 Hz)
#   SCENARIO_KILL_SLACK_MS   allowance for the plant process's own scheduling (default: 50;
#                            it wakes up at the watchdog's expiry, but an emulated CPU runs it late)
#   SCENARIO_STARTUP_ATTEMPTS pkmd starts tried when the drives' start-up fails on an SDO
#                            timeout (default: 3; 1: no retry). Retries are reported.
#   SCENARIO_CTL_TIMEOUT     pkmctl --timeout: seconds for each reply (default: 5, pkmctl's; the
#                            VM test gives 30: pkmd's control thread runs at normal priority
#                            under the RT load of an emulated CPU and answered late by > 5 s)
#   SCENARIO_TIMING_LABEL    how the loop statistics are labelled (default: "host timing";
#                            the VM test says "emulated timing ... NOT real-time figures")
#   SCENARIO_WORKDIR         logs, replies, captures, the control socket (default: mktemp -d)
#   SCENARIO_KEEP            1: keep the work directory after a pass (it is always kept after a
#                            failure, and its logs' tails printed); failed.txt lists failures
#   SCENARIO_ENABLE_ATTEMPTS enables tried when one ends in a fault late cycles can cause
#                            (default: 3)
#   SCENARIO_TIMING_MIN_KEPT_PCT  the share of the cycle's slots pkmd must keep in a phase (its
#                            stats, and the SYNCs per second on every bus) for that phase's
#                            timing-dependent verdicts to be judged (default: 95)
#   SCENARIO_TIMING_MAX_DEADLINE_MISS_PCT  likewise, the most cycles whose TPDOs missed the
#                            receive deadline (default: 10); and every SYNC gap must be shorter
#                            than the drives' watchdog (SCENARIO_DRIVE_TIMEOUT_MS)
#   SCENARIO_TIMING_MAX_SELFTEST_US  pkm-plant --self-test's wall time per 2 kHz period above
#                            which the guest counts as slow from the start (default: 1200; an
#                            emulated guest on an idle host: 830)
#   SCENARIO_SLOW_SYNC_TIMEOUT_PERIODS  the drives' watchdog on a slow guest, unless
#                            SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS is given (default: 50)
#   SCENARIO_BUDGET_S        seconds the whole scenario may take (default: 0, no limit; the VM
#                            test sets it below its hard timeout): enable retries and phase 2
#                            start only while it leaves room
#   READY_TIMEOUT, RUN_TIMEOUT, STOP_TIMEOUT  seconds (defaults 60, 300, 30)
#
# Functional checks (check/fail) must pass on any machine. Timing-dependent ones (tcheck/tfail:
# the tracking bound, the share of exact cycles, the watchdog's latency, no watchdog trip while
# pkmd runs, and what follows from a fault late cycles can cause) are judged per phase against
# what the guest measurably achieved there (judge_timing): where it kept time, a failure is a
# failure; where it did not, the verdict is a skip naming the figure and its threshold.
#
# Exit status: 0 pass, 1 a check failed, 2 cannot run (a binary, the config or a bus missing),
# 77 every functional check passed but the machine was too slow to judge the timing-dependent
# ones (skipped.txt has the one-line reason).

# shellcheck disable=SC2317 # cleanup and helpers are called through trap and check()
set -u

# =============================================================================================
# THE INTERFACE of the binaries this script uses (one place to adapt):
#   pkm-plant --config F --bus socketcan:vcanI ... --clock lockstep|wall --sync-timeout-periods N
#             --summary-json F
#             runs until SIGTERM/SIGINT, then prints its summary (stdout) and writes the JSON:
#             per drive "state" (CiA 402, "operation-enabled" ...), "output_enabled",
#             "sync_timeouts", "rpdo_timeouts", "emcy_sent", "last_emcy"
#   pkmd --config F --socket PATH [--require-rt]
#             SIGTERM = controlled stop, exit 0; the log says "shutdown: controlled stop" and
#             "state: <machine state>" on every change
#   pkmctl --socket PATH [--json] REQUEST ...   exit 0 iff {"ok": true}; --json: the reply line
#     status  "state" ("enabled": drives on, at standstill; "moving"), "fault" (null when none),
#             "motion" {"t"}, "last_motion" {"outcome", "max_error_um"}
#     enable | mode M | run benchmark [--wait] | stats
# =============================================================================================
plant_start() { # $1: tag (log plant-TAG.log, summary plant-TAG.json)
  set -- "$1" --config "$PKMD_CONFIG"
  for bus in $PKMD_BUSES; do set -- "$@" --bus "socketcan:$bus"; done
  tag=$1
  shift
  [ -n "$PLANT_CHRT" ] && set -- $PLANT_CHRT "$PKM_PLANT" "$@" || set -- "$PKM_PLANT" "$@"
  "$@" --clock "$SCENARIO_PLANT_CLOCK" --sync-timeout-periods "$SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS" --summary-json "$WORK/plant-$tag.json" >"$WORK/plant-$tag.log" 2>&1 &
  PLANT_PID=$!
}
pkmd_start() { # $1: log file
  log=$1
  set -- --config "$PKMD_CONFIG" --socket "$SOCK"
  [ "$PKMD_REQUIRE_RT" = 1 ] && set -- "$@" --require-rt
  # shellcheck disable=SC2086 # extra options, split on spaces
  "$PKMD" "$@" ${PKMD_EXTRA_ARGS:-} >"$log" 2>&1 &
  PKMD_PID=$!
}
# candump of the buses into $WORK/candump-$1.log (-L: "(time) bus ID#DATA" a line), at
# $DUMP_CHRT with a 4 MiB receive buffer; further candump options after the tag. DUMP_PID set.
dump_start() { # $1: tag
  dump_tag=$1
  shift
  # shellcheck disable=SC2086 # $DUMP_CHRT and the bus list split on purpose
  $DUMP_CHRT "$CANDUMP" -L -r 4194304 "$@" $PKMD_BUSES >"$WORK/candump-$dump_tag.log" 2>"$WORK/candump-$dump_tag.err" &
  DUMP_PID=$!
}
ctl() { "$PKMCTL" --socket "$SOCK" --timeout "$SCENARIO_CTL_TIMEOUT" "$@"; }
ctl_json() { "$PKMCTL" --socket "$SOCK" --timeout "$SCENARIO_CTL_TIMEOUT" --json "$@"; }
# =============================================================================================

PKMD=${PKMD:-pkmd}
PKM_PLANT=${PKM_PLANT:-pkm-plant}
PKMCTL=${PKMCTL:-pkmctl}
PKMD_CONFIG=${PKMD_CONFIG:-config/palida-vcan.yaml}
PKMD_BUSES=${PKMD_BUSES:-vcan0 vcan1 vcan2}
PKMD_DRIVES=${PKMD_DRIVES:-6}
if [ -z "${PKMD_REQUIRE_RT:-}" ]; then
  if [ "$(id -u)" = 0 ]; then PKMD_REQUIRE_RT=1; else PKMD_REQUIRE_RT=0; fi
fi
SCENARIO_MODE=${SCENARIO_MODE:-decoupled}
SCENARIO_PLANT_CLOCK=${SCENARIO_PLANT_CLOCK:-wall}
SCENARIO_MAX_TRACKING_UM=${SCENARIO_MAX_TRACKING_UM:-1000}
SCENARIO_MIN_EXACT_CYCLES=${SCENARIO_MIN_EXACT_CYCLES:-90}
SCENARIO_CAPTURE_FRAMES=${SCENARIO_CAPTURE_FRAMES:-6000}
SCENARIO_STOP=${SCENARIO_STOP:-after}
SCENARIO_SIGKILL=${SCENARIO_SIGKILL:-0}
SCENARIO_KILL_AFTER_S=${SCENARIO_KILL_AFTER_S:-1.0}
WATCHDOG_GIVEN=${SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS:+1}
WATCHDOG_GIVEN_MS=${SCENARIO_DRIVE_TIMEOUT_MS:+1}
SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS=${SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS:-10}
SCENARIO_SLOW_SYNC_TIMEOUT_PERIODS=${SCENARIO_SLOW_SYNC_TIMEOUT_PERIODS:-50}
SCENARIO_TIMING_MAX_SELFTEST_US=${SCENARIO_TIMING_MAX_SELFTEST_US:-1200}
SCENARIO_BUDGET_S=${SCENARIO_BUDGET_S:-0}
# The cycle rate of the config (control.rate_hz), for the drives' watchdog time.
RATE_HZ=$(sed -n 's/^  rate_hz: *\([0-9][0-9.]*\).*/\1/p' "$PKMD_CONFIG" 2>/dev/null | head -n 1)
RATE_HZ=${RATE_HZ:-2000}
# The supervision limits the drives' TPDOs are judged against: pkmd's receive deadline after
# the SYNC [s] and the missing positions it rides through in a row (one more is a fault).
RECEIVE_DEADLINE_S=$(sed -n 's/^  receive_deadline: *\([0-9][0-9.e+-]*\).*/\1/p' "$PKMD_CONFIG" 2>/dev/null | head -n 1)
RECEIVE_DEADLINE_S=${RECEIVE_DEADLINE_S:-300.0e-6}
MAX_MISSING_TPDOS=$(sed -n 's/^  max_missing_tpdos: *\([0-9][0-9]*\).*/\1/p' "$PKMD_CONFIG" 2>/dev/null | head -n 1)
MAX_MISSING_TPDOS=${MAX_MISSING_TPDOS:-3}
SCENARIO_DRIVE_TIMEOUT_MS=${SCENARIO_DRIVE_TIMEOUT_MS:-$(awk -v n="$SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS" -v r="$RATE_HZ" 'BEGIN { printf "%d", n * 1000 / r + 0.5 }')}
SCENARIO_KILL_SLACK_MS=${SCENARIO_KILL_SLACK_MS:-50}
# What switches the drives off when pkmd is killed (phase 2): "heartbeat" (their consumer
# heartbeat of pkmd, the emulated drives' SYNC watchdog off) or "watchdog" (their SYNC watchdog).
SCENARIO_KILL_BY=${SCENARIO_KILL_BY:-heartbeat}
MASTER_HEARTBEAT_TIMEOUT_MS=$(sed -n 's/.*master_heartbeat_timeout_ms: *\([0-9][0-9]*\).*/\1/p' "$PKMD_CONFIG" 2>/dev/null | head -n 1)
MASTER_HEARTBEAT_TIMEOUT_MS=${MASTER_HEARTBEAT_TIMEOUT_MS:-100}
# 95 %: on an idle host the guest ran 250 SYNCs/s with 10-33 overruns in about 1050 cycles; a
# threshold that errs high makes a marginal run a skip, never a failure for load.
SCENARIO_TIMING_MIN_KEPT_PCT=${SCENARIO_TIMING_MIN_KEPT_PCT:-95}
SCENARIO_TIMING_MAX_DEADLINE_MISS_PCT=${SCENARIO_TIMING_MAX_DEADLINE_MISS_PCT:-10}
# Longest SYNC gap a verdict is made with [periods] (sync_gap_is_slow; 0: no such bound).
SCENARIO_TIMING_MAX_STALL_PERIODS=${SCENARIO_TIMING_MAX_STALL_PERIODS:-3}
SCENARIO_TIMING_LABEL=${SCENARIO_TIMING_LABEL:-host timing}
SCENARIO_STARTUP_ATTEMPTS=${SCENARIO_STARTUP_ATTEMPTS:-3}
STARTUP_RETRIES=0
SCENARIO_ENABLE_ATTEMPTS=${SCENARIO_ENABLE_ATTEMPTS:-3}
ENABLE_RETRIES=0
READY_TIMEOUT=${READY_TIMEOUT:-60}
RUN_TIMEOUT=${RUN_TIMEOUT:-300}
SCENARIO_CTL_TIMEOUT=${SCENARIO_CTL_TIMEOUT:-5}
STOP_TIMEOUT=${STOP_TIMEOUT:-30}
# pkm-plant stands in for drives with CPUs of their own, which answer a SYNC within
# microseconds whatever the master does: as root it runs under SCHED_FIFO above pkmd's RT
# thread (80). Measured in the qemu guest: below it (or at normal priority) the emulated drives
# answered only after pkmd's receive deadline in most cycles, the master saw one TPDO in six.
if [ -z "${SCENARIO_PLANT_PRIORITY:-}" ]; then
  SCENARIO_PLANT_PRIORITY=0
  [ "$(id -u)" = 0 ] && command -v chrt >/dev/null 2>&1 && SCENARIO_PLANT_PRIORITY=90
fi
PLANT_CHRT=
[ "$SCENARIO_PLANT_PRIORITY" -gt 0 ] && PLANT_CHRT="chrt -f $SCENARIO_PLANT_PRIORITY"
# candump records what the checks judge: a normal process starved by the RT ones lost frames
# from its receive queue (measured in the guest: 72 of 505 RPDOs missing from a capture). It
# runs at SCHED_FIFO 70 (below pkmd and the drives) with a 4 MiB receive buffer (-r).
DUMP_CHRT=
[ "$SCENARIO_PLANT_PRIORITY" -gt 0 ] && DUMP_CHRT="chrt -f 70"
CANDUMP=${CANDUMP:-$(command -v candump 2>/dev/null || true)}
[ "$CANDUMP" = none ] && CANDUMP=

PLANT_PID=
PKMD_PID=
DUMP_PID=
RUN_PID=
FAILED=
CHECKS=0

now() { cut -d' ' -f1 /proc/uptime; }
T0=$(now)
# Seconds since the start; within_budget FRACTION: less than that share of SCENARIO_BUDGET_S used
# (always, without a budget). A guest slowed tenfold took 184 s for what takes 25 s idle: the
# retries and phase 2 are started only while the budget leaves room for them, so that the
# harness's hard timeout is never what ends a slow run.
elapsed_s() { awk -v a="$T0" -v b="$(now)" 'BEGIN { printf "%.0f", b - a }'; }
within_budget() { [ "$SCENARIO_BUDGET_S" -le 0 ] || awk -v e="$(elapsed_s)" -v f="$1" -v b="$SCENARIO_BUDGET_S" 'BEGIN { exit !(e < f * b) }'; }
say() { echo "scenario [$(awk -v a="$T0" -v b="$(now)" 'BEGIN { printf "%6.1f", b - a }') s]: $*"; }
cannot_run() {
  echo "scenario: cannot run: $*" >&2
  exit 2
}
pass() {
  CHECKS=$((CHECKS + 1))
  say "ok   $*"
}
fail() {
  CHECKS=$((CHECKS + 1))
  FAILED="$FAILED
  - $*"
  echo "$*" >>"$WORK/failed.txt"
  say "FAIL $*"
}
check() { # check "what" command...
  what=$1
  shift
  if "$@"; then pass "$what"; else fail "$what"; fi
}
# Two kinds of checks. Functional ones (check, fail) hold on any machine however slow: the
# drives come up, enable, the motion is accepted, exit codes, a controlled stop, the drives'
# own watchdog after SIGKILL, the frames' layout and counts. Timing-dependent ones (tcheck,
# tfail: the tracking bound, the share of clean cycles, the watchdog's latency) are judged
# only where the guest kept time in that phase (judge_timing); a guest too slow for them
# makes the scenario a skip (exit 77) naming the measured figure, never a failure.
TFAILED=0
tfail() { # tfail PHASE "what"
  CHECKS=$((CHECKS + 1))
  TFAILED=$((TFAILED + 1))
  # One line per failure (a "what" may list one problem per bus on lines of its own).
  printf '%s\t%s\n' "$1" "$(printf '%s' "$2" | tr '\n' ' ')" >>"$WORK/timing-failed.txt"
  say "FAIL (timing-dependent, [$1]) $2"
}
tcheck() { # tcheck PHASE "what" command...
  phase=$1 what=$2
  shift 2
  if "$@"; then pass "$what"; else tfail "$phase" "$what"; fi
}
# A fault late cycles can cause on their own: tracking and supervision limits, missing
# TPDOs, a drive's SYNC/RPDO watchdog (EMCY 0x8100, 0x8250), a lost heartbeat either way (pkmd's
# of a drive; a drive's consumer of pkmd's, EMCY 0x8130: seen on a guest at host load 6-7), and forward
# kinematics failing on positions extrapolated over many missed TPDOs (seen in a guest that
# kept 20 % of its slots). Any other fault (a bus error, a drive's own fault code, a strut
# outside its stroke, an invalid pose or encoder value) is functional.
timing_fault() { # timing_fault CODE MESSAGE (CODE empty: judged by pkmd's log message alone)
  case $1 in
    following_error | velocity_limit | encoder_jump | tpdo_missing | enable_timeout | drive_dropped | current_saturated | rt_overruns | forward_kinematics) return 0 ;;
    drive_fault) case $2 in *"EMCY 0x8100"* | *"EMCY 0x8250"* | *"EMCY 0x8130"* | *"no heartbeat"*) return 0 ;; esac ;;
    "")
      case $2 in
        *"following error exceeded"* | *"strut velocity limit exceeded"* | *"encoder jump"* | *"position TPDOs missing"* | \
          *"did not reach operation enabled in time"* | *"current saturated too long"* | *"overran too many cycles"* | \
          *"drive left operation enabled without a fault"* | *"forward kinematics failed"* | *"EMCY 0x8100"* | *"EMCY 0x8250"* | *"EMCY 0x8130"* | *"no heartbeat"*) return 0 ;;
      esac
      ;;
  esac
  return 1
}
# FAULT_CODE and FAULT_MSG from a status reply (empty when none latched).
read_fault() { # read_fault FILE
  FAULT_CODE=$(tr -d '\n' <"$1" 2>/dev/null | sed -n 's/.*"fault"[[:space:]]*:[[:space:]]*{[^}]*"code"[[:space:]]*:[[:space:]]*"\([^"]*\)".*/\1/p')
  FAULT_MSG=$(tr -d '\n' <"$1" 2>/dev/null | sed -n 's/.*"fault"[[:space:]]*:[[:space:]]*{[^}]*"message"[[:space:]]*:[[:space:]]*"\([^"]*\)".*/\1/p')
}
# A check whose failure follows from the fault latched in FAULT_CODE: timing-dependent if
# late cycles can cause that fault, functional otherwise (or when none is latched).
ccheck() { # ccheck PHASE "what" command...
  phase=$1 what=$2
  shift 2
  if "$@"; then
    pass "$what"
  elif [ -n "${FAULT_CODE:-}" ] && timing_fault "$FAULT_CODE" "${FAULT_MSG:-}"; then
    tfail "$phase" "$what (after a $FAULT_CODE fault: ${FAULT_MSG:-})"
  else
    fail "$what"
  fi
}

# --- processes ---------------------------------------------------------------------------------
# Alive and not a zombie. A child that has exited but was not reaped yet still answers
# kill -0, so look at its state in /proc.
alive() {
  [ -n "$1" ] || return 1
  st=$(sed 's/.*) //; s/ .*//' "/proc/$1/stat" 2>/dev/null) || return 1
  [ -n "$st" ] && [ "$st" != Z ] && [ "$st" != X ]
}
# Wait up to $2 seconds (in 0.1 s steps) for process $1 to end; then reap it and set EXIT_CODE.
# Returns 1 (EXIT_CODE empty) if it is still running.
wait_exit() {
  pid=$1
  n=$(($2 * 10))
  while alive "$pid" && [ "$n" -gt 0 ]; do
    sleep 0.1
    n=$((n - 1))
  done
  EXIT_CODE=
  alive "$pid" && return 1
  wait "$pid"
  EXIT_CODE=$?
  return 0
}
stop_process() { # TERM, then KILL after 10 s; only processes this script started
  [ -n "$1" ] || return 0
  alive "$1" || {
    wait "$1" 2>/dev/null
    return 0
  }
  kill -TERM "$1" 2>/dev/null
  wait_exit "$1" 10 || {
    kill -KILL "$1" 2>/dev/null
    wait "$1" 2>/dev/null
  }
}
cleanup() {
  stop_process "$RUN_PID"
  stop_process "$DUMP_PID"
  stop_process "$PKMD_PID"
  stop_process "$PLANT_PID"
}
trap cleanup EXIT
trap 'say "interrupted"; exit 1' INT TERM

# --- helpers -----------------------------------------------------------------------------------
# The number after "key": in a JSON text (the first occurrence; a flat search, good enough for
# the replies' scalars: no jq in the guest).
json_number() {
  sed -n "s/.*\"$1\"[[:space:]]*:[[:space:]]*\(-\{0,1\}[0-9][0-9.eE+-]*\).*/\1/p" "$2" | head -n 1
}
json_string() {
  sed -n "s/.*\"$1\"[[:space:]]*:[[:space:]]*\"\([^\"]*\)\".*/\1/p" "$2" | head -n 1
}
json_is_null() { grep -q "\"$1\"[[:space:]]*:[[:space:]]*null" "$2"; }
le() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a + 0 <= b + 0) }'; }
# H = a non-negative decimal ("1", "1.0", "1.02") in hundredths, by the shell alone: no process
# (the kill phase reads the motion's progress with it).
hundredths() {
  _i=${1%%.*}
  _f=${1#"$_i"}
  _f=${_f#.}00
  _f=${_f%"${_f#??}"}
  H=$((${_i:-0} * 100 + 1$_f - 100))
}
tail_log() {
  [ -s "$1" ] || return 0
  echo "----- last lines of $1"
  tail -n 40 "$1"
}
# Retry a pkmctl request until it succeeds or $1 seconds pass; the reply goes to file $2.
ctl_until() {
  secs=$1
  out=$2
  shift 2
  n=$((secs * 10))
  while [ "$n" -gt 0 ]; do
    if ctl_json "$@" >"$out" 2>&1; then return 0; fi
    alive "$PKMD_PID" || return 1
    sleep 0.1
    n=$((n - 1))
  done
  return 1
}
# Poll status until its "state" is $1 (at most $2 seconds, by the clock: a starved guest runs
# pkmctl slowly); the last reply in $3. Every 0.3 s: each pkmctl is a process start.
wait_state() {
  until_t=$(awk -v a="$(now)" -v b="$2" 'BEGIN { print a + b }')
  ST=
  while :; do
    ctl_json status >"$3" 2>&1
    ST=$(json_string state "$3")
    [ "$ST" = "$1" ] && return 0
    [ "$ST" = faulted ] && return 1
    alive "$PKMD_PID" || return 1
    le "$until_t" "$(now)" && return 1
    sleep 0.3
  done
}
# The machine state pkmd logged last ("holding", "moving", "faulted", ...).
pkmd_state() { sed -n 's/.*\] state: \([a-z]*\).*/\1/p' "$1" | tail -n 1; }
# The per-drive records of a pkm-plant --summary-json file, one line per drive:
#   drive node state output_enabled sync_timeouts rpdo_timeouts emcy_sent last_emcy
plant_drives() {
  awk '
    function val(line) { sub(/^[^:]*:[[:space:]]*/, "", line); sub(/,[[:space:]]*$/, "", line); gsub(/"/, "", line); return line }
    /"drive":/ { if (d != "") print d, node, state, out, sto, rto, emcy, last; d = val($0) }
    /"node_id":/ { node = val($0) }
    /"state":/ { state = val($0) }
    /"output_enabled":/ { out = val($0) }
    /"sync_timeouts":/ { sto = val($0) }
    /"rpdo_timeouts":/ { rto = val($0) }
    /"emcy_sent":/ { emcy = val($0) }
    /"last_emcy":/ { last = val($0) }
    END { if (d != "") print d, node, state, out, sto, rto, emcy, last }' "$1"
}
# Start the plant and pkmd, wait for the control socket, enable, set the mode. $1: tag.
# Returns 0 when enabled; 3 when pkmd runs and answers but the drives are not enabled; 1 when
# pkmd is not up (or the plant did not start).
bring_up() {
  tag=$1
  plant_start "$tag"
  sleep 1
  check "[$tag] pkm-plant runs on $PKMD_BUSES (clock $SCENARIO_PLANT_CLOCK, ${PLANT_CHRT:-normal scheduling})" alive "$PLANT_PID" || return 1
  # The drives come up over CANopen (SDO configuration, NMT start) inside pkmd's cycles; pkmd
  # logs "ready" then. A start-up that fails on an SDO timeout (supervision.sdo_timeout per
  # exchange, sent 3 times) is retried
  # with a fresh pkmd up to SCENARIO_STARTUP_ATTEMPTS times: an emulated CPU stalls for tens of
  # milliseconds at times (the first cycles also run code qemu translates for the first time).
  # Every attempt is reported; any other start-up failure is not retried.
  attempt=1
  # The first run's start-up on the wire: the commissioning SDOs and pkmd's heartbeat.
  if [ -n "$CANDUMP" ] && [ "$tag" = run ]; then dump_start "startup-$tag"; fi
  while :; do
    rm -f "$SOCK"
    pkmd_start "$WORK/pkmd-$tag.log"
    n=$((READY_TIMEOUT * 10))
    while [ "$n" -gt 0 ] && alive "$PKMD_PID" && ! grep -q 'drives up over CANopen' "$WORK/pkmd-$tag.log"; do
      sleep 0.1
      n=$((n - 1))
    done
    if grep -q 'drives up over CANopen' "$WORK/pkmd-$tag.log"; then
      pass "[$tag] pkmd brought the drives up over CANopen (attempt $attempt)"
      if [ -n "$DUMP_PID" ] && [ "$tag" = run ]; then
        sleep 0.5  # a heartbeat period of pkmd's after the NMT start
        stop_process "$DUMP_PID"
        DUMP_PID=
        check_commissioning_frames "$WORK/candump-startup-$tag.log"
      fi
      break
    fi
    why=$(grep -E '\[(error|critical)\]' "$WORK/pkmd-$tag.log" | head -n 3 | sed 's/^\[[^]]*\] \[pkmd\] //' | tr '\n' ' ')
    if alive "$PKMD_PID"; then
      fail "[$tag] pkmd did not bring the drives up within ${READY_TIMEOUT}s"
      return 1
    fi
    wait "$PKMD_PID"
    rc=$?
    PKMD_PID=
    cp "$WORK/pkmd-$tag.log" "$WORK/pkmd-$tag-attempt$attempt.log"
    if echo "$why" | grep -q 'SDO timeout'; then
      if [ "$attempt" -lt "$SCENARIO_STARTUP_ATTEMPTS" ]; then
        say "note [$tag] start-up attempt $attempt failed on an SDO timeout (emulated timing), again: $why"
        STARTUP_RETRIES=$((STARTUP_RETRIES + 1))
        attempt=$((attempt + 1))
        continue
      fi
      # Every attempt timed out on an SDO answer: the guest stalled past the SDO timeout each time.
      tfail "$tag" "[$tag] pkmd brought the drives up (every one of $attempt attempts ended on an SDO timeout): $why"
      echo "stalls past the SDO timeout in each of $attempt start-ups" >"$WORK/timing-$tag.slow"
      return 1
    fi
    fail "[$tag] pkmd exited ($rc) before the drives were up (attempt $attempt): $why"
    return 1
  done
  if ctl_until "$READY_TIMEOUT" "$WORK/$tag-status0.json" status; then
    pass "[$tag] pkmd answers on its control socket"
  else
    fail "[$tag] pkmd did not answer 'status' within ${READY_TIMEOUT}s"
    return 1
  fi
  # Telemetry from the enable on: printed (t, state, q, currents) if the drives do not hold.
  ctl_json record start "$WORK/$tag-telemetry.csv" >/dev/null 2>&1 || true
  # An enable that ends in a fault late cycles can cause (a drive's SYNC watchdog, a following
  # error while the brakes open) is tried again, up to SCENARIO_ENABLE_ATTEMPTS times: the
  # checks after it (the run, SIGTERM, the drives' watchdog) need enabled drives.
  attempt=1
  while :; do
    ctl_json enable >"$WORK/$tag-enable.json" 2>&1
    if grep -q '"ok"[[:space:]]*:[[:space:]]*true' "$WORK/$tag-enable.json"; then
      pass "[$tag] enable accepted (attempt $attempt)"
    else
      fail "[$tag] enable refused: $(cat "$WORK/$tag-enable.json")"
      return 3
    fi
    # "enabled" = every drive in operation enabled, at standstill.
    if wait_state enabled 20 "$WORK/$tag-status1.json"; then
      pass "[$tag] drives in operation enabled (state enabled)"
      break
    fi
    read_fault "$WORK/$tag-status1.json"
    if [ -n "$FAULT_CODE" ] && timing_fault "$FAULT_CODE" "$FAULT_MSG" && [ "$attempt" -lt "$SCENARIO_ENABLE_ATTEMPTS" ] && within_budget 0.7; then
      say "note [$tag] enable attempt $attempt ended in a $FAULT_CODE fault (${FAULT_MSG}), a fault late cycles cause; enable again"
      ENABLE_RETRIES=$((ENABLE_RETRIES + 1))
      attempt=$((attempt + 1))
      continue
    fi
    ccheck "$tag" "[$tag] drives in operation enabled within 20 s (state: ${ST:-none}${FAULT_CODE:+, fault $FAULT_CODE: $FAULT_MSG}; attempt $attempt)" false
    ctl_json record stop >/dev/null 2>&1 || true
    if [ -s "$WORK/$tag-telemetry.csv" ]; then
      echo "----- telemetry before the fault (t, state, q1..q6 [m], i1..i6 [A], fresh: bit j-1 = drive j's TPDO in time)"
      cut -d, -f1,2,10-15,22-28 "$WORK/$tag-telemetry.csv" | grep -v ',faulted,' | tail -n 60
    fi
    echo "----- loop statistics until the fault ($SCENARIO_TIMING_LABEL)"
    ctl stats 2>&1 | tee "$WORK/stats-$tag.txt" || true
    return 3
  done
  if ctl_json mode "$SCENARIO_MODE" >"$WORK/$tag-mode.json" 2>&1; then
    pass "[$tag] mode $SCENARIO_MODE"
  else
    fail "[$tag] mode $SCENARIO_MODE refused: $(cat "$WORK/$tag-mode.json")"
  fi
  return 0
}
# SIGTERM the plant; its JSON summary must appear.
plant_stop() { # $1: tag
  kill -TERM "$PLANT_PID" 2>/dev/null
  if wait_exit "$PLANT_PID" 10; then
    check "[$1] pkm-plant exits 0 on SIGTERM (got $EXIT_CODE)" [ "$EXIT_CODE" = 0 ]
  else
    fail "[$1] pkm-plant still running 10 s after SIGTERM"
    stop_process "$PLANT_PID"
  fi
  PLANT_PID=
  [ -s "$WORK/plant-$1.json" ] || {
    fail "[$1] pkm-plant wrote no summary ($WORK/plant-$1.json)"
    return 1
  }
  echo "----- pkm-plant summary [$1]"
  sed -n '/^pkm-plant summary/,$p' "$WORK/plant-$1.log"
  return 0
}
# The frame checks on a candump -L capture of every bus (phase 1). Prints a table per bus and
# returns the problems, one a line, on stdout after a line "PROBLEMS"; a problem late cycles
# alone can cause (frames moved into the neighbouring cycle) starts with "TIMING ".
analyse_frames() { # capture
  awk -v buses="$PKMD_BUSES" -v min_exact="$SCENARIO_MIN_EXACT_CYCLES" -v rate="$RATE_HZ" -v label="$SCENARIO_TIMING_LABEL" '
    function hex(n) { return sprintf("%03X", n) }
    BEGIN {
      nb = split(buses, B, " ")
      for (i = 1; i <= nb; i++) {
        b = B[i]; first = 2 * (i - 1) + 1; second = first + 1
        bus_index[b] = i
        # allowed[bus, id] = data length
        allowed[b, "080"] = 0
        t1[b] = hex(384 + first); t2[b] = hex(384 + second); r[b] = hex(512 + first)
        allowed[b, t1[b]] = 4; allowed[b, t2[b]] = 4; allowed[b, r[b]] = 4
        allowed[b, hex(640 + first)] = 2; allowed[b, hex(640 + second)] = 2
        allowed[b, hex(768 + first)] = 2; allowed[b, hex(768 + second)] = 2
        allowed[b, hex(1792 + first)] = 1; allowed[b, hex(1792 + second)] = 1
        allowed[b, "77F"] = 1  # the heartbeat of pkmd (NMT master, node 127), which the drives consume
      }
    }
    {
      b = $2; split($3, f, "#"); id = toupper(f[1]); len = length(f[2]) / 2
      if (!(b in bus_index)) next
      count[b, id, len]++
      if (!((b, id) in allowed)) { bad[b] = bad[b] " " id "(" len ")"; nbad[b]++ }
      else if (allowed[b, id] != len) { badlen[b] = badlen[b] " " id "(" len ")"; nbadlen[b]++ }
      if (id == "080") {
        t = $1; gsub(/[()]/, "", t)
        if (!started[b]) t_first[b] = t
        t_last[b] = t
        if (started[b]) {
          cycles[b]++
          if (c1[b] == 1 && c2[b] == 1 && cr[b] == 1) exact[b]++
          else shape[b, c1[b] "/" c2[b] "/" cr[b]]++
        }
        started[b] = 1; syncs[b]++; c1[b] = 0; c2[b] = 0; cr[b] = 0
      } else if (started[b]) {
        if (id == t1[b]) { c1[b]++; n1[b]++ }
        else if (id == t2[b]) { c2[b]++; n2[b]++ }
        else if (id == r[b]) { cr[b]++; nr[b]++ }
      }
    }
    END {
      for (i = 1; i <= nb; i++) {
        b = B[i]
        printf "%s: %d SYNCs, %d whole cycles, %d with exactly one %s, one %s, one %s (%.1f %%); frames after the first SYNC: %s %d, %s %d, %s %d\n",
          b, syncs[b], cycles[b], exact[b], t1[b], t2[b], r[b], cycles[b] ? 100 * exact[b] / cycles[b] : 0,
          t1[b], n1[b], t2[b], n2[b], r[b], nr[b]
        if (cycles[b] > 0 && t_last[b] > t_first[b])
          printf "  %s: %.0f SYNCs/s over %.2f s (control.rate_hz %s; %s)\n", b, cycles[b] / (t_last[b] - t_first[b]), t_last[b] - t_first[b], rate, label
        for (k in shape) { split(k, s, SUBSEP); if (s[1] == b) printf "  %d cycles with %s/%s/%s = %s\n", shape[k], t1[b], t2[b], r[b], s[2] }
        for (k in count) { split(k, s, SUBSEP); if (s[1] == b) printf "  %s %s [%d bytes]: %d frames\n", b, s[2], s[3], count[k] }
      }
      print "PROBLEMS"
      for (i = 1; i <= nb; i++) {
        b = B[i]
        if (cycles[b] < 100) printf "%s: only %d whole cycles captured (< 100)\n", b, cycles[b]
        if (nbad[b]) printf "%s: %d frames with unexpected COB-IDs:%s\n", b, nbad[b], substr(bad[b], 1, 200)
        if (nbadlen[b]) printf "%s: %d frames with a wrong data length:%s\n", b, nbadlen[b], substr(badlen[b], 1, 200)
        if (cycles[b] && 100 * exact[b] / cycles[b] < min_exact)
          printf "TIMING %s: %.1f %% of cycles have exactly one of each of %s %s %s (< %d %%)\n", b, 100 * exact[b] / cycles[b], t1[b], t2[b], r[b], min_exact
        d1 = n1[b] - cycles[b]; d2 = n2[b] - cycles[b]; dr = nr[b] - cycles[b]
        if (d1 < -2 || d1 > 2 || d2 < -2 || d2 > 2 || dr < -2 || dr > 2)
          printf "%s: over %d cycles %d x %s, %d x %s, %d x %s (each should be the cycle count, +-2)\n", b, cycles[b], n1[b], t1[b], n2[b], t2[b], nr[b], r[b]
      }
    }' "$1"
}
# The commissioning on the wire (candump -L of the start-up): NMT reset communication to all
# nodes; per drive its SDO exchange that maps the position TPDO (download 0x1A00:01 =
# 0x60640020) and the upload that reads it back; pkmd's own heartbeat (node 127, 0x77F).
check_commissioning_frames() { # capture
  cap=$1
  check "[run] candump of the start-up: NMT reset communication (000#8200)" grep -q ' 000#8200$' "$cap"
  node=1
  while [ "$node" -le "$PKMD_DRIVES" ]; do
    check "[run] candump: node $node's TPDO1 mapped by SDO (60$node#23001A0120006460) and read back (60$node#40001A01...)" \
      sh -c "grep -q ' 60$node#23001A0120006460\$' '$cap' && grep -q ' 60$node#40001A01' '$cap'"
    node=$((node + 1))
  done
  n=$(grep -c ' 77F#' "$cap")
  check "[run] candump: pkmd's heartbeat on 0x77F ($n frames)" [ "$n" -gt 0 ]
  echo "----- start-up on the wire: $(grep -c ' 60[0-9A-F]#' "$cap") SDO requests, $(grep -c ' 58[0-9A-F]#' "$cap") responses, $n master heartbeats"
}

# Reaction of each drive to the SIGKILL, from a candump -L capture of every bus: the time from
# its bus's last SYNC to its first EMCY after that SYNC (an EMCY before it, e.g. an earlier
# watchdog trip on a stall that an enable then reset, is not the reaction to the kill). One line
# per node:
#   node bus last_sync_time emcy_time delay_ms emcy_code
kill_reactions() { # capture
  # Hex decoded by hand: awk implementations differ on "0x.." strings.
  awk -v buses="$PKMD_BUSES" '
    function hexval(s,   i, c, v) { v = 0; s = toupper(s); for (i = 1; i <= length(s); i++) { c = index("0123456789ABCDEF", substr(s, i, 1)) - 1; v = v * 16 + c } return v }
    BEGIN { nb = split(buses, B, " "); for (i = 1; i <= nb; i++) bus_index[B[i]] = i }
    {
      t = $1; gsub(/[()]/, "", t); b = $2; split($3, f, "#"); id = toupper(f[1])
      if (!(b in bus_index)) next
      if (id == "080") { last[b] = t; for (k in seen) if (on_bus[k] == b) delete seen[k]; next }
      v = hexval(id)
      if (v > 128 && v < 256 && length(f[2]) == 16 && last[b] != "") {
        node = v - 128
        if (node in seen) next
        code = substr(f[2], 3, 2) substr(f[2], 1, 2)
        if (code == "0000") next
        seen[node] = 1; on_bus[node] = b
        line[node] = sprintf("%d %s %s %s %.3f 0x%s", node, b, last[b], t, (t - last[b]) * 1000, code)
      }
    }
    END { for (node in seen) print line[node] }' "$1" | sort -n
}
# The SYNCs of a candump -L capture: the lowest rate of any bus against control.rate_hz [%]
# and the largest gap between two SYNCs on one bus [ms]: "KEPT_PCT MAX_GAP_MS", or nothing.
sync_timing() { # capture
  awk -v buses="$PKMD_BUSES" -v rate="$RATE_HZ" '
    BEGIN { nb = split(buses, B, " "); for (i = 1; i <= nb; i++) bus_index[B[i]] = i }
    {
      b = $2; split($3, f, "#")
      if (!(b in bus_index) || toupper(f[1]) != "080") next
      t = $1; gsub(/[()]/, "", t)
      if (n[b] && t - last[b] > gap) gap = t - last[b]
      if (!n[b]) first[b] = t
      last[b] = t; n[b]++
    }
    END {
      kept = -1
      for (i = 1; i <= nb; i++) {
        b = B[i]
        if (n[b] < 2 || last[b] <= first[b]) continue
        k = 100 * (n[b] - 1) / ((last[b] - first[b]) * rate)
        if (kept < 0 || k < kept) kept = k
      }
      if (kept >= 0) printf "%.1f %.1f\n", kept, gap * 1000
    }' "$1"
}
# The drives' answers in a candump -L capture: the longest run of cycles in which one drive's
# position TPDO (0x181 + node - 1) came later than the receive deadline after the cycle's
# scheduled start, or not at all: "RUN NODE", or nothing. A run longer than the missing positions pkmd rides
# through is the emulated drive answering late (its process starved on the emulated CPU), not
# pkmd: pkmd sent the SYNCs; were the TPDOs on the bus in time and pkmd faulted all the same,
# that stays a defect.
late_tpdo_runs() { # capture
  # Late as pkmd counts it: after the receive deadline from the cycle's scheduled start, not
  # from the SYNC on the wire (which leaves a wake-up latency after it). The schedule is the
  # SYNCs' grid of control periods, placed at the earliest SYNC (first pass over the capture).
  awk -v buses="$PKMD_BUSES" -v deadline="$RECEIVE_DEADLINE_S" -v period="$(awk -v r="$RATE_HZ" 'BEGIN { print 1 / r }')" '
    function hexval(s,   i, c, v) { v = 0; s = toupper(s); for (i = 1; i <= length(s); i++) { c = index("0123456789ABCDEF", substr(s, i, 1)) - 1; v = v * 16 + c } return v }
    function grid(b, t,   k) { k = int((t - s0[b]) / period + 0.5); return s0[b] + k * period }
    function close_cycle(b,   n) {
      for (n in on_bus) if (on_bus[n] == b) {
        run[n] = (n in ontime) ? 0 : run[n] + 1
        if (run[n] > best) { best = run[n]; best_node = n }
        delete ontime[n]
      }
    }
    BEGIN { nb = split(buses, B, " "); for (i = 1; i <= nb; i++) bus_index[B[i]] = i; best = 0; deadline += 0; period += 0 }
    {
      t = $1; gsub(/[()]/, "", t); b = $2; split($3, f, "#"); id = toupper(f[1])
      if (!(b in bus_index)) next
      if (NR == FNR) {
        if (id != "080") next
        if (!(b in s0)) s0[b] = t
        off = t - grid(b, t)
        if (!(b in lead) || off < lead[b]) lead[b] = off
        next
      }
      if (id == "080") { if (b in start) close_cycle(b); start[b] = grid(b, t) + lead[b]; next }
      v = hexval(id)
      if (v > 384 && v < 512 && (b in start)) {
        n = v - 384; on_bus[n] = b
        if (t - start[b] <= deadline) ontime[n] = 1
      }
    }
    END { if (best_node != "") printf "%d %d\n", best, best_node }' "$1" "$1"
}
# Whether a drive's run of RUN late TPDOs on the wire means the guest was too slow for a
# verdict: pkmd faults after MAX missing positions in a row, and its count (its own cycle
# grid, its read at the deadline) and the capture's may differ by a cycle: a run of MAX on
# the wire was seen by pkmd as MAX + 1 and faulted (a CI run on a busy host: 13 on the wire,
# max_missing_tpdos 13, tpdo_missing). A run one short of the limit is still pkmd's to ride.
late_run_is_slow() { # RUN MAX
  [ "$1" -ge "$2" ]
}
# Whether a gap between two SYNCs (pkmd's cycle not scheduled for that long) is longer than the
# motion can ride: the drives hold the last current while the path goes on, and after the stall
# the loop (8 Hz crossover at 250 Hz) takes tens of ms to catch up; the benchmark tracks to
# 4.2 mm in the guest against its 10 mm following-error limit. A CI run stalled 26.3 ms in its
# run phase (10 TPDOs late in a row, under max_missing_tpdos) and tripped the following error on
# drive 1: the guest's, not pkmd's. The bound, 3 periods (12 ms at 250 Hz), is under half of
# that stall; a run with shorter stalls is judged as before. GAP_MS PERIOD_MS MAX_PERIODS.
sync_gap_is_slow() {
  awk -v g="$1" -v p="$2" -v n="$3" 'BEGIN { exit !(n > 0 && g + 0 >= n * p) }'
}
# Whether the guest kept time in a phase well enough for its timing-dependent verdicts to mean
# anything, from what it achieved there: the share of the cycle's slots pkmd kept (its stats:
# cycles against cycles + missed cycles; the SYNCs on the buses against control.rate_hz), the
# share of cycles whose TPDOs missed the receive deadline, the largest gap between two SYNCs
# against the drives' watchdog (a gap that long trips the drives whatever pkmd does), and the
# longest run of a drive's late TPDOs on the bus against the missing positions pkmd rides
# through (a run that long faults the motion whatever pkmd does).
# Writes timing-PHASE.txt: "ok FIGURES" or "slow THE FIGURE AND ITS THRESHOLD; FIGURES".
judge_timing() { # judge_timing PHASE STATS_TEXT CAPTURE
  jt_phase=$1 jt_stats=$2 jt_capture=$3
  figures=
  slow=
  if [ -s "$WORK/timing-$jt_phase.slow" ]; then slow=$(cat "$WORK/timing-$jt_phase.slow"); fi
  if [ -s "$jt_stats" ]; then
    # shellcheck disable=SC2046 # four numbers
    set -- $(awk '/^cycles / { c = $2 } /^missed cycles / { m = $3 } /^receive deadline misses / { d = $4 }
      END { if (c > 0) printf "%.1f %.1f %d %d", 100 * c / (c + m), 100 * d / c, c, m }' "$jt_stats")
    if [ $# -eq 4 ]; then
      figures="pkmd kept $1 % of the ${RATE_HZ} Hz cycle slots ($3 run, $4 missed), TPDOs missed the receive deadline in $2 % of cycles"
      le "$SCENARIO_TIMING_MIN_KEPT_PCT" "$1" || slow="${slow:+$slow; }pkmd kept $1 % of the ${RATE_HZ} Hz cycle slots (>= $SCENARIO_TIMING_MIN_KEPT_PCT % needed)"
      le "$2" "$SCENARIO_TIMING_MAX_DEADLINE_MISS_PCT" || slow="${slow:+$slow; }TPDOs missed the receive deadline in $2 % of cycles (<= $SCENARIO_TIMING_MAX_DEADLINE_MISS_PCT % needed)"
    fi
  fi
  st_out=
  if [ -n "$CANDUMP" ] && [ -s "$jt_capture" ]; then st_out=$(sync_timing "$jt_capture"); fi
  if [ -n "$st_out" ]; then
    # shellcheck disable=SC2086 # two numbers
    set -- $st_out
    figures="${figures:+$figures, }SYNCs at $1 % of ${RATE_HZ}/s on the slowest bus, largest SYNC gap $2 ms"
    le "$SCENARIO_TIMING_MIN_KEPT_PCT" "$1" || slow="${slow:+$slow; }the buses saw $1 % of the ${RATE_HZ} SYNCs/s (>= $SCENARIO_TIMING_MIN_KEPT_PCT % needed)"
    awk -v a="$2" -v b="$SCENARIO_DRIVE_TIMEOUT_MS" 'BEGIN { exit !(a + 0 < b + 0) }' ||
      slow="${slow:+$slow; }a SYNC gap of $2 ms (< the drives' ${SCENARIO_DRIVE_TIMEOUT_MS} ms watchdog needed)"
    jt_period_ms=$(awk -v r="$RATE_HZ" 'BEGIN { printf "%.3f", 1000 / r }')
    ! sync_gap_is_slow "$2" "$jt_period_ms" "$SCENARIO_TIMING_MAX_STALL_PERIODS" ||
      slow="${slow:+$slow; }pkmd's cycle stalled $2 ms between two SYNCs (< $SCENARIO_TIMING_MAX_STALL_PERIODS periods of $jt_period_ms ms needed: longer than the motion's tracking margin rides through)"
    lt_out=$(late_tpdo_runs "$jt_capture")
    if [ -n "$lt_out" ]; then
      # shellcheck disable=SC2086 # two numbers
      set -- $lt_out
      figures="$figures, longest run of late TPDOs $1 cycles (node $2)"
      late_run_is_slow "$1" "$MAX_MISSING_TPDOS" &&
        slow="${slow:+$slow; }node $2's TPDOs came later than the receive deadline ($RECEIVE_DEADLINE_S s after the SYNC) or not at all in $1 cycles in a row (< $MAX_MISSING_TPDOS needed: the missing positions pkmd rides through, less the cycle by which its count and the capture's may differ)"
    fi
  fi
  [ -n "$figures" ] || [ -n "$slow" ] || slow="no timing figures measured"
  if [ -n "$slow" ]; then
    echo "slow $slow${figures:+; measured: $figures}" >"$WORK/timing-$jt_phase.txt"
  else
    echo "ok $figures" >"$WORK/timing-$jt_phase.txt"
  fi
  say "guest timing [$jt_phase]: $(cat "$WORK/timing-$jt_phase.txt")"
}

# --- preconditions -----------------------------------------------------------------------------
for b in "$PKMD" "$PKM_PLANT" "$PKMCTL"; do
  command -v "$b" >/dev/null 2>&1 || cannot_run "$b not found (set PKMD, PKM_PLANT, PKMCTL)"
done
[ -r "$PKMD_CONFIG" ] || cannot_run "config $PKMD_CONFIG not readable (set PKMD_CONFIG)"
for bus in $PKMD_BUSES; do
  [ -e "/sys/class/net/$bus" ] || cannot_run "bus $bus does not exist (scripts/vcan-setup create)"
  flags=$(cat "/sys/class/net/$bus/flags")
  [ $((flags & 1)) -eq 1 ] || cannot_run "bus $bus is down (ip link set dev $bus up)"
done
WORK=${SCENARIO_WORKDIR:-$(mktemp -d "${TMPDIR:-/tmp}/pkmd-scenario.XXXXXX")}
mkdir -p "$WORK" || cannot_run "cannot create $WORK"
rm -f "$WORK/failed.txt" "$WORK/timing-failed.txt" "$WORK"/timing-*.txt "$WORK"/timing-*.slow "$WORK/skipped.txt"
SOCK=$WORK/pkmd.sock
# --- how fast the guest is, before anything runs ----------------------------------------------
# pkm-plant's self-test (drives, plant, master and motion core in one process, lockstep on
# loopback buses: simulated time, so only the CPU it gets decides how long it takes): the wall
# time per 2 kHz period. 0.83 ms in an emulated guest on an idle 2-core host (31 us on the host
# itself). A guest slower than SCENARIO_TIMING_MAX_SELFTEST_US stalls for longer than the
# drives' 10-period watchdog while enabling (measured: every enable tripped it when the guest
# kept 20 % of its slots): the drives' watchdog is then lengthened to
# SCENARIO_SLOW_SYNC_TIMEOUT_PERIODS, which changes none of the functional verdicts (each drive
# still has to disable itself after the SIGKILL), and phase 2 kills at standstill.
GUEST_SLOW=
SELFTEST_US=
st_line=$("$PKM_PLANT" --self-test --duration 0.5 2>/dev/null | grep 'pkm-plant summary' | head -n 1)
SELFTEST_US=$(echo "$st_line" | sed -n 's/.*wall \([0-9.]*\) s.* \([0-9]*\) periods.*/\1 \2/p' | awk '$2 > 0 { printf "%.0f", $1 * 1e6 / $2 }')
if [ -n "$SELFTEST_US" ]; then
  if le "$SELFTEST_US" "$SCENARIO_TIMING_MAX_SELFTEST_US"; then
    say "guest speed: pkm-plant self-test $SELFTEST_US us per 2 kHz period (<= $SCENARIO_TIMING_MAX_SELFTEST_US us: not slow)"
  else
    GUEST_SLOW="pkm-plant self-test $SELFTEST_US us per 2 kHz period (> $SCENARIO_TIMING_MAX_SELFTEST_US us)"
    say "guest speed: slow, $GUEST_SLOW"
  fi
else
  say "guest speed: pkm-plant --self-test gave no figure (${st_line:-no summary})"
fi
# The drives' watchdog for a slow guest (unless given).
slow_watchdog() { # slow_watchdog WHY
  [ -z "$WATCHDOG_GIVEN" ] || return 0
  [ "$SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS" != 0 ] || return 0  # off: the heartbeat acts
  [ "$SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS" -lt "$SCENARIO_SLOW_SYNC_TIMEOUT_PERIODS" ] || return 0
  SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS=$SCENARIO_SLOW_SYNC_TIMEOUT_PERIODS
  [ -n "$WATCHDOG_GIVEN_MS" ] || SCENARIO_DRIVE_TIMEOUT_MS=$(awk -v n="$SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS" -v r="$RATE_HZ" 'BEGIN { printf "%d", n * 1000 / r + 0.5 }')
  say "note: the drives' watchdog lengthened to $SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS periods = $SCENARIO_DRIVE_TIMEOUT_MS ms: $1"
}
[ -z "$GUEST_SLOW" ] || slow_watchdog "$GUEST_SLOW"
say "buses: $PKMD_BUSES; config: $PKMD_CONFIG (control.rate_hz $RATE_HZ); mode: $SCENARIO_MODE; require-rt: $PKMD_REQUIRE_RT; drives' watchdog $SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS periods = $SCENARIO_DRIVE_TIMEOUT_MS ms; work: $WORK"
[ -n "$CANDUMP" ] || say "no candump: the frame checks are skipped"

# --- phase 1: plant and daemon up, enabled -----------------------------------------------------
FAULT_CODE=
FAULT_MSG=
bring_up run
up=$?
if [ "$up" = 0 ]; then
  # --- the benchmark circle, a capture of every bus ------------------------------------------
  if [ -n "$CANDUMP" ]; then
    dump_start run -n "$SCENARIO_CAPTURE_FRAMES"  # -n: stop after that many frames
  fi
  t_run=$(now)
  ctl_json run benchmark --wait >"$WORK/run.json" 2>&1 &
  RUN_PID=$!
  if [ "$SCENARIO_STOP" = during ]; then
    if wait_state moving 20 "$WORK/run-status.json"; then
      sleep 2
      read_fault "$WORK/run-status.json"
      ccheck run "still moving when SIGTERM is sent" alive "$RUN_PID"
    else
      read_fault "$WORK/run-status.json"
      ccheck run "the benchmark started moving (state: ${ST:-none})" false
    fi
  else
    run_rc=
    if wait_exit "$RUN_PID" "$RUN_TIMEOUT"; then
      RUN_PID=
      run_rc=$EXIT_CODE
    fi
    took=$(awk -v a="$t_run" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }')
    ctl_json status >"$WORK/status2.json" 2>&1
    # The outcome depends on the fault latched, if any: one late cycles can cause makes the
    # checks that follow from it timing-dependent.
    read_fault "$WORK/status2.json"
    if [ -n "$run_rc" ]; then
      ccheck run "pkmctl run benchmark --wait exits 0 (motion completed; took $took s)" [ "$run_rc" = 0 ]
    else
      fail "benchmark run still running after ${RUN_TIMEOUT}s"
    fi
    outcome=$(json_string outcome "$WORK/status2.json")
    ccheck run "benchmark motion completed (outcome: ${outcome:-none})" [ "$outcome" = completed ]
    err=$(json_number max_error_um "$WORK/status2.json")
    if [ -z "$err" ]; then
      fail "status has no max_error_um: $(tr -d '\n' <"$WORK/status2.json" | cut -c 1-300)"
    else
      tcheck run "largest tracking error $err um <= $SCENARIO_MAX_TRACKING_UM um" le "$err" "$SCENARIO_MAX_TRACKING_UM"
    fi
    if json_is_null fault "$WORK/status2.json"; then
      pass "no fault latched"
    else
      ccheck run "no fault latched (${FAULT_CODE:-?}: ${FAULT_MSG:-?})" false
      ctl_json record stop >/dev/null 2>&1 || true
      if [ -s "$WORK/run-telemetry.csv" ]; then
        echo "----- telemetry before the fault (t, state, e1..e6 [um], fresh: bit j-1 = drive j's TPDO in time)"
        grep -v ',faulted,' "$WORK/run-telemetry.csv" | tail -n 40 |
          awk -F, '{ printf "%s %s", $1, $2; for (i = 16; i <= 21; i++) printf " %.0f", $i * 1e6; printf " %s\n", $28 }'
      fi
    fi
    st=$(json_string state "$WORK/status2.json")
    ccheck run "back at standstill, drives still enabled (state: ${st:-none})" [ "$st" = enabled ]
  fi
  [ -z "$DUMP_PID" ] || wait_exit "$DUMP_PID" 5 || stop_process "$DUMP_PID"
  DUMP_PID=
fi
if [ "$up" = 0 ] || [ "$up" = 3 ]; then
  echo "----- loop statistics ($SCENARIO_TIMING_LABEL)"
  ctl stats 2>&1 | tee "$WORK/stats-run.txt"
  echo "-----"
  ctl_json status >"$WORK/status-before-term.json" 2>&1
  state_before_term=$(json_string state "$WORK/status-before-term.json")

  # --- SIGTERM: controlled stop, exit 0 ---------------------------------------------------------
  kill -TERM "$PKMD_PID" 2>/dev/null
  if wait_exit "$PKMD_PID" "$STOP_TIMEOUT"; then
    check "pkmd exits 0 after SIGTERM, got $EXIT_CODE" [ "$EXIT_CODE" = 0 ]
  else
    fail "pkmd still running ${STOP_TIMEOUT}s after SIGTERM"
  fi
  PKMD_PID=
  if [ -n "$RUN_PID" ]; then
    wait_exit "$RUN_PID" 10 || stop_process "$RUN_PID"
    RUN_PID=
  fi
  log=$WORK/pkmd-run.log
  echo "----- pkmd log from the SIGTERM on"
  sed -n '/signal SIGTERM/,$p' "$log" | grep -v '^ *$' | head -n 40
  echo "-----"
  states=$(sed -n '/shutdown: controlled stop/,$p' "$log" | sed -n 's/.*state: \([a-z]*\).*/\1/p' | tr '\n' ' ')
  check "pkmd log: a controlled stop after SIGTERM (states: ${states:-none})" \
    sh -c "grep -q 'shutdown: controlled stop' '$log' && ! grep -q 'did not finish in time' '$log'"
  if [ "$state_before_term" = faulted ]; then
    # Already faulted (the drives disabled at the fault): the stop has nothing to disable,
    # and must not enable or move anything either.
    check "pkmd log: faulted before the SIGTERM, the stop changes no state but to disabled (states: ${states:-none})" \
      sh -c "! echo '$states' | grep -qE 'enabling|holding|moving'"
  else
    check "pkmd log: the stop ends in state disabled" sh -c "echo '$states' | grep -q 'disabled *\$'"
  fi

  # --- the plant: every drive disabled by the master, no watchdog trip -------------------------
  if plant_stop run; then
    plant_drives "$WORK/plant-run.json" >"$WORK/plant-run.txt"
    n=$(wc -l <"$WORK/plant-run.txt" | tr -d ' ')
    check "[run] pkm-plant reports $n drives (expected $PKMD_DRIVES)" [ "$n" = "$PKMD_DRIVES" ]
    bad=$(awk '$3 == "operation-enabled" || $4 == "true" { printf "%s ", $0 }' "$WORK/plant-run.txt")
    check "[run] every drive out of operation enabled, its output off, after the stop${bad:+: $bad}" [ -z "$bad" ]
    # A SYNC watchdog trip is what a stall as long as the watchdog does to a drive.
    bad=$(awk '$5 != 0 || $6 != 0 { printf "drive %s: %s SYNC, %s RPDO timeouts; ", $1, $5, $6 }' "$WORK/plant-run.txt")
    tcheck run "[run] no SYNC/RPDO watchdog trip in any drive${bad:+: $bad}" [ -z "$bad" ]
    # 0x0000: the "error reset" EMCY a drive sends when an enable resets its watchdog fault.
    bad=$(awk '$7 != 0 && $8 != "0x8100" && $8 != "0x8250" && $8 != "0x8130" && $8 != "0x0000" { printf "drive %s: %s EMCY, last %s; ", $1, $7, $8 }' "$WORK/plant-run.txt")
    check "[run] no drive's last EMCY other than a watchdog's (0x8100, 0x8250), the consumer heartbeat's (0x8130) or its reset (0x0000)${bad:+: $bad}" [ -z "$bad" ]
    bad=$(awk '$7 != 0 { printf "drive %s: %s EMCY, last %s; ", $1, $7, $8 }' "$WORK/plant-run.txt")
    tcheck run "[run] no drive sent an EMCY${bad:+: $bad}" [ -z "$bad" ]
  fi

  # --- the frames ---------------------------------------------------------------------------------
  if [ -n "$CANDUMP" ] && [ "$up" = 0 ]; then
    if [ -s "$WORK/candump-run.log" ]; then
      echo "----- frames on $PKMD_BUSES during the run ($(wc -l <"$WORK/candump-run.log" | tr -d ' ') captured)"
      analyse_frames "$WORK/candump-run.log" >"$WORK/frames.txt"
      sed '/^PROBLEMS$/,$d' "$WORK/frames.txt"
      problems=$(sed '1,/^PROBLEMS$/d' "$WORK/frames.txt" | grep -v '^TIMING ')
      tproblems=$(sed '1,/^PROBLEMS$/d' "$WORK/frames.txt" | sed -n 's/^TIMING //p')
      check "frames match the layout (SYNC 0x080/0, TPDO1 0x181..0x186/4, RPDO1 0x201 0x203 0x205/4), one of each per cycle in total${problems:+: $problems}" [ -z "$problems" ]
      tcheck run "at least $SCENARIO_MIN_EXACT_CYCLES % of the cycles with exactly one TPDO1 of each drive and one RPDO1${tproblems:+: $tproblems}" [ -z "$tproblems" ]
    else
      fail "candump captured nothing: $(cat "$WORK/candump-run.err" 2>/dev/null)"
    fi
  fi
fi
[ "$up" = 1 ] || judge_timing run "$WORK/stats-run.txt" "$WORK/candump-run.log"
[ "$up" != 1 ] || [ ! -s "$WORK/timing-run.slow" ] || judge_timing run "" ""

# --- phase 2: SIGKILL mid-motion, the drives disable themselves ---------------------------------
if [ "$SCENARIO_SIGKILL" = 1 ] && [ -z "$PLANT_PID" ] && [ -z "$PKMD_PID" ] && ! within_budget 0.5; then
  # Phase 1 alone used half the time: a guest this slow would run into the hard timeout.
  tfail kill "[kill] phase 2 not run: phase 1 took $(elapsed_s) s of the scenario's ${SCENARIO_BUDGET_S} s"
  echo "phase 1 took $(elapsed_s) s of the scenario's ${SCENARIO_BUDGET_S} s (< 50 % needed to start phase 2)" >"$WORK/timing-kill.slow"
  judge_timing kill "" ""
elif [ "$SCENARIO_SIGKILL" = 1 ] && [ -z "$PLANT_PID" ] && [ -z "$PKMD_PID" ]; then
  echo "----- SIGKILL scenario"
  rm -f "$SOCK"
  # Phase 1 measured the guest too slow: the same allowances as a slow self-test.
  case $(cat "$WORK/timing-run.txt" 2>/dev/null) in
    slow*)
      [ -n "$GUEST_SLOW" ] || GUEST_SLOW="phase 1: $(sed 's/^slow //; s/; measured:.*//' "$WORK/timing-run.txt")"
      slow_watchdog "$GUEST_SLOW"
      ;;
  esac
  FAULT_CODE=
  FAULT_MSG=
  # The kill phase judges the drives' supervision of pkmd itself: their consumer heartbeat of
  # the master (0x1016, written at commissioning) and 0x6007 = 1, with the emulated drives'
  # own SYNC watchdog off. What switches them off is then pkmd's silence, within the
  # consumer time (the config's master_heartbeat_timeout_ms; vcan-config puts the RPDO
  # deadline at twice it, so that the heartbeat acts first).
  if [ "$SCENARIO_KILL_BY" = heartbeat ]; then
    SCENARIO_PLANT_SYNC_TIMEOUT_PERIODS=0
    SCENARIO_DRIVE_TIMEOUT_MS=$MASTER_HEARTBEAT_TIMEOUT_MS
    say "[kill] the drives' SYNC watchdog off: their consumer heartbeat of pkmd ($MASTER_HEARTBEAT_TIMEOUT_MS ms) and 0x6007 act"
  fi
  bring_up kill
  up=$?
  if [ "$up" = 0 ]; then
    if [ -n "$CANDUMP" ]; then
      dump_start kill
      # candump records before anything is judged from it: on a slow guest it took seconds to
      # open its sockets, and a kill at standstill came first (an empty capture).
      n=100
      while [ "$n" -gt 0 ] && alive "$DUMP_PID" && [ "$(grep -c ' 080#' "$WORK/candump-kill.log" 2>/dev/null)" -lt 30 ]; do
        sleep 0.1
        n=$((n - 1))
      done
    fi
    if [ -n "$GUEST_SLOW" ]; then
      # A motion on a guest this slow ends in a fault late cycles cause before the kill point
      # (every time, measured); the drives' watchdog is the same at standstill.
      say "note [kill] the guest is slow ($GUEST_SLOW): SIGKILL at standstill, the drives enabled"
      killed_enabled=1
      # Still enabled? A fault late cycles cause can come between the enable and now (measured:
      # missing TPDOs 1.4 s after it); then enable again and kill as soon as it holds.
      k_attempt=1
      while [ "$(pkmd_state "$WORK/pkmd-kill.log")" != holding ] && [ "$k_attempt" -lt "$SCENARIO_ENABLE_ATTEMPTS" ] && within_budget 0.85; do
        fault_line=$(grep 'FAULT:' "$WORK/pkmd-kill.log" | tail -n 1 | sed 's/^\[[^]]*\] \[pkmd\] \[[a-z]*\] //')
        timing_fault "" "$fault_line" || break
        say "note [kill] faulted before the SIGKILL ($fault_line): enable again"
        ENABLE_RETRIES=$((ENABLE_RETRIES + 1))
        ctl_json enable >"$WORK/kill-enable-again$k_attempt.json" 2>&1
        wait_state enabled 20 "$WORK/kill-status-again$k_attempt.json"
        k_attempt=$((k_attempt + 1))
      done
    else
      # One client follows the motion (pkmctl run --wait: a progress line per 10 %, "t=T/D s"):
      # a pkmctl started every 0.1 s to poll the status stalled the emulated guest enough to
      # fault the motion (every attempt, measured), where one client in phase 1 did not. Its
      # lines come through a FIFO and are read by the shell itself, so that nothing is started
      # while the motion runs: reading its output with sed, tail, awk and sleep every 0.1 s
      # started some 50 processes a second, each a flush of the emulated TLB and new code to
      # translate, and the drives' TPDOs came late in runs long enough to fault the motion
      # (tpdo_missing, or before missed positions were estimated from fresh samples only,
      # encoder_jump) while the SYNCs kept time.
      rm -f "$WORK/kill-progress.fifo"
      mkfifo "$WORK/kill-progress.fifo"
      : >"$WORK/kill-progress.txt"
      ctl run benchmark --wait >"$WORK/kill-progress.fifo" 2>&1 &
      WAIT_PID=$!
      # The bound: the client killed (EOF on the FIFO) after RUN_TIMEOUT at the latest. The
      # guard's sleep dies with it (TERM), and neither holds the script's output open.
      (
        exec >/dev/null 2>&1 </dev/null
        sleep "$RUN_TIMEOUT" &
        guard_sleep=$!
        trap 'kill "$guard_sleep" 2>/dev/null; exit 0' TERM
        wait "$guard_sleep" && kill "$WAIT_PID" 2>/dev/null
      ) &
      GUARD_PID=$!
      exec 3<"$WORK/kill-progress.fifo"  # held open until the client is reaped (no SIGPIPE)
      hundredths "$SCENARIO_KILL_AFTER_S"
      kill_at=$H
      t=
      while IFS= read -r line <&3; do
        printf '%s\n' "$line" >>"$WORK/kill-progress.txt"
        case $line in *" t="*/*)
          t=${line##* t=}
          t=${t%%/*}
          ;;
        esac
        if [ -n "$t" ]; then
          hundredths "$t"
          [ "$H" -ge "$kill_at" ] && break
        fi
      done
      last=$(tail -n 1 "$WORK/kill-progress.txt" 2>/dev/null)
      killed_enabled=1
      if alive "$WAIT_PID" && [ -n "$t" ] && le "$SCENARIO_KILL_AFTER_S" "$t"; then
        pass "[kill] benchmark accepted, moving at motion time $t s when SIGKILL is sent (${last:-no progress line})"
      elif [ "$(pkmd_state "$WORK/pkmd-kill.log")" = holding ] && grep -q "accepted as motion" "$WORK/kill-progress.txt"; then
        # The motion is over and the drives hold: the shell was too slow to see the kill point
        # go by (a starved shell, measured at 500 Hz). They are enabled: kill now.
        tfail kill "[kill] moving at motion time ${SCENARIO_KILL_AFTER_S} s when SIGKILL is sent: the motion was over first (${last:-no progress line}); SIGKILL at standstill"
      else
        # The motion ended before the kill point: by a fault late cycles cause, the drives'
        # watchdog is judged all the same, on drives enabled at standstill.
        ctl_json status >"$WORK/kill-status.json" 2>&1
        read_fault "$WORK/kill-status.json"
        if grep -q "accepted as motion" "$WORK/kill-progress.txt"; then
          ccheck kill "[kill] moving at motion time ${SCENARIO_KILL_AFTER_S} s when SIGKILL is sent (${last:-no progress line})" false
        else
          ccheck kill "[kill] benchmark accepted (${last:-no reply})" false
        fi
        killed_enabled=0
        if [ -n "$FAULT_CODE" ] && timing_fault "$FAULT_CODE" "$FAULT_MSG"; then
          ctl_json enable >"$WORK/kill-enable2.json" 2>&1
          if wait_state enabled 20 "$WORK/kill-status3.json"; then
            say "note [kill] enabled again after the $FAULT_CODE fault: SIGKILL at standstill"
            killed_enabled=1
          fi
        fi
      fi
    fi
    kill -KILL "$PKMD_PID" 2>/dev/null
    wait_exit "$PKMD_PID" 10
    check "pkmd died of SIGKILL (exit $EXIT_CODE)" [ "$EXIT_CODE" = 137 ]
    PKMD_PID=
    [ -z "${WAIT_PID:-}" ] || wait_exit "$WAIT_PID" 10 || stop_process "$WAIT_PID"  # its server is gone: it ends
    WAIT_PID=
    if [ -n "${GUARD_PID:-}" ]; then
      kill "$GUARD_PID" 2>/dev/null
      exec 3<&-
      GUARD_PID=
    fi
    # The drives were enabled by pkmd at the kill if its log's last state is: a fault logged
    # just before it had disabled them already.
    last_state=$(pkmd_state "$WORK/pkmd-kill.log")
    case $last_state in holding | moving) ;; *) killed_enabled=0 ;; esac
    if [ "$killed_enabled" = 0 ]; then
      fault_line=$(grep 'FAULT:' "$WORK/pkmd-kill.log" | tail -n 1 | sed 's/^\[[^]]*\] \[pkmd\] \[[a-z]*\] //')
      if [ -n "$fault_line" ] && timing_fault "" "$fault_line"; then
        tfail kill "[kill] the drives' watchdog not judged: the drives not enabled by pkmd at the SIGKILL (state $last_state; $fault_line)"
      else
        fail "[kill] the drives were not enabled by pkmd at the SIGKILL (state ${last_state:-?}${fault_line:+; $fault_line})"
      fi
    fi
    sleep 2 # the drives' supervision acts within 0.5 s; the capture sees the EMCYs and the silence
    if [ -n "$DUMP_PID" ]; then
      stop_process "$DUMP_PID"
      DUMP_PID=
    fi
    if plant_stop kill && [ "$killed_enabled" = 1 ]; then
      plant_drives "$WORK/plant-kill.json" >"$WORK/plant-kill.txt"
      echo "----- drives after SIGKILL: drive node state output_enabled sync_timeouts rpdo_timeouts emcy_sent last_emcy"
      cat "$WORK/plant-kill.txt"
      if [ "$SCENARIO_KILL_BY" = heartbeat ]; then
        # What did it is the EMCY's code (below): 0x8130, the consumer heartbeat.
        bad=$(awk '$3 == "operation-enabled" || $4 != "false" { printf "drive %s (%s, output %s); ", $1, $3, $4 }' "$WORK/plant-kill.txt")
      else
        bad=$(awk '$3 == "operation-enabled" || $4 != "false" || $5 + $6 < 1 { printf "drive %s (%s, output %s, timeouts %s/%s); ", $1, $3, $4, $5, $6 }' "$WORK/plant-kill.txt")
      fi
      n=$(wc -l <"$WORK/plant-kill.txt" | tr -d ' ')
      [ "$n" = "$PKMD_DRIVES" ] || bad="$bad$n drives in the summary, not $PKMD_DRIVES"
      check "[kill] all $PKMD_DRIVES drives disabled their output by their own supervision of pkmd${bad:+: $bad}" [ -z "$bad" ]
    fi
    if [ -n "$CANDUMP" ] && [ "$killed_enabled" = 1 ]; then
      kill_reactions "$WORK/candump-kill.log" >"$WORK/kill-reactions.txt"
      limit=$((SCENARIO_DRIVE_TIMEOUT_MS + SCENARIO_KILL_SLACK_MS))
      echo "----- reaction to the SIGKILL: node bus last-SYNC EMCY delay[ms] code (watchdog ${SCENARIO_DRIVE_TIMEOUT_MS} ms, bound ${limit} ms)"
      cat "$WORK/kill-reactions.txt"
      n=$(wc -l <"$WORK/kill-reactions.txt" | tr -d ' ')
      check "[kill] an EMCY from each of the $PKMD_DRIVES drives after its bus's last SYNC ($n seen)" [ "$n" = "$PKMD_DRIVES" ]
      if [ "$SCENARIO_KILL_BY" = heartbeat ]; then
        bad=$(awk '$6 != "0x8130" { printf "node %s: %s; ", $1, $6 }' "$WORK/kill-reactions.txt")
        check "[kill] each EMCY the consumer heartbeat's, 0x8130 (pkmd's heartbeat lost: 0x1016, 0x6007)${bad:+: $bad}" [ -z "$bad" ]
      else
        bad=$(awk '$6 != "0x8100" && $6 != "0x8250" { printf "node %s: %s; ", $1, $6 }' "$WORK/kill-reactions.txt")
        check "[kill] each EMCY a watchdog's, 0x8100 (SYNC lost) or 0x8250 (RPDO lost)${bad:+: $bad}" [ -z "$bad" ]
      fi
      bad=$(awk -v lim="$limit" '$5 > lim { printf "node %s: %s ms; ", $1, $5 }' "$WORK/kill-reactions.txt")
      tcheck kill "[kill] every drive reacted within ${SCENARIO_DRIVE_TIMEOUT_MS} ms + ${SCENARIO_KILL_SLACK_MS} ms slack${bad:+: $bad}" [ -z "$bad" ]
    fi
  elif [ "$up" = 3 ]; then
    kill -KILL "$PKMD_PID" 2>/dev/null
    wait_exit "$PKMD_PID" 10
    PKMD_PID=
  fi
  judge_timing kill "$WORK/stats-kill.txt" "$WORK/candump-kill.log"
fi
stop_process "$PKMD_PID"
PKMD_PID=
stop_process "$PLANT_PID"
PLANT_PID=

# --- verdict -----------------------------------------------------------------------------------
# A functional failure fails. A timing-dependent one fails where the guest kept time in its
# phase, and is not judged (a skip, exit 77, naming the figure) where it did not.
if [ -s "$WORK/timing-failed.txt" ]; then
  for phase in $(cut -f1 "$WORK/timing-failed.txt" | awk '!seen[$0]++'); do
    j=$(cat "$WORK/timing-$phase.txt" 2>/dev/null)
    case $j in
      "ok "*)
        awk -F '\t' -v p="$phase" -v j="${j#ok }" '$1 == p { printf "%s (timing-dependent; the guest kept time in [%s]: %s)\n", $2, p, j }' "$WORK/timing-failed.txt" >>"$WORK/failed.txt"
        FAILED="$FAILED
  - [$phase] timing-dependent checks failed although the guest kept time there: ${j#ok }" ;;
    esac
  done
fi
summary="$CHECKS checks; $STARTUP_RETRIES start-up retries after SDO timeouts, $ENABLE_RETRIES enable retries after faults late cycles cause"
if [ -z "$FAILED" ] && [ "$TFAILED" -gt 0 ]; then
  why=
  for phase in $(cut -f1 "$WORK/timing-failed.txt" | awk '!seen[$0]++'); do
    j=$(cat "$WORK/timing-$phase.txt" 2>/dev/null)
    j=${j#slow }
    why="${why:+$why; }[$phase] ${j%%; measured:*}"
  done
  first=$(head -n 1 "$WORK/timing-failed.txt" | cut -f2 | cut -c 1-160)
  echo "timing not judged, the guest was too slow: $why${SELFTEST_US:+ (self-test $SELFTEST_US us per 2 kHz period)}; every functional check passed ($((CHECKS - TFAILED)) of $CHECKS), $TFAILED timing-dependent not judged (first: $first)" >"$WORK/skipped.txt"
  say "SKIP ($summary): $(cat "$WORK/skipped.txt")"
  exit 77
fi
if [ -z "$FAILED" ]; then
  say "PASS ($summary)"
  [ "${SCENARIO_KEEP:-0}" = 1 ] || [ -n "${SCENARIO_WORKDIR:-}" ] || rm -rf "$WORK"
  exit 0
fi
say "FAIL ($(wc -l <"$WORK/failed.txt" | tr -d ' ') of $CHECKS checks):$FAILED"
for f in pkmd-run.log plant-run.log run.json pkmd-kill.log plant-kill.log; do tail_log "$WORK/$f"; done
say "logs kept in $WORK"
exit 1
