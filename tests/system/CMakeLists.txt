# SPDX-License-Identifier: Apache-2.0
# The whole config file composed from every floor's section (pkmd::system), against the real
# config/palida.yaml and edited copies of it.
pkmd_add_test(system_config_test SOURCES system_config_test.cpp LIBS pkmd::system pkmd::model yaml-cpp)
target_compile_definitions(system_config_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
