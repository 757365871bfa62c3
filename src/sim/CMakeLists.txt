# SPDX-License-Identifier: Apache-2.0
# Simulation, in one place: the plant (the machine's forward dynamics with drives, friction,
# encoders), the emulated CiA 402 drives around it and their fault schedule (the rig of
# pkm-plant and of the daemon's loopback buses), the lockstep timing, and the closed loop in
# simulated time (pkm-sim). The daemon uses it only for loopback: buses.
add_library(pkmd_sim object_dictionary.cpp plant_config.cpp plant.cpp fault_schedule.cpp emulated_drive.cpp plant_rig.cpp closed_loop.cpp
                     error_budget.cpp)
add_library(pkmd::sim ALIAS pkmd_sim)
target_link_libraries(pkmd_sim PUBLIC pkmd::control pkmd::dynamics pkmd::canopen pkmd::drivers pkmd::canopen_eds PRIVATE pkmd_warnings)
