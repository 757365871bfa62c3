# SPDX-License-Identifier: Apache-2.0
# rt floor: RT set-up functions, the cyclic timer and its clocks, timing statistics, and the
# wait-free exchange (SPSC ring, seqlock). Knows nothing of CAN,
# dynamics or the controller; the daemon wires it to them.
set(PKMD_INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../include)
find_package(nlohmann_json 3 REQUIRED)

add_library(pkmd_rt rt_setup.cpp cyclic_timer.cpp timing_stats.cpp timing_report.cpp)
add_library(pkmd::rt ALIAS pkmd_rt)
target_include_directories(pkmd_rt PUBLIC
  $<BUILD_INTERFACE:${PKMD_INCLUDE_DIR}> $<INSTALL_INTERFACE:include>)
# nlohmann is public only for timing_report.hpp's json_fwd include (header-only, no binary).
target_link_libraries(pkmd_rt PUBLIC Threads::Threads nlohmann_json::nlohmann_json PRIVATE pkmd_warnings)
