# SPDX-License-Identifier: Apache-2.0
# The end-to-end test over real SocketCAN (vcan) on a PREEMPT_RT kernel, in qemu: see
# tests/vm/run-vm-test. It installs qemu and busybox-static if missing and downloads Debian's
# linux-image-rt-amd64 into a cache outside the tree (${XDG_CACHE_HOME:-~/.cache}/pkmd-vm).
# Fails with a clear message if qemu cannot be installed; PKMD_SKIP_VM=1 skips it (exit 77).
# RUN_SERIAL: a software-emulated guest running a 250 Hz control loop must not share the
# host's CPUs with the rest of the suite.
if(TARGET pkmd AND TARGET pkmctl AND TARGET pkm-plant)
  add_test(NAME vm_end_to_end
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-vm-test $<TARGET_FILE:pkmd> $<TARGET_FILE:pkmctl>
                   $<TARGET_FILE:pkm-plant>)
  set_tests_properties(vm_end_to_end PROPERTIES LABELS vm TIMEOUT 600 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endif()

# The harness's decisions, without booting anything: PKMD_SKIP_VM=1 is reported as a skip (77),
# a host without qemu gets a failure that says so, never a silent pass; a KVM device that opens
# but runs no guest falls back to TCG within the probe's bound and says why; the guest's SKIP
# (too slow for the timing verdicts) and FAIL lines become exit 77 and 1. A stand-in qemu.
if(TARGET pkmd AND TARGET pkmctl AND TARGET pkm-plant)
  add_test(NAME vm_harness_refusals
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/harness-test $<TARGET_FILE:pkmd> $<TARGET_FILE:pkmctl>
                   $<TARGET_FILE:pkm-plant>)
  set_tests_properties(vm_harness_refusals PROPERTIES LABELS vm TIMEOUT 120)
endif()

# The scenario's verdict on stand-ins of the three binaries (no CAN, no guest): a slow guest's
# timing failures are a skip naming the measured figure, the same failures on a guest that kept
# time fail, and a functional failure (pkmd's exit on SIGTERM) fails however slow the guest.
add_test(NAME vm_scenario_verdicts COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/scenario-verdict-test)
set_tests_properties(vm_scenario_verdicts PROPERTIES LABELS vm TIMEOUT 180)
