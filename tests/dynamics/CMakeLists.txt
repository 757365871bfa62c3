# SPDX-License-Identifier: Apache-2.0
# Fast dynamics against the brute-force oracle (tests/oracle): one executable per header.
pkmd_add_test(mass_matrix_test SOURCES mass_matrix_test.cpp LIBS pkmd::dynamics pkmd::oracle)
pkmd_add_test(direct_mass_matrix_test SOURCES direct_mass_matrix_test.cpp LIBS pkmd::dynamics pkmd::oracle)
pkmd_add_test(inverse_dynamics_test SOURCES inverse_dynamics_test.cpp LIBS pkmd::dynamics pkmd::oracle)
pkmd_add_test(opcount_test SOURCES opcount_test.cpp LIBS pkmd::dynamics)
pkmd_add_test(rt_allocation_test SOURCES rt_allocation_test.cpp LIBS pkmd::dynamics pkmd::test_support)
