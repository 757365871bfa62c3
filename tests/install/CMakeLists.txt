# SPDX-License-Identifier: Apache-2.0
# The installed package: a program outside the tree built against `cmake --install`'s
# development component (find_package(pkmd), pkmd::dynamics).
add_test(NAME install_consumer
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/consumer_test.sh ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(install_consumer PROPERTIES LABELS install TIMEOUT 300)
