# SPDX-License-Identifier: Apache-2.0
# Linked whole into a test executable, it replaces operator new and malloc with counting
# versions (see alloc_counter.hpp). An OBJECT library so the replacements always link in.
add_library(pkmd_test_support OBJECT alloc_counter.cpp)
add_library(pkmd::test_support ALIAS pkmd_test_support)
target_include_directories(pkmd_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
pkmd_add_test(alloc_counter_test SOURCES alloc_counter_test.cpp LIBS pkmd::test_support)

# Interposes pthread_mutex_lock/trylock to count locks per thread (lock_counter.hpp).
add_library(pkmd_test_locks OBJECT lock_counter.cpp)
add_library(pkmd::test_locks ALIAS pkmd_test_locks)
target_include_directories(pkmd_test_locks PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
pkmd_add_test(lock_counter_test SOURCES lock_counter_test.cpp LIBS pkmd::test_locks Threads::Threads)

# The machine over loopback buses in lockstep (bus_machine.hpp), header-only.
add_library(pkmd_test_machine INTERFACE)
add_library(pkmd::test_machine ALIAS pkmd_test_machine)
target_include_directories(pkmd_test_machine INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pkmd_test_machine INTERFACE pkmd::sim pkmd::core pkmd::system)
target_compile_definitions(pkmd_test_machine INTERFACE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# A test's own temporary directory (temp_dir.hpp), header-only.
add_library(pkmd_test_temp_dir INTERFACE)
add_library(pkmd::test_temp_dir ALIAS pkmd_test_temp_dir)
target_include_directories(pkmd_test_temp_dir INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
pkmd_add_test(temp_dir_test SOURCES temp_dir_test.cpp LIBS pkmd::test_temp_dir)

# The tests' clocks for the cyclic timer (test_clocks.hpp), header-only.
add_library(pkmd_test_clocks INTERFACE)
add_library(pkmd::test_clocks ALIAS pkmd_test_clocks)
target_include_directories(pkmd_test_clocks INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

# An ideal core::DriveBus for tests without a field bus (fake_drive_bus.hpp), header-only.
add_library(pkmd_test_fake_bus INTERFACE)
add_library(pkmd::test_fake_bus ALIAS pkmd_test_fake_bus)
target_include_directories(pkmd_test_fake_bus INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pkmd_test_fake_bus INTERFACE pkmd::core)
