# Identification: one test executable per header (pkmd_add_test), each named <header>_test.
file(GLOB pkmd_identification_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${pkmd_identification_tests})
  get_filename_component(name ${src} NAME_WE)
  pkmd_add_test(${name} SOURCES ${src} LIBS pkmd::identification pkmd::sim pkmd::system pkmd::oracle pkmd::test_support)
  target_compile_definitions(${name} PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
