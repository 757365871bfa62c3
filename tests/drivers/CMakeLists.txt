# Driver floor tests: transports, their factory, and the emulated drive. can_rig.hpp is the
# lockstep master + emulated drives rig shared with tests/canopen.
pkmd_add_test(drivers_unit_tests
  SOURCES test_bus_error.cpp test_unique_fd.cpp test_loopback.cpp
          test_socketcan.cpp test_transport_factory.cpp
  LIBS pkmd::drivers)
pkmd_add_test(drivers_emulated_drive_tests SOURCES test_emulated_drive.cpp LIBS pkmd::drivers)
