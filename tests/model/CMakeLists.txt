# SPDX-License-Identifier: Apache-2.0
# The loader reads the real config/palida.yaml, so a change to that file is tested too.
pkmd_add_test(config_test SOURCES config_test.cpp LIBS pkmd::model pkmd::test_temp_dir)
target_compile_definitions(config_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The reader is used directly by other floors' loaders, with yaml-cpp in their interface.
pkmd_add_test(yaml_reader_test SOURCES yaml_reader_test.cpp LIBS pkmd::model pkmd::test_temp_dir yaml-cpp)
target_compile_definitions(yaml_reader_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

pkmd_add_test(yaml_diff_test SOURCES yaml_diff_test.cpp LIBS pkmd::model yaml-cpp)
target_compile_definitions(yaml_diff_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
