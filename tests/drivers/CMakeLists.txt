# SPDX-License-Identifier: Apache-2.0
# Driver floor tests: the frame, the transports, their factory, bus-error decoding and the
# descriptor. socketcan_test's vcan case also brings a master and two emulated drives up over
# a real kernel bus, hence pkmd::sim (test only: the drivers library includes nothing above it).
pkmd_add_test(drivers_unit_tests
  SOURCES frame_test.cpp bus_error_test.cpp loopback_test.cpp
          socketcan_test.cpp transport_factory_test.cpp
  LIBS pkmd::drivers pkmd::sim)
# The rtnetlink description of a CAN interface (can_netlink.hpp): replies built in the test from
# the kernel's UAPI structs, and one query of the kernel ("lo", a missing name).
pkmd_add_test(drivers_can_netlink_tests SOURCES can_netlink_test.cpp LIBS pkmd::drivers)
