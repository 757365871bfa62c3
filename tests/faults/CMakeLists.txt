# SPDX-License-Identifier: Apache-2.0
# The fault matrix: each row of docs/faults.md's table, injected into the machine in lockstep.
pkmd_add_test(fault_matrix_test SOURCES fault_matrix_test.cpp LIBS pkmd::test_machine LABELS unit closed_loop faults)
