# The machine's cycle: master + controller + machine state machine (what the RT thread runs).
add_library(pkmd_core motion_core.cpp faults.cpp)
add_library(pkmd::core ALIAS pkmd_core)
target_link_libraries(pkmd_core PUBLIC pkmd::control pkmd::canopen PRIVATE pkmd_warnings)
