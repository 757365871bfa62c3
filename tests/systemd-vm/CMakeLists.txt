# SPDX-License-Identifier: Apache-2.0
# systemd-vm area: the package under a real systemd, and pkmd's journal logging.
#   journal_sink_tests     the journal sink's field prefix, its parser and the entries built from
#                          it (unit; also under the sanitizers)
#   systemd_vm             a minimal Debian (mmdebstrap) with systemd as PID 1 on Debian's
#                          PREEMPT_RT kernel in qemu, the package (or the install tree) installed,
#                          pkmd-rig.target booted and checked (run-systemd-vm-test --help).
#   systemd_vm_harness     the harness's decisions without a guest (plan only, a saved console)
#   journal_entry_host     the journal entry on this host if it runs systemd and journald, else
#                          skipped saying why
pkmd_add_test(journal_sink_tests SOURCES journal_sink_test.cpp LIBS pkmd::journal_sink Threads::Threads
  LABELS unit daemon)

if(PKMD_SANITIZE)
  return()
endif()

# The guest installs the .debs of the package test (tests/package: the fixture pkmd_deb leaves
# them in ${CMAKE_BINARY_DIR}/package) when they are there, else this build's install tree
# (cmake --install with DESTDIR: every installed target must be built, as after scripts/setup).
# A fixture that no test sets up is ignored by ctest, so the requirement is harmless without
# tests/package. RUN_SERIAL: a software-emulated guest must not share the host's two CPUs with
# the rest of the suite (as vm_end_to_end).
if(TARGET pkmd AND TARGET pkmctl AND TARGET pkm-plant)
  add_test(NAME systemd_vm
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-systemd-vm-test --auto ${CMAKE_BINARY_DIR}/package ${CMAKE_BINARY_DIR})
  set_tests_properties(systemd_vm PROPERTIES LABELS systemd-vm TIMEOUT 900 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE
                       FIXTURES_REQUIRED pkmd_deb)
endif()

# The journal entry on this host, where it runs systemd and journald (a transient unit); skipped
# saying why elsewhere (the same checks run in the guest above).
if(TARGET pkmd AND TARGET pkmctl)
  add_test(NAME journal_entry_host
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/journal-host-test $<TARGET_FILE:pkmd> $<TARGET_FILE:pkmctl>
                   ${PROJECT_SOURCE_DIR}/config/palida.yaml)
  set_tests_properties(journal_entry_host PROPERTIES LABELS "service;journal" TIMEOUT 120 SKIP_RETURN_CODE 77)
endif()

add_test(NAME systemd_vm_harness COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/harness-test)
set_tests_properties(systemd_vm_harness PROPERTIES LABELS systemd-vm TIMEOUT 120 SKIP_RETURN_CODE 77)
