# SPDX-License-Identifier: Apache-2.0
# The floors under src/, from the ground up (drivers/ and tools/ are added by the top level);
# each floor's CMakeLists says what it is. The model floors are header-heavy (templated on the
# scalar type); their .cpp files hold the double instantiations and the loader.
foreach(floor model kinematics dynamics control canopen sim identification core system rt daemon web)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${floor}/CMakeLists.txt)
    add_subdirectory(${floor})
  endif()
endforeach()
