# SPDX-License-Identifier: Apache-2.0
# The hardware-facing floor, below CANopen: the CAN frame, the Transport interface and the
# bus-spec grammar (pkmd::drivers_api, no system dependency: what CANopen builds on), and the
# transports themselves with their factory, bus-error decoding and the SocketCAN interfaces'
# rtnetlink description (pkmd::drivers). Nothing here includes CANopen.
set(PKMD_INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../include)

add_library(pkmd_drivers_api bus_spec.cpp)
add_library(pkmd::drivers_api ALIAS pkmd_drivers_api)
target_include_directories(pkmd_drivers_api PUBLIC
  $<BUILD_INTERFACE:${PKMD_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>)
target_link_libraries(pkmd_drivers_api PRIVATE pkmd_warnings)

add_library(pkmd_drivers transport.cpp bus_error.cpp loopback.cpp socketcan.cpp can_netlink.cpp transport_factory.cpp)
add_library(pkmd::drivers ALIAS pkmd_drivers)
target_link_libraries(pkmd_drivers PUBLIC pkmd::drivers_api pkmd::rt Threads::Threads PRIVATE pkmd_warnings)  # rt: the loopback bus's SPSC rings
