# Driver floor tests: transports, their factory, and the emulated drive. can_rig.hpp is the
# lockstep master + emulated drives rig shared with tests/canopen.
pkmd_add_test(drivers_unit_tests
  SOURCES bus_error_test.cpp loopback_test.cpp
          socketcan_test.cpp transport_factory_test.cpp
  LIBS pkmd::drivers)
pkmd_add_test(drivers_emulated_drive_tests SOURCES emulated_drive_test.cpp LIBS pkmd::drivers)
