# SPDX-License-Identifier: Apache-2.0
# A program outside pkmd's build tree, built against an installed pkmd: what a user of the
# model library writes (tests/install/consumer_test.sh installs, configures and runs it).
cmake_minimum_required(VERSION 3.20)
project(pkmd_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(pkmd 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE pkmd::model pkmd::dynamics pkmd::control)
