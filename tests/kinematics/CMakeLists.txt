# SPDX-License-Identifier: Apache-2.0
pkmd_add_test(rotation_test SOURCES rotation_test.cpp LIBS pkmd::kinematics)
pkmd_add_test(inverse_kinematics_test SOURCES inverse_kinematics_test.cpp LIBS pkmd::kinematics)
pkmd_add_test(strut_kinematics_test SOURCES strut_kinematics_test.cpp LIBS pkmd::kinematics)
pkmd_add_test(forward_kinematics_test SOURCES forward_kinematics_test.cpp LIBS pkmd::kinematics pkmd::test_support)
