# Model floor: machine parameters, config loading, kinematics, dynamics. Header-heavy
# (templated on the scalar type); the .cpp files hold the double instantiations and the loader.
foreach(floor model kinematics dynamics control canopen sim core system rt daemon)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${floor}/CMakeLists.txt)
    add_subdirectory(${floor})
  endif()
endforeach()
