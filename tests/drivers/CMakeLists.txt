# Driver floor tests: the frame, the transports, their factory, bus-error decoding and the
# descriptor. socketcan_test's vcan case also brings a master and two emulated drives up over
# a real kernel bus, hence pkmd::sim (test only: the drivers library includes nothing above it).
pkmd_add_test(drivers_unit_tests
  SOURCES frame_test.cpp bus_error_test.cpp loopback_test.cpp
          socketcan_test.cpp transport_factory_test.cpp
  LIBS pkmd::drivers pkmd::sim)
