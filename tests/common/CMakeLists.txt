# SPDX-License-Identifier: Apache-2.0
# Common floor tests: the header-only helpers every floor may use (include/pkmd/common).
pkmd_add_test(unique_fd_test SOURCES unique_fd_test.cpp)
target_include_directories(unique_fd_test PRIVATE ${PROJECT_SOURCE_DIR}/include)
